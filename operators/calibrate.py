"""Calibrate (`bpy.ops.ssdo.calibrate`): fit radius, bounce and thickness to a small Cycles reference.

Renders the current frame small (CALIBRATION_WIDTH pixels wide): once the passes SSDO reads, once
a low-sample Cycles image with exactly one diffuse bounce and the real world. Then it lights the
small passes for a grid of radii and bounce strengths, then (for the marching modes) for a range
of thicknesses at the best pair, then for the bounce again at the best thickness, and keeps the
values whose lit diffuse image is closest to the reference (relative RMSE over interior geometry
pixels, the benchmark's metric). Thickness is fitted too because the benchmark found it the most
scene-dependent setting: the best value differed by 2x between its scenes. The scene's settings
are restored afterwards except the fitted values.
"""

from __future__ import annotations

import os
import tempfile

import bpy
import numpy as np

from ..ssdo_addon import SSDOInputError, compute_ssdo
from ..ssdo_addon.metrics import interior_mask, relative_rmse
from ..ssdo_addon.passes import lit_image, load_passes
from . import compat, pass_render, scene_inputs
from .render import report_failure
from .scene_state import SettingsGuard

CALIBRATION_WIDTH = 96
REFERENCE_SAMPLES = 64
RADIUS_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
BOUNCES = (0.5, 1.0, 1.5, 2.0, 3.0)
THICKNESS_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)


def _small(guard, scene):
    width, height = scene_inputs.render_size(scene)
    percent = max(1, min(100, round(100 * CALIBRATION_WIDTH / max(width, 1) * scene.render.resolution_percentage / 100)))
    guard.set(scene.render, "resolution_percentage", percent)


def _reference(scene, view_layer, folder) -> np.ndarray:
    """The diffuse image of a small one-bounce Cycles render: (DiffDir + DiffInd) x DiffCol + Emit."""
    guard = SettingsGuard()
    try:
        render, cycles = scene.render, scene.cycles
        guard.set(render, "engine", "CYCLES")
        for name, value in (("samples", REFERENCE_SAMPLES), ("use_denoising", False), ("max_bounces", 1),
                            ("diffuse_bounces", 1), ("glossy_bounces", 0), ("transmission_bounces", 0),
                            ("volume_bounces", 0), ("filter_width", pass_render.NARROWEST_PIXEL_FILTER)):
            guard.set(cycles, name, value)
        guard.set(render, "use_compositing", False)
        guard.set(render, "use_sequencer", False)
        for layer in scene.view_layers:
            guard.set(layer, "use", layer == view_layer)
        for flag in pass_render.PASS_FLAGS + ("use_pass_diffuse_indirect",):
            guard.set(view_layer, flag, True)
        compat.set_multilayer_exr(guard, render.image_settings)
        path = os.path.join(folder, "reference.exr")
        guard.set(render, "filepath", path)
        bpy.ops.render.render(write_still=True, scene=scene.name, layer=view_layer.name)
    finally:
        guard.restore()
    from ..ssdo_addon import exr_io
    exr = exr_io.open_exr(path)
    try:
        layer = exr_io.view_layers(exr)[0]
        read = {kind: exr_io.read_pass(exr, exr_io.find_pass(exr, layer, kind))
                for kind in ("diffuse_color", "diffuse_direct", "diffuse_indirect", "emission")}
    finally:
        exr.close()
    return (read["diffuse_direct"] + read["diffuse_indirect"]) * read["diffuse_color"] + read["emission"]


def calibrate(scene, view_layer) -> dict:
    """Fit radius and bounce; returns what was tried and chosen (and sets them on scene.ssdo)."""
    settings = scene.ssdo
    scene_inputs.check_camera(scene)
    guard = SettingsGuard()
    with tempfile.TemporaryDirectory(prefix="ssdo_calibrate_") as folder:
        try:
            _small(guard, scene)
            _, camera = pass_render.render_passes(scene, view_layer, "CYCLES", settings.gbuffer_samples,
                                                  os.path.join(folder, "passes.exr"))
            passes = load_passes(os.path.join(folder, "passes.exr"), view_layer=view_layer.name)
            reference = _reference(scene, view_layer, folder)
            environment, _ = scene_inputs.world_light(scene)
        finally:
            guard.restore()
    if not passes.mask.any():
        raise SSDOInputError("nothing is visible from the camera: every pixel is background")
    base = settings.kernel_settings()
    scored = interior_mask(passes.mask)
    if not scored.any():
        scored = passes.mask

    def error(radius, bounce, thickness):
        candidate = base.with_(radius=radius, bounce=bounce, thickness=thickness)
        result = compute_ssdo(passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask,
                              environment=environment, settings=candidate, albedo=passes.diffuse_color)
        return relative_rmse(lit_image(passes, result), reference, scored)

    tried = {}

    def best(candidates):
        for key in candidates:
            if key not in tried:
                tried[key] = error(*key)
        finite = {key: tried[key] for key in candidates if np.isfinite(tried[key])}
        if not finite:
            raise SSDOInputError("the calibration reference is black: nothing to fit against")
        return min(finite.items(), key=lambda item: item[1])

    start = (base.radius, base.bounce, base.thickness)
    before = best([start])[1]
    (radius, bounce, thickness), after = best([start] + [(base.radius * f, b, base.thickness)
                                                         for f in RADIUS_FACTORS for b in BOUNCES])
    if base.mode != "classic" and base.thickness > 0:
        (radius, bounce, thickness), after = best([(radius, bounce, thickness)] + [
            (radius, bounce, base.thickness * f) for f in THICKNESS_FACTORS])
        (radius, bounce, thickness), after = best([(radius, bounce, thickness)] + [
            (radius, b, thickness) for b in BOUNCES])
    settings.radius, settings.bounce, settings.thickness = radius, bounce, thickness
    settings.last_report = (f"calibrated: radius {base.radius:.3g} -> {radius:.3g}, bounce {base.bounce:.3g} -> "
                            f"{bounce:.3g}, thickness {base.thickness:.3g} -> {thickness:.3g}; error {before:.3f} -> "
                            f"{after:.3f} (relative RMSE, {len(tried)} tried)")
    return {"radius": radius, "bounce": bounce, "thickness": thickness, "before": before, "after": after,
            "tried": len(tried)}


class SSDO_OT_calibrate(bpy.types.Operator):
    """Fit Radius, Bounce and Thickness to a small one-bounce Cycles render of this frame"""

    bl_idname = "ssdo.calibrate"
    bl_label = "Calibrate"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            calibrate(context.scene, context.view_layer)
        except Exception as error:
            report_failure(self, error)
            return {"CANCELLED"}
        self.report({"INFO"}, f"SSDO {context.scene.ssdo.last_report}")
        return {"FINISHED"}
