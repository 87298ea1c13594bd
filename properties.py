"""The scene's SSDO settings: one PropertyGroup, saved with the .blend (scene.ssdo).

Every setting that is also a command-line option or a farm parameter is declared once, in
ssdo_addon/options.py, and its property is made from that declaration here; only what exists in
Blender alone (Apply on Render, the output path, the last report) is written out below.
"""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ssdo_addon.config.settings import MAX_CONTEXT_VIEW, MAX_GUARD_BAND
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


# Reach a scene gets when Whole Frame is switched off and it had none of its own: a room's or a
# street's width, in scene units (the reach the Bitmask march had before it reached the whole frame).
DEFAULT_REACH = 4.0


def _whole_frame(settings) -> bool:
    return settings.radius == 0.0


def _set_whole_frame(settings, whole: bool) -> None:
    """Reach 0 (the whole frame) on, or the reach the scene had before (DEFAULT_REACH if none) back."""
    if whole and settings.radius > 0:
        settings["kept_reach"] = settings.radius
        settings.radius = 0.0
    elif not whole and settings.radius == 0:
        settings.radius = float(settings.get("kept_reach", DEFAULT_REACH))


# The panel's one choice of how far SSDO looks beyond the frame, over the three settings the
# commands, the farm and the presets name (guard_band, context_view, auto_context).
BEYOND_FRAME = (("AUTO", "Auto", "A 25 % context view where surfaces run on past the frame, none where the frame "
                                 "holds the space whole", 0),
                ("CONTEXT", "Context View", "A coarse wider view rendered around the frame, the share below", 1),
                ("GUARD", "Guard Band", "The passes rendered with a border of the share below, cropped after", 2),
                ("OFF", "Off", "Only what the frame shows", 3))
# The share a choice starts from when the scene had none of its own (the Final preset's context,
# a tenth of the frame for a border).
DEFAULT_SHARES = {"CONTEXT": 25.0, "GUARD": 10.0}


def _beyond_frame(settings) -> int:
    if settings.context_view > 0:
        return 1
    if settings.guard_band > 0:
        return 2
    return 0 if settings.auto_context else 3


def _set_beyond_frame(settings, choice: int) -> None:
    name = BEYOND_FRAME[choice][0]
    if settings.context_view > 0:
        settings["kept_context_view"] = settings.context_view
    if settings.guard_band > 0:
        settings["kept_guard_band"] = settings.guard_band
    settings.auto_context = name == "AUTO"
    settings.context_view = settings.get("kept_context_view", DEFAULT_SHARES["CONTEXT"]) if name == "CONTEXT" else 0.0
    settings.guard_band = settings.get("kept_guard_band", DEFAULT_SHARES["GUARD"]) if name == "GUARD" else 0.0


def _beyond_share(settings) -> float:
    return settings.context_view if settings.context_view > 0 else settings.guard_band


def _set_beyond_share(settings, share: float) -> None:
    if settings.context_view > 0:
        settings.context_view = max(share, 0.1)
    elif settings.guard_band > 0:
        settings.guard_band = min(max(share, 0.1), MAX_GUARD_BAND)


class SSDOSceneSettings(bpy.types.PropertyGroup):
    """Settings of SSDO for this scene."""

    __annotations__ = {option.name: _property(option) for option in OPTIONS if "panel" in option.surfaces}
    __annotations__.update(
        beyond_frame=EnumProperty(
            name="Beyond the Frame", description="How far past its border SSDO looks for what lights and "
                                                 "shadows the frame", items=BEYOND_FRAME,
            get=_beyond_frame, set=_set_beyond_frame),
        beyond_share=FloatProperty(
            name="Share", description="How much wider than the frame, on every side", subtype="PERCENTAGE",
            min=0.1, max=MAX_CONTEXT_VIEW, soft_max=100.0, get=_beyond_share, set=_set_beyond_share),
        whole_frame=BoolProperty(
            name="Whole Frame", description="Light and shadow reach across the whole frame (Bitmask); off, as far "
                                            "as Reach", get=_whole_frame, set=_set_whole_frame),
        apply_on_render=BoolProperty(
            name="Apply on Render",
            description="Light every F12 and animation render of this scene and write its finished frames to "
                        "the output path",
            default=False),
        output_path=StringProperty(
            name="Output", description="The EXR file or folder, '#' for the frame number (a folder gets "
                                       "ssdo_####.exr)",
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
