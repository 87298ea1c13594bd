"""The Blender side: operators and handlers, thin layers over ssdo_addon/."""

import bpy

from . import handlers
from .calibrate import SSDO_OT_calibrate
from .render import SSDO_OT_render, SSDO_OT_update

classes = (SSDO_OT_render, SSDO_OT_update, SSDO_OT_calibrate)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    handlers.register()


def unregister():
    handlers.unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
