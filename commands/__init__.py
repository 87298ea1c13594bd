"""The commands that need Blender's module: `python -m ssdo_blender render|camera`."""
