"""Render SSDO's pipeline inside Blender: the pass render, scene inputs and state, writing back."""
