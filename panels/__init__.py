"""The UI: the SSDO panel in Properties > Render and its sub-panels."""

import contextlib

import bpy

from ssdo_addon.estimators.compiled_steps import load_compiled_steps_early

from . import presets
from .render_panel import SECTION_PANELS, SSDO_PT_last_run, SSDO_PT_last_run_details, SSDO_PT_render

classes = presets.classes + (SSDO_PT_render,) + SECTION_PANELS + (SSDO_PT_last_run, SSDO_PT_last_run_details)


def register(install_presets: bool = True):
    """install_presets False: the render command, a farm (nothing to show, the user's profile untouched)."""
    for cls in classes:
        bpy.utils.register_class(cls)
    if not bpy.app.background:
        bpy.app.timers.register(_set_up_compiled_steps, first_interval=2.0)
    if not install_presets:
        return
    try:
        presets.install_shipped_presets()
    except OSError as error:      # a read-only profile: the menu still lists the user's own
        print(f"SSDO: could not write the shipped presets: {error}")


def _set_up_compiled_steps():
    """Once, a moment after Blender's UI starts: numba set up on a thread (about 0.7 s of imports;
    after an install, its 8 s compile), so that the first Render SSDO can run compiled. Not from
    the panel's draw, which must only draw. Nothing here may stop the UI: a thread that cannot
    start is Render SSDO's to meet (it runs the NumPy steps without it)."""
    with contextlib.suppress(Exception):
        if any(scene.ssdo.mode == "BITMASK" for scene in bpy.data.scenes if hasattr(scene, "ssdo")):
            load_compiled_steps_early()
    return None                  # a timer that is not run again


def unregister():
    if bpy.app.timers.is_registered(_set_up_compiled_steps):
        bpy.app.timers.unregister(_set_up_compiled_steps)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
