"""Properties > Render > SSDO: the buttons and what the last run did on top, the settings in
sub-panels (Estimator, Passes, Output, Last Run) whose rows come from the one declaration of each
setting (ssdo_addon/options.py), with Apply on Render as the panel's header toggle."""

import bpy

from ssdo_addon.options import BY_NAME, EXR_WRITTEN, PANEL_SECTIONS

from ..pipeline import world_apart
from .presets import SSDO_PT_presets

# The settings of what lies beyond the frame, in the panel one choice (properties.BEYOND_FRAME).
BEYOND_FRAME_SETTINGS = ("guard_band", "context_view", "auto_context")


class _SSDOPanel:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"


class SSDO_PT_render(_SSDOPanel, bpy.types.Panel):
    bl_label = "SSDO"
    bl_idname = "SSDO_PT_render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(context.scene.ssdo, "apply_on_render", text="Apply on Render")

    def draw_header_preset(self, context):
        SSDO_PT_presets.draw_panel_header(self.layout)

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.operator("ssdo.render", icon="RENDER_STILL")
        row.operator("ssdo.update", icon="FILE_REFRESH")
        layout.operator("ssdo.calibrate", icon="DRIVER_DISTANCE")
        if context.scene.ssdo.apply_on_render:
            box = layout.box()
            box.label(text="Apply on Render: each frame's finished frame goes to", icon="INFO")
            box.label(text="the output path, numbered; the render's own files stay as rendered")
            if context.scene.render.engine.startswith("BLENDER_EEVEE"):
                reason = world_apart.reason_not_apart(context.scene, context.scene.ssdo)
                if reason is None:
                    box.label(text="Eevee: the world's light is traced by Cycles after each frame")
                else:
                    box.label(text=f"Eevee: frames kept as rendered ({reason})", icon="ERROR")


def _section_panel(title: str, names: tuple):
    """A sub-panel drawing the declared settings `names` (with the hints a row needs)."""

    def draw(self, context):
        settings = context.scene.ssdo
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        column = layout.column()
        for name in names:
            if name == "steps" and settings.mode == "CLASSIC":
                continue
            if name in BEYOND_FRAME_SETTINGS:    # the three drawn as one choice and its share
                if name == BEYOND_FRAME_SETTINGS[0]:
                    column.prop(settings, "beyond_frame")
                    if settings.beyond_frame in ("CONTEXT", "GUARD"):
                        column.prop(settings, "beyond_share")
                continue
            if name == "radius":
                column.prop(settings, "whole_frame")
            row = column.row()
            if name == "radius":
                row.active = not settings.whole_frame          # the whole frame: no distance to set
            needs = BY_NAME[name].active_when
            if needs:
                row.active = any(getattr(settings, need) for need in needs)     # greyed: it does nothing now
            row.prop(settings, name)
            if name == "radius" and settings.radius == 0 and settings.mode != "BITMASK":
                column.label(text=f"{settings.mode.title()} needs a Reach: switch Whole Frame off", icon="ERROR")
        if title == "Output":
            row = column.row()
            row.active = any(getattr(settings, need) for need in EXR_WRITTEN)     # where the files go
            row.prop(settings, "output_path")

    return type(f"SSDO_PT_{title.lower().replace(' ', '_')}", (_SSDOPanel, bpy.types.Panel), {
        "bl_label": title, "bl_parent_id": "SSDO_PT_render", "bl_options": {"DEFAULT_CLOSED"}, "draw": draw})


class SSDO_PT_last_run(_SSDOPanel, bpy.types.Panel):
    bl_label = "Last Run"
    bl_parent_id = "SSDO_PT_render"

    @classmethod
    def poll(cls, context):
        return bool(context.scene.ssdo.last_report)

    def draw(self, context):
        settings = context.scene.ssdo
        column = self.layout.column(align=True)
        lines = settings.last_summary.splitlines() or settings.last_report.split("; ")[:3]
        for line in lines:
            column.label(text=line)


class SSDO_PT_last_run_details(_SSDOPanel, bpy.types.Panel):
    """Everything the last run's report says, one part a line (the Last Run panel's three lines
    are its summary)."""

    bl_label = "Details"
    bl_parent_id = "SSDO_PT_last_run"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        column = self.layout.column(align=True)
        for part in context.scene.ssdo.last_report.split("; "):
            column.label(text=part)


SECTION_PANELS = tuple(_section_panel(title, names) for title, names in PANEL_SECTIONS)
