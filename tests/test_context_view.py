"""Light from beyond the frame: a context view around the frame (ssdo_addon/scene/context.py)."""

import numpy as np
import pytest

from ssdo_addon import SSDOSettings, compute_ssdo
from ssdo_addon.errors import SSDOInputError
from ssdo_addon.lighting.compute import trace_camera
from ssdo_addon.scene.context import ContextView, widened_camera
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes

# A street seen from 3 m straight above, and a lit wall beside it that the frame never shows:
# 1.2 m high, 3 m long, 2 m to the left of the frame's centre line.
WALL = Box((-2.2, -1.5, 0.0), (-2.0, 1.5, 1.2), (1.0, 1.0, 1.0))
STREET = Box((-50, -50, -1), (50, 50, 0))


def _street(settings, border=(160, 120)):
    camera = look_at_camera((0, 0, 3), (0, 0, 0), 160, 120, fov_deg=50, up=(0, 1, 0))
    frame = render_boxes(camera, [STREET, WALL])
    traced = trace_camera(camera, settings)
    wide = widened_camera(traced, *border)
    around = render_boxes(wide, [STREET, WALL])
    context = ContextView(position=around.position, normal=around.normal, radiance=around.radiance,
                          mask=around.mask, camera=wide)
    return camera, frame, context


def _view_factor_to_wall(point, cells=300) -> float:
    """Horizontal floor point to the wall's face at x = -2 (midpoint quadrature of
    cos1 cos2 / (pi r^2) over the face)."""
    y = np.linspace(-1.5, 1.5, cells + 1)
    z = np.linspace(0.0, 1.2, cells + 1)
    yc, zc = np.meshgrid(0.5 * (y[1:] + y[:-1]), 0.5 * (z[1:] + z[:-1]))
    dx, dy, dz = -2.0 - point[0], yc - point[1], zc - point[2]
    r2 = dx * dx + dy * dy + dz * dz
    cos_floor, cos_wall = dz / np.sqrt(r2), -dx / np.sqrt(r2)
    return float((cos_floor * cos_wall / (np.pi * r2)).sum() * (3.0 / cells) * (1.2 / cells))


def test_a_wall_off_screen_lights_the_street_with_its_view_factor_through_the_context_view():
    settings = SSDOSettings(samples=16, steps=32, resolution=1, smoothing=0)
    camera, frame, context = _street(settings)
    assert not np.any(frame.object_id == 1)                           # the frame never shows the wall
    run = lambda view: compute_ssdo(frame.position, frame.normal, camera, radiance=frame.radiance,
                                    mask=frame.mask, settings=settings, context=view)
    x, y = frame.position[..., 0], frame.position[..., 1]
    band = frame.mask & (np.abs(x + 1.15) < 0.05) & (np.abs(y) < 0.3)
    expected = np.mean([_view_factor_to_wall((px, py, 0.0)) for px, py in zip(x[band], y[band])])
    assert 0.1 < expected < 0.3
    lit = run(context)
    assert lit.indirect[band, 0].mean() == pytest.approx(expected, rel=0.10)
    assert run(None).indirect[band, 0].mean() == 0.0


def test_where_the_frame_holds_its_senders_the_context_changes_nothing_but_adds():
    """The wall inside the frame: the context view (the open street round it) darkens nothing."""
    settings = SSDOSettings(samples=8, steps=24, resolution=1, smoothing=0)
    camera = look_at_camera((0, 0, 5), (0, 0, 0), 160, 120, fov_deg=60, up=(0, 1, 0))
    boxes = [STREET, Box((-1.2, -1.5, 0.0), (-1.0, 1.5, 1.2), (1.0, 0.5, 0.2))]
    frame = render_boxes(camera, boxes)
    wide = widened_camera(camera, 40, 30)
    around = render_boxes(wide, boxes)
    context = ContextView(position=around.position, normal=around.normal, radiance=around.radiance,
                          mask=around.mask, camera=wide)
    run = lambda view: compute_ssdo(frame.position, frame.normal, camera, radiance=frame.radiance,
                                    mask=frame.mask, environment=(0.3, 0.6, 0.9), settings=settings, context=view)
    alone, widened = run(None), run(context)
    near = frame.mask & (frame.object_id == 0) & (np.abs(frame.position[..., 0] + 0.6) < 0.2) \
        & (np.abs(frame.position[..., 1]) < 0.5)
    assert widened.indirect[near].mean() == pytest.approx(alone.indirect[near].mean(), rel=0.05)
    assert widened.direct[near].mean() == pytest.approx(alone.direct[near].mean(), rel=0.05)
    assert np.isfinite(widened.direct).all() and np.isfinite(widened.indirect).all()


def test_a_context_view_that_is_not_the_frame_widened_is_refused_in_one_line():
    settings = SSDOSettings(samples=4, steps=8, resolution=1)
    camera, frame, context = _street(settings, border=(10, 10))
    shifted = look_at_camera((0.1, 0, 3), (0.1, 0, 0), 180, 140, fov_deg=55, up=(0, 1, 0))
    for wrong, message in ((ContextView(context.position[:-1], context.normal[:-1], context.camera), "pass"),
                           (ContextView(context.position, context.normal, shifted), "widened")):
        with pytest.raises(SSDOInputError, match=message):
            compute_ssdo(frame.position, frame.normal, camera, mask=frame.mask, settings=settings, context=wrong)
    with pytest.raises(SSDOInputError, match="bitmask"):
        compute_ssdo(frame.position, frame.normal, camera, mask=frame.mask, context=context,
                     settings=settings.with_(mode="classic", radius=1.0))


def test_an_exr_holding_its_context_view_is_lit_again_with_it_to_the_bit(tmp_path, capfd):
    """What Render SSDO writes with EXR Passes: the frame's passes and, as a part of its own, the
    context view; `passes` of that file lights it with the context, to the same bits."""
    from ssdo_addon.commands.cli import main
    from ssdo_addon.files import exr_io, provenance
    from ssdo_addon.files.passes import context_layers
    from ssdo_addon.lighting.recipe import NORMAL_RENDER, light_passes

    settings = SSDOSettings()
    camera = look_at_camera((0, 0, 3), (0, 0, 0), 160, 120, fov_deg=50, up=(0, 1, 0)).as_stored()
    frame = render_boxes(camera, [STREET, WALL])
    wide = widened_camera(trace_camera(camera, settings), 160, 120).as_stored()
    around = render_boxes(wide, [STREET, WALL])
    context = ContextView(position=around.position, normal=around.normal, radiance=around.radiance,
                          mask=around.mask, camera=wide, albedo=np.full(around.position.shape, 0.5, np.float32))
    albedo = np.full(frame.position.shape, 0.5, np.float32)
    source = tmp_path / "frame.exr"
    exr_io.write_layers(source, {"Position": frame.position, "Normal": frame.normal, "Diffuse Color": albedo,
                                 "Diffuse Direct": frame.radiance / 0.5,
                                 "Depth": np.where(frame.mask, 3.0, 1e10).astype(np.float32)[..., None]},
                        camera=camera, letters={"Position": "XYZ", "Normal": "XYZ", "Depth": "Z"},
                        direct_has_world=True, attributes={provenance.CONTEXT_VIEW_ATTRIBUTE: 25.0},
                        context=context_layers(context))
    from ssdo_addon.files.passes import load_context, load_passes

    passes = load_passes(source)
    expected = light_passes(passes, camera, settings, NORMAL_RENDER, context=load_context(source))
    alone = light_passes(passes, camera, settings, NORMAL_RENDER)
    capfd.readouterr()
    assert main(["passes", str(source), "-o", str(tmp_path / "again.exr")]) == 0
    assert "lit with the 25.0 % context view" in capfd.readouterr().err
    exr = exr_io.open_exr(tmp_path / "again.exr")
    try:
        indirect = exr_io.read_pass(exr, [f"ViewLayer.SSDO Indirect.{c}" for c in "RGB"])
    finally:
        exr.close()
    np.testing.assert_array_equal(indirect, expected.indirect.astype(np.float16).astype(np.float32))
    assert expected.indirect.mean() > 1.5 * alone.indirect.mean()          # the wall the frame never shows
    assert exr_io.view_layers(exr_io.open_exr(source)) == ["ViewLayer"]     # the context is no view layer


def test_bounces_through_a_context_view_add_light_and_are_the_same_on_any_worker_count():
    # the recorded marches of the frame's cells and the context's (bounces._marched_in_parts)
    settings = SSDOSettings(samples=4, steps=16, resolution=1, smoothing=0)
    camera, frame, context = _street(settings, border=(40, 30))
    albedo = np.where(frame.mask[..., None], np.float32(0.8), np.float32(0)) * np.ones(3, np.float32)
    context = ContextView(position=context.position, normal=context.normal, radiance=context.radiance,
                          mask=context.mask, camera=context.camera,
                          albedo=np.where(context.mask[..., None], np.float32(0.8), np.float32(0)) * np.ones(3))
    run = lambda bounces, threads: compute_ssdo(
        frame.position, frame.normal, camera, radiance=frame.radiance, mask=frame.mask, albedo=albedo,
        environment=(0.3, 0.6, 0.9), settings=settings.with_(diffuse_bounces=bounces, threads=threads),
        context=context)
    one, four = run(1, 1), run(4, 1)
    street = frame.mask & (frame.object_id == 0)
    assert four.indirect[street].mean() > 1.05 * one.indirect[street].mean()
    again = run(4, 2)
    assert again.indirect.tobytes() == four.indirect.tobytes() and again.direct.tobytes() == four.direct.tobytes()
