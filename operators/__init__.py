"""The Blender side: operators and handlers, thin layers over ssdo_addon/."""

import bpy

from . import handlers
from .render import SSDO_OT_render, SSDO_OT_update

classes = (SSDO_OT_render, SSDO_OT_update)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    handlers.register()


def unregister():
    handlers.unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
