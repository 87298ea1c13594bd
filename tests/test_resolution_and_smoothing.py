"""Tracing at half and quarter resolution, the joint upsampler and the a-trous filter: the light
stays on its own surface, thin surfaces are not lost, and seeds differ only by little noise."""

import numpy as np
import pytest

from ssdo_addon import SSDOSettings, compute_ssdo
from ssdo_addon.base.metrics import relative_rmse
from ssdo_addon.errors import SSDOInputError
from ssdo_addon.estimators.denoise import atrous
from ssdo_addon.estimators.gbuffer import prepare_gbuffer
from ssdo_addon.estimators.resolution import block_sums, downsample, low_resolution_camera, trace_factor, upsample
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes, room_scene


@pytest.fixture(scope="module")
def room():
    return room_scene(240, 180)


def light(scene, **settings):
    camera, passes = scene
    return compute_ssdo(passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask,
                        settings=SSDOSettings(radius=1.5, **settings))


@pytest.mark.parametrize("factor", [2, 4])
def test_traced_pixels_land_on_the_small_cameras_pixel_centres(room, factor):
    """The kernel rebuilds positions from pixel centres: the traced pixel (k i, k j) must project to
    the centre of pixel (i, j) of the small camera, or flat surfaces would stop being flat."""
    camera, passes = room
    small = low_resolution_camera(camera, factor)
    assert (small.width, small.height) == (-(-camera.width // factor), -(-camera.height // factor))
    rows, depth = small.relative_transforms()
    p_rel = passes.position[::factor, ::factor].astype(np.float64) - small.origin_world
    q = np.einsum("rc,hwc->hwr", rows[:, :3], p_rel) + rows[:, 3]
    col, row = q[..., 0] / q[..., 2], q[..., 1] / q[..., 2]
    hit = passes.mask[::factor, ::factor]
    expect_row, expect_col = np.mgrid[0:small.height, 0:small.width] + 0.5
    assert np.abs(col - expect_col)[hit].max() < 1e-3
    assert np.abs(row - expect_row)[hit].max() < 1e-3


@pytest.mark.parametrize("factor", [2, 4])
def test_block_sums_are_numpys_own_bit_for_bit(factor):
    """The senders' block radiance sums each block written out (a fifth of the time): the same
    bits as numpy's two-axis sum, for any grid, a grid one column or one row wide included."""
    rng = np.random.default_rng(factor)
    for rows, columns in ((1, 1), (1, 5), (3, 1), (7, 2), (5, 17), (32, 480)):
        values = (rng.random((3, rows, factor, columns, factor)) * 10).astype(np.float32)
        weight = (rng.random((rows, factor, columns, factor)) > 0.3).astype(np.float32)
        expected = (values * weight[None]).sum(axis=(2, 4))
        assert block_sums(values, weight, factor).tobytes() == expected.tobytes(), (rows, columns)


def test_auto_resolution_keeps_at_least_120_traced_rows():
    assert [trace_factor(0, h) for h in (36, 200, 240, 480, 1080, 4320)] == [1, 1, 2, 4, 4, 4]
    assert trace_factor(2, 36) == 2       # a chosen resolution is kept


def test_upsampling_keeps_each_surfaces_value_on_that_surface(room):
    """Each surface lit by its own constant: after half and quarter resolution, every pixel holds
    its own surface's value (no light across an edge) or is handed back to be traced."""
    camera, passes = room
    full = prepare_gbuffer(passes.position, passes.normal, camera, mask=passes.mask)
    surface = passes.object_id * 10 + np.argmax(np.abs(passes.normal), axis=-1)     # box and face
    for factor in (2, 4):
        small = downsample(full, factor)
        values = np.where(small.valid, surface[::factor, ::factor], 0).astype(np.float32)
        layers = np.stack([values] * 7)
        out, unresolved = upsample(layers, small, full, factor)
        resolved = passes.mask & ~unresolved
        assert np.array_equal(out[3][resolved], surface[resolved].astype(np.float32))
        assert unresolved.sum() < 0.02 * passes.mask.sum()
        assert np.all(out[0][~passes.mask] == 1.0) and np.all(out[3][~passes.mask] == 0.0)


def test_a_pole_thinner_than_a_block_is_traced_at_full_resolution():
    """A pole one pixel wide falls between traced pixels; its pixels are traced where they are,
    so it keeps its own bounce instead of its neighbours'."""
    camera = look_at_camera((0.0, -6.0, 1.5), (0.0, 0.0, 1.0), 200, 150, fov_deg=50.0)
    boxes = [Box((-6, -6, -1), (6, 6, 0), (0.5, 0.5, 0.5)), Box((-6, 2, 0), (6, 2.5, 4), (0.6, 0.6, 0.6)),
             Box((0.02, -0.2, 0), (0.055, -0.165, 3), (0.0, 0.0, 0.0))]    # column 101: not a traced one
    passes = render_boxes(camera, boxes)
    pole = passes.object_id == 2
    assert np.flatnonzero(pole.any(axis=0)).tolist() == [101]      # one column wide
    half = compute_ssdo(passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask,
                        settings=SSDOSettings(radius=1.0, resolution=4))
    full = compute_ssdo(passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask,
                        settings=SSDOSettings(radius=1.0, resolution=1))
    assert half.stats["full_resolution_pixels"] >= pole.sum()
    assert np.isfinite(half.indirect).all()
    assert abs(half.ao[pole].mean() - full.ao[pole].mean()) < 0.05


def test_atrous_leaves_a_constant_alone_and_stops_at_depth_edges(room):
    camera, passes = room
    g = prepare_gbuffer(passes.position, passes.normal, camera, mask=passes.mask)
    normals, positions = g.unpadded(g.normal_pad), g.unpadded(g.position_pad)
    constant = np.full((2, g.height, g.width), 0.25, np.float32)
    smoothed = atrous(constant, normals, positions, g.depth, g.valid, 3)
    assert np.allclose(smoothed[:, g.valid], 0.25, rtol=1e-5)
    # the tall blue box stands in front of the red wall: its value must not leak onto the wall
    box = (passes.object_id == 3).astype(np.float32)[None]
    smoothed = atrous(box, normals, positions, g.depth, g.valid, 4)[0]
    wall = passes.object_id == 1
    assert smoothed[wall].max() < 1e-3
    assert smoothed[passes.object_id == 3].min() > 0.999


def test_seeds_differ_by_a_few_percent_of_the_bounce(room):
    """What a new seed changes is the estimator's residual noise: small at the defaults, and much
    larger without the a-trous filter."""
    mask = room[1].mask
    a, b = light(room, seed=1), light(room, seed=2)
    assert relative_rmse(a.indirect, b.indirect, mask) < 0.03
    raw_a, raw_b = light(room, seed=1, smoothing=0), light(room, seed=2, smoothing=0)
    assert relative_rmse(raw_a.indirect, raw_b.indirect, mask) > 2 * relative_rmse(a.indirect, b.indirect, mask)


@pytest.mark.parametrize("resolution", [2, 4])
def test_lower_resolutions_are_bit_identical_for_any_worker_count(room, resolution):
    one, two = light(room, resolution=resolution, threads=1), light(room, resolution=resolution, threads=2)
    for name in ("direct", "indirect", "ao"):
        assert getattr(one, name).tobytes() == getattr(two, name).tobytes()


@pytest.mark.parametrize("resolution, tolerance", [(2, 0.03), (4, 0.09)])
def test_lower_resolutions_keep_each_surfaces_light(room, resolution, tolerance):
    """Every surface of the room keeps its mean bounce and AO within a few percent (quarter
    resolution traces this 240x180 frame on 60x45 pixels, coarser than auto would ever go)."""
    full, coarse = light(room, resolution=1), light(room, resolution=resolution)
    ids = room[1].object_id
    for surface in range(4):
        on = ids == surface
        assert abs(coarse.indirect[on].mean() / full.indirect[on].mean() - 1) < tolerance
        assert abs(coarse.ao[on].mean() / full.ao[on].mean() - 1) < tolerance


@pytest.mark.parametrize("bad", [dict(resolution=3), dict(resolution=True), dict(smoothing=-1), dict(smoothing=6)])
def test_bad_resolution_or_smoothing_is_refused(bad):
    with pytest.raises(SSDOInputError, match=next(iter(bad))):
        SSDOSettings(**bad).validated()


@pytest.mark.parametrize("factor", [2, 4])
def test_background_beside_the_geometry_changes_no_bit_of_the_upsampled_layers(factor):
    """The upsampler skips the rows and columns that hold no geometry (an object in front of the
    sky): each surface keeps its own value, and the same frame with 8 columns of background more on
    each side upsamples, inside, to the same bits (AO 1 beside)."""
    from ssdo_addon.scene.context import widened_camera

    camera = look_at_camera((0.3, -5, 2.0), (0, 0, 0.6), 157, 101, fov_deg=40)
    scene = render_boxes(camera, [Box((-0.6, -0.5, 0.2), (0.7, 0.5, 1.0)), Box((-0.3, -0.3, -0.2), (0.2, 0.2, 0.2))])
    surface = (scene.object_id * 10 + np.argmax(np.abs(scene.normal), axis=-1)).astype(np.float32)
    pad = 8
    wide = lambda array, fill=0: np.pad(array, [(0, 0), (pad, pad)] + [(0, 0)] * (array.ndim - 2),
                                        constant_values=fill)
    full = prepare_gbuffer(scene.position, scene.normal, camera, mask=scene.mask)
    padded = prepare_gbuffer(wide(scene.position), wide(scene.normal), widened_camera(camera, pad, 0),
                             mask=wide(scene.mask, False))
    small, small_padded = downsample(full, factor), downsample(padded, factor)
    layers = np.stack([np.where(small.valid, surface[::factor, ::factor], 0)] * 7).astype(np.float32)
    layers_padded = np.pad(layers, [(0, 0), (0, 0), (pad // factor, pad // factor)])
    out, unresolved = upsample(layers, small, full, factor)
    resolved = scene.mask & ~unresolved
    assert 0.1 < scene.mask.mean() < 0.6                       # background above, below and beside
    assert np.array_equal(out[3][resolved], surface[resolved]) and np.all(out[0][~scene.mask] == 1.0)
    out_padded, unresolved_padded = upsample(layers_padded, small_padded, padded, factor)
    inside = slice(pad, pad + camera.width)
    assert np.array_equal(out_padded[:, :, inside], out) and np.array_equal(unresolved_padded[:, inside], unresolved)
    assert np.all(out_padded[0, :, :pad] == 1.0) and np.all(out_padded[1:, :, :pad] == 0.0)
