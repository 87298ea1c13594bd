"""SSDO for Blender: the extension's entry point.

Only wiring lives here: properties first, then operators and handlers, then panels; unregister
runs in the opposite order. The lighting maths is in ssdo_addon/, which never imports bpy.
"""

from . import operators, panels, properties

_MODULES = (properties, operators, panels)


def register():
    for module in _MODULES:
        module.register()


def unregister():
    for module in reversed(_MODULES):
        module.unregister()
