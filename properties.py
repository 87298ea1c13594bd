"""The scene's SSDO settings: one PropertyGroup, saved with the .blend (scene.ssdo).

Every setting that is also a command-line option or a farm parameter is declared once, in
ssdo_addon/options.py, and its property is made from that declaration here; only what exists in
Blender alone (Apply on Render, the output path, the last report) is written out below.
"""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ssdo_addon.options import OPTIONS, kernel_settings


def _property(option):
    """The bpy property of one declared setting; enum identifiers are the values upper-cased
    (Blender's idiom), the commands spell them lower-case."""
    common = {"name": option.label, "description": option.help}
    if option.kind == "bool":
        return BoolProperty(default=option.default, **common)
    if option.kind == "enum":
        items = tuple((value.upper(), label, help) for value, label, help in option.choices)
        return EnumProperty(items=items, default=option.default.upper(), **common)
    limits = {key: value for key, value in (("min", option.minimum), ("max", option.maximum),
                                             ("soft_max", option.soft_maximum)) if value is not None}
    if option.kind == "int":
        return IntProperty(default=option.default, **limits, **common)
    extra = {"LENGTH": {"unit": "LENGTH", "subtype": "DISTANCE"},
             "PERCENTAGE": {"subtype": "PERCENTAGE"}}.get(option.unit, {})
    return FloatProperty(default=option.default, **limits, **extra, **common)


def command_value(settings, option):
    """A declared setting's value as the commands spell it (enums lower-case)."""
    value = getattr(settings, option.name)
    return value.lower() if option.kind == "enum" else value


def set_from_command(settings, name: str, value) -> None:
    """Set a declared setting from its command-line spelling."""
    option = next(o for o in OPTIONS if o.name == name)
    setattr(settings, name, value.upper() if option.kind == "enum" else value)


class SSDOSceneSettings(bpy.types.PropertyGroup):
    """Settings of SSDO for this scene."""

    __annotations__ = {option.name: _property(option) for option in OPTIONS if "panel" in option.surfaces}
    __annotations__.update(
        apply_on_render=BoolProperty(
            name="Apply on Render",
            description="Run SSDO after every F12 or animation render of this scene (also blender -b -a) and "
                        "write each frame's SSDO layers and finished frame to the output folder; the render "
                        "keeps its own world light",
            default=False),
        output_path=StringProperty(
            name="Output", description="EXR file or folder; '#' marks the frame number, a folder gets "
                                       "ssdo_####.exr. Apply on Render writes each frame here, numbered",
            default="//ssdo/", subtype="FILE_PATH"),
        last_report=StringProperty(
            name="Last Run", description="What the last SSDO run did and how long each stage took",
            default="", options={"SKIP_SAVE"}),
        last_summary=StringProperty(
            name="Last Run Summary", description="The last run in three lines: what, where, how long",
            default="", options={"SKIP_SAVE"}),
    )

    def kernel_settings(self):
        """The kernel's settings, validated; the worker count from the add-on preferences."""
        settings = kernel_settings({option.name: command_value(self, option) for option in OPTIONS
                                    if option.group == "kernel" and "panel" in option.surfaces})
        return settings.with_(threads=machine_threads())


class SSDOPreferences(bpy.types.AddonPreferences):
    """Settings of this machine rather than of a scene (Edit > Preferences > Add-ons > SSDO)."""

    bl_idname = __package__

    __annotations__ = {option.name: _property(option) for option in OPTIONS if "preferences" in option.surfaces}

    def draw(self, context):
        self.layout.prop(self, "threads")


def machine_threads() -> int:
    """The add-on preferences' worker count (0, all cores, when the add-on's preferences are absent)."""
    addon = bpy.context.preferences.addons.get(__package__)
    return addon.preferences.threads if addon is not None and addon.preferences is not None else 0


classes = (SSDOSceneSettings, SSDOPreferences)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.ssdo = PointerProperty(type=SSDOSceneSettings)


def unregister():
    del bpy.types.Scene.ssdo
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
