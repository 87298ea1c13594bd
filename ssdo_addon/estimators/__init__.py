"""The screen-space estimators: the G-buffer, the SSDO and Bitmask marches, bounce transport, denoising."""
