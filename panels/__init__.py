"""The UI: the SSDO panel in Properties > Render and its sub-panels."""

import bpy

from . import presets
from .render_panel import SECTION_PANELS, SSDO_PT_last_run, SSDO_PT_last_run_details, SSDO_PT_render

classes = presets.classes + (SSDO_PT_render,) + SECTION_PANELS + (SSDO_PT_last_run, SSDO_PT_last_run_details)


def register(install_presets: bool = True):
    """install_presets False: the render command, a farm (nothing to show, the user's profile untouched)."""
    for cls in classes:
        bpy.utils.register_class(cls)
    if not install_presets:
        return
    try:
        presets.install_shipped_presets()
    except OSError as error:      # a read-only profile: the menu still lists the user's own
        print(f"SSDO: could not write the shipped presets: {error}")


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
