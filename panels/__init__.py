"""The UI: one panel in Properties > Render."""

import bpy

from .render_panel import SSDO_PT_render

classes = (SSDO_PT_render,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
