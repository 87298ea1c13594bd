"""The UI: the SSDO panel in Properties > Render and its sub-panels."""

import bpy

from .render_panel import SECTION_PANELS, SSDO_PT_last_run, SSDO_PT_render

classes = (SSDO_PT_render,) + SECTION_PANELS + (SSDO_PT_last_run,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
