"""The Blender side: operators and handlers, thin layers over ssdo_addon/.

Imported lazily (register), so that `python -m ssdo_blender render ...` (commands/main.py) checks what
the user typed before Blender's module starts."""


def _classes():
    from .calibrate import SSDO_OT_calibrate
    from .render import SSDO_OT_render, SSDO_OT_update

    return (SSDO_OT_render, SSDO_OT_update, SSDO_OT_calibrate)


def register():
    import bpy

    from ..handlers import apply_on_render

    for cls in _classes():
        bpy.utils.register_class(cls)
    apply_on_render.register()


def unregister():
    import bpy

    from ..handlers import apply_on_render

    apply_on_render.unregister()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
