"""SSDO for Blender: the extension's entry point.

Only wiring lives here: properties first, then operators and handlers, then panels; unregister
runs in the opposite order. The lighting maths is in ssdo_addon/, which never imports bpy. The
modules are imported when Blender registers the add-on, not when the package is imported, so
`python -m ssdo_blender render ...` checks what the user typed before Blender's module starts.
"""


def _modules():
    from . import operators, panels, properties

    return (properties, operators, panels)


def register(install_presets: bool = True):
    """install_presets False: a command registers the add-on without writing the user's profile."""
    properties, operators, panels = _modules()
    properties.register()
    operators.register()
    panels.register(install_presets)


def unregister():
    for module in reversed(_modules()):
        module.unregister()
