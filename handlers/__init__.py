"""Blender's app handlers: Apply on Render and the capture of the frame Blender rendered."""
