"""Lighting a frame: the estimators run over passes (compute), the recipe that decides what each pass
already holds, the finished frame, and calibration against a reference."""
