"""Presets through Blender's own preset system: a menu in the SSDO panel's header lists the shipped
presets (ssdo_addon/options.py PRESETS, written into the user's presets/ssdo folder when missing)
and the user's own, which the + button saves (every declared panel setting)."""

import os

import bpy
from bl_operators.presets import AddPresetBase
from bl_ui.utils import PresetPanel

from ssdo_addon.options import OPTIONS, PRESETS

PRESET_SUBDIR = "ssdo"


class SSDO_MT_presets(bpy.types.Menu):
    bl_label = "SSDO Presets"
    preset_subdir = PRESET_SUBDIR
    preset_operator = "script.execute_preset"
    draw = bpy.types.Menu.draw_preset


class SSDO_OT_add_preset(AddPresetBase, bpy.types.Operator):
    """Save the SSDO settings of this scene as a preset, or remove one"""

    bl_idname = "ssdo.add_preset"
    bl_label = "Add SSDO Preset"
    preset_menu = "SSDO_MT_presets"
    preset_subdir = PRESET_SUBDIR
    preset_defines = ["ssdo = bpy.context.scene.ssdo"]
    preset_values = [f"ssdo.{option.name}" for option in OPTIONS if "panel" in option.surfaces]


class SSDO_PT_presets(PresetPanel, bpy.types.Panel):
    bl_label = "SSDO Presets"
    preset_subdir = PRESET_SUBDIR
    preset_operator = "script.execute_preset"
    preset_add_operator = "ssdo.add_preset"


def preset_text(values: dict) -> str:
    """A preset file as Blender writes one: Python that sets the scene's settings."""
    kinds = {option.name: option.kind for option in OPTIONS}
    lines = ["import bpy", "ssdo = bpy.context.scene.ssdo"]
    for name, value in values.items():
        lines.append(f"ssdo.{name} = {value.upper()!r}" if kinds[name] == "enum" else f"ssdo.{name} = {value!r}")
    return "\n".join(lines) + "\n"


def install_shipped_presets() -> str:
    """Write the shipped presets into the user's presets/ssdo folder (a user's edit is kept)."""
    folder = bpy.utils.user_resource("SCRIPTS", path=os.path.join("presets", PRESET_SUBDIR), create=True)
    for name, values in PRESETS.items():
        path = os.path.join(folder, f"{name}.py")
        if not os.path.exists(path):
            with open(path, "w") as handle:
                handle.write(preset_text(values))
    return folder


classes = (SSDO_MT_presets, SSDO_OT_add_preset, SSDO_PT_presets)
