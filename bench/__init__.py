"""Benchmarks: run time against error, SSDO against Cycles (python -m bench --out DIR)."""
