"""Calibrate (`bpy.ops.ssdo.calibrate`): fit radius, bounce and thickness to a small Cycles reference.

Renders the current frame small (CALIBRATION_WIDTH pixels wide): once the passes SSDO reads
(a Cycles pass render with Render SSDO's world-light choice and pass denoising, no guard band),
once a low-sample Cycles image with
exactly one diffuse bounce and the real world. The search itself is bpy-free
(ssdo_addon.lighting.calibration) and lights every candidate through the one recipe. The scene's settings
are restored afterwards except the fitted values.
"""

from __future__ import annotations

import os
import tempfile

import bpy
import numpy as np

from ssdo_addon.files import exr_io
from ssdo_addon.lighting import calibration
from ssdo_addon.lighting.recipe import PassContents

from .. import compat
from ..pipeline import console, pass_render, run, scene_inputs
from ..pipeline.scene_state import SettingsGuard
from .render import camera_poll, report_failure

CALIBRATION_WIDTH = 96
REFERENCE_SAMPLES = 64


def _small(guard, scene):
    width, height = scene_inputs.render_size(scene)
    percent = max(1, min(100, round(100 * CALIBRATION_WIDTH / max(width, 1) * scene.render.resolution_percentage / 100)))
    guard.set(scene.render, "resolution_percentage", percent)


def _reference(scene, view_layer, folder, bounces: int) -> np.ndarray:
    """The diffuse image of a small Cycles render with the settings' own diffuse bounces (what the
    user renders: a one-bounce reference fitted the default's four bounces darker still):
    (DiffDir + DiffInd) x DiffCol + Emit."""
    guard = SettingsGuard()
    try:
        render = scene.render
        # the pass render's engine settings (no border, motion blur, sequencer): the same pixels
        pass_render.engine_settings(guard, scene, "CYCLES", REFERENCE_SAMPLES)
        for name, value in (("use_denoising", False), ("max_bounces", bounces), ("diffuse_bounces", bounces),
                            ("glossy_bounces", 0), ("transmission_bounces", 0), ("volume_bounces", 0),
                            ("filter_width", pass_render.NARROWEST_PIXEL_FILTER)):
            guard.set(scene.cycles, name, value)
        guard.set(render, "use_compositing", False)
        pass_render.only_layer(guard, scene, view_layer)
        for flag in pass_render.PASS_FLAGS + ("use_pass_diffuse_indirect", "use_pass_combined"):
            guard.set(view_layer, flag, True)
        compat.set_multilayer_exr(guard, render.image_settings)
        path = os.path.join(folder, "reference.exr")
        guard.set(render, "filepath", path)
        with console.engine_output():
            bpy.ops.render.render(write_still=True, scene=scene.name, layer=view_layer.name)
    finally:
        pass_render.restore(guard)
    exr = exr_io.open_exr(path)
    try:
        layer = exr_io.view_layers(exr)[0]
        read = exr_io.read_passes(exr, {kind: exr_io.find_pass(exr, layer, kind) for kind in
                                        ("diffuse_color", "diffuse_direct", "diffuse_indirect", "emission")})
    finally:
        exr.close()
    return (read["diffuse_direct"] + read["diffuse_indirect"]) * read["diffuse_color"] + read["emission"]


def calibrate(scene, view_layer) -> calibration.Fit:
    """Fit radius, bounce and thickness; sets them on scene.ssdo and returns the fit."""
    settings = scene.ssdo
    scene_inputs.check_camera(scene)
    contents = PassContents.for_world_light(settings.world_light.lower(), "CYCLES")   # its passes are Cycles'
    guard = SettingsGuard()
    # its small renders are not the user's: Apply on Render stays out
    with run.running(), tempfile.TemporaryDirectory(prefix="ssdo_calibrate_") as folder:
        try:
            _small(guard, scene)
            passes, _, camera = pass_render.render_passes(scene, view_layer, "CYCLES", settings.pass_samples,
                                                          os.path.join(folder, "passes.exr"),
                                                          keep_world=contents.direct_has_world,
                                                          denoise=settings.denoise_passes)
            reference = _reference(scene, view_layer, folder, settings.kernel_settings().diffuse_bounces)
            environment = None if contents.direct_has_world else scene_inputs.world_light(scene)[0]
        finally:
            guard.restore()
    start = settings.kernel_settings()
    fitted = calibration.fit(passes, camera, start, contents, reference, environment)
    settings.radius, settings.bounce, settings.thickness = fitted.radius, fitted.bounce, fitted.thickness
    settings.last_report, settings.last_summary = fitted.describe(start), ""
    return fitted


class SSDO_OT_calibrate(bpy.types.Operator):
    """Fit Radius, Bounce and Thickness to a small Cycles render of this frame at the Diffuse Bounces set"""

    bl_idname = "ssdo.calibrate"
    bl_label = "Calibrate"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return camera_poll(cls, context)

    def execute(self, context):
        try:
            calibrate(context.scene, context.view_layer)
        except Exception as error:
            report_failure(self, error)
            return {"CANCELLED"}
        self.report({"INFO"}, f"SSDO {context.scene.ssdo.last_report}")
        return {"FINISHED"}
