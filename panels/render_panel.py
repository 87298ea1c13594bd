"""Properties > Render > SSDO."""

import bpy


class SSDO_PT_render(bpy.types.Panel):
    bl_label = "SSDO"
    bl_idname = "SSDO_PT_render"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(context.scene.ssdo, "apply_on_render", text="")

    def draw(self, context):
        settings = context.scene.ssdo
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False

        layout.prop(settings, "mode")
        column = layout.column(align=True)
        # in Bitmask mode a sample is a slice: two directions and 32 sectors of the hemisphere
        column.prop(settings, "samples", text="Slices" if settings.mode == "BITMASK" else "Samples")
        column.prop(settings, "radius", text="Radius (0: whole frame)" if settings.radius == 0 else "Radius")
        if settings.radius == 0 and settings.mode != "BITMASK":
            column.label(text=f"{settings.mode.title()} needs a radius in scene units", icon="ERROR")
        column.prop(settings, "bounce")
        column.prop(settings, "world_light")
        if settings.mode != "CLASSIC":
            column.prop(settings, "steps")
        column.prop(settings, "thickness")
        column.prop(settings, "resolution")
        column = layout.column()
        column.prop(settings, "denoise")
        row = column.row()
        row.enabled = settings.denoise
        row.prop(settings, "smoothing")
        column.prop(settings, "seed")

        column = layout.column(heading="Passes")
        column.prop(settings, "gbuffer_engine")
        column.prop(settings, "gbuffer_samples")
        column.prop(settings, "denoise_passes")
        column.prop(settings, "filtered_frame")
        column.prop(settings, "guard_band")

        if settings.apply_on_render:
            box = layout.box()
            box.label(text="Apply on Render: each frame's SSDO Lit goes to its ssdo_#### files;", icon="INFO")
            box.label(text="the composite is the render as is (world light traced by the render)")

        column = layout.column(heading="Outputs")
        column.prop(settings, "output_compositor")
        column.prop(settings, "output_exr")
        column.prop(settings, "output_path")

        row = layout.row(align=True)
        row.operator("ssdo.render", icon="RENDER_STILL")
        row.operator("ssdo.update", icon="FILE_REFRESH")
        layout.operator("ssdo.calibrate", icon="DRIVER_DISTANCE")
        if settings.last_report:
            box = layout.box()
            box.label(text="Last run", icon="INFO")
            for part in settings.last_report.split("; "):
                box.label(text=part)
