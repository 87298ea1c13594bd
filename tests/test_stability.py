"""Hostile input: every case gives finite, sensible layers or one clear SSDOInputError."""

import numpy as np
import pytest
from conftest import plane_scene, wall_scene

from ssdo_addon import Camera, SSDOInputError, SSDOSettings, compute_ssdo
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes


def assert_sane(result, shape):
    assert result.direct.shape == shape + (3,) and result.indirect.shape == shape + (3,)
    assert result.ao.shape == shape
    for layer in (result.direct, result.indirect, result.ao):
        assert layer.dtype == np.float32
        assert np.all(np.isfinite(layer))
        assert np.all(layer >= 0)
    assert np.all(result.ao <= 1)
    assert result.stats["non_finite_repaired"] == 0


def run(position, normal, camera, **kwargs):
    settings = kwargs.pop("settings", SSDOSettings(samples=8, radius=0.5))
    return compute_ssdo(position, normal, camera, settings=settings, **kwargs)


def test_nan_inf_and_zero_normals_and_positions_become_background():
    camera, scene = wall_scene(64, 48, wall_color=(1, 1, 1))
    position, normal = scene.position.copy(), scene.normal.copy()
    normal[5:10, 5:20] = np.nan
    normal[20:25, 5:20] = 0.0
    normal[30:32, :] = np.inf
    position[12:15, 30:40] = np.nan
    position[40:42, 30:40] = -np.inf
    result = run(position, normal, camera, radiance=scene.radiance)
    assert_sane(result, (48, 64))
    for rows, cols in ((slice(5, 10), slice(5, 20)), (slice(20, 25), slice(5, 20)), (slice(30, 32), slice(None)),
                       (slice(12, 15), slice(30, 40)), (slice(40, 42), slice(30, 40))):
        assert np.all(result.direct[rows, cols] == 0) and np.all(result.ao[rows, cols] == 1)


def test_the_padding_ring_is_background_whatever_the_memory_held():
    """Samples past the border are clamped onto the one-pixel ring around the G-buffer, which must
    read as nothing there (+inf depth, zero position and normal): its planes are made without
    zeroing the pixels inside (gbuffer._ringed), so the memory is dirtied with NaN first."""
    from ssdo_addon.estimators.gbuffer import prepare_gbuffer

    camera, scene = wall_scene(64, 48, wall_color=(1, 1, 1))
    position, normal = scene.position.copy(), scene.normal.copy()
    normal[5:9, 3:30] = 0.0                    # sky, and passes that cannot be used: background
    position[20:22, 10:50] = np.nan
    for _ in range(3):
        dirty = [np.full((3, 66 * 50), np.nan, np.float32) for _ in range(4)]
        del dirty
        g = prepare_gbuffer(position, normal, camera, radiance=scene.radiance, workers=2)
        for planes, fill in ((g.position_pad, 0.0), (g.normal_pad, 0.0), (g.radiance_pad, 0.0),
                             (g.depth_pad[None], np.inf)):
            framed = planes.reshape(planes.shape[0], 50, 66)
            ring = np.concatenate([framed[:, 0], framed[:, -1], framed[:, :, 0], framed[:, :, -1]], axis=1)
            assert np.all(ring == fill)
            # background inside the frame reads the same: the upsampler's weights rely on its zero normal
            assert np.all(g.unpadded(planes)[:, ~g.valid] == fill)
        assert np.all(np.isfinite(g.unpadded(g.position_pad)))
        assert g.valid.sum() == 64 * 48 - 4 * 27 - 2 * 40


def test_unnormalised_and_filtered_normals_are_normalised():
    camera, scene = plane_scene()
    short = scene.normal * np.float32(0.2)   # Cycles filters normals at silhouettes: length < 1
    a = run(scene.position, scene.normal, camera, mask=scene.mask)
    b = run(scene.position, short, camera, mask=scene.mask)
    np.testing.assert_array_equal(a.ao, b.ao)


def test_float16_passes_give_the_same_image_as_float32():
    camera, scene = wall_scene(64, 48, wall_color=(1, 0.5, 0))
    full = run(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask)
    half = run(scene.position.astype(np.float16), scene.normal.astype(np.float16), camera,
               radiance=scene.radiance.astype(np.float16), mask=scene.mask)
    assert_sane(half, (48, 64))
    assert np.mean(np.abs(full.ao - half.ao)) < 0.01


@pytest.mark.parametrize("width, height", [(1, 1), (1, 9), (9, 1), (2, 3)])
def test_tiny_images(width, height):
    camera = look_at_camera((0, -1, 4), (0, 0, 0), width, height, fov_deg=10.0)
    plane = render_boxes(camera, [Box((-50, -50, -1), (50, 50, 0))])     # an open floor: nothing occludes
    assert plane.mask.all()
    result = run(plane.position, plane.normal, camera, radiance=np.ones((height, width, 3), np.float32),
                 environment=(2, 2, 2))
    assert_sane(result, (height, width))
    np.testing.assert_allclose(result.direct, 2.0, rtol=1e-5)


@pytest.mark.parametrize("radius", [1e-6, 1e-3, 1e3, 1e6])
@pytest.mark.parametrize("samples", [1, 256])
@pytest.mark.parametrize("mode", ["classic", "marched", "bitmask"])
def test_extreme_radii_and_sample_counts(radius, samples, mode):
    camera, scene = wall_scene(48, 36, wall_color=(1, 1, 1))
    result = run(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                 settings=SSDOSettings(samples=samples, radius=radius, mode=mode, thickness=0.1))
    assert_sane(result, (36, 48))
    if radius <= 1e-3:  # far below a pixel: nothing can occlude
        np.testing.assert_allclose(result.ao[scene.mask], 1.0, atol=1e-6)


def test_huge_world_coordinates_beyond_float32_range_are_background():
    camera, scene = plane_scene()
    position = scene.position.copy()
    position[:10] = 1e20
    result = run(position, scene.normal, camera, mask=scene.mask)
    assert_sane(result, scene.mask.shape)
    assert np.all(result.ao[:10] == 1) and np.all(result.direct[:10] == 0)


def test_all_background_image_is_skipped():
    camera, _ = plane_scene()
    zeros = np.zeros((48, 64, 3), np.float32)
    result = run(zeros, zeros, camera)
    assert result.stats["geometry_pixels"] == 0
    assert np.all(result.direct == 0) and np.all(result.ao == 1)


@pytest.mark.parametrize("change, message", [
    (dict(position=np.zeros((48, 64), np.float32)), "position"),
    (dict(normal=np.zeros((40, 64, 3), np.float32)), "normal pass is 64x40"),
    (dict(radiance=np.zeros((48, 64, 2), np.float32)), "radiance"),
    (dict(mask=np.ones((48, 60), bool)), "mask"),
    (dict(position=None), "position pass is missing"),
    (dict(position=np.full((48, 64, 3), "a")), "numbers"),
])
def test_bad_passes_are_named_in_the_error(change, message):
    camera, scene = plane_scene()
    arguments = dict(position=scene.position, normal=scene.normal, radiance=None, mask=None) | change
    with pytest.raises(SSDOInputError, match=message):
        compute_ssdo(camera=camera, **arguments)


@pytest.mark.parametrize("settings, message", [
    (dict(samples=0), "samples"), (dict(samples=257), "samples"), (dict(samples=2.5), "samples"),
    (dict(radius=-0.5), "radius"), (dict(radius=1e-9), "radius"),
        (dict(radius=0.0, mode="classic"), "radius 0 .the whole frame. needs mode bitmask"), (dict(radius=float("nan")), "radius"), (dict(radius=1e7), "radius"),
    (dict(bounce=-1), "bounce"), (dict(seed=-3), "seed"), (dict(threads=-1), "threads"),
    (dict(mode="fast"), "mode"), (dict(steps=0), "steps"), (dict(thickness=-1.0), "thickness"),
])
def test_bad_settings_are_named_in_the_error(settings, message):
    with pytest.raises(SSDOInputError, match=message):
        SSDOSettings(**settings).validated()


def test_camera_of_another_resolution_is_rejected():
    camera, scene = plane_scene()
    other = Camera(32, 24, camera.world_to_camera, camera.world_to_ndc)
    with pytest.raises(SSDOInputError, match="camera is for 32x24"):
        compute_ssdo(scene.position, scene.normal, other)


def test_missing_and_panoramic_and_broken_cameras_are_rejected():
    camera, scene = plane_scene()
    with pytest.raises(SSDOInputError, match="camera is required"):
        compute_ssdo(scene.position, scene.normal, None)
    with pytest.raises(SSDOInputError, match="panoramic"):
        Camera.from_dict(camera.to_dict() | {"type": "PANO"})
    with pytest.raises(SSDOInputError, match="missing world_to_ndc"):
        Camera.from_dict({"width": 4, "height": 4, "world_to_camera": np.eye(4).tolist()})
    with pytest.raises(SSDOInputError, match="NaN"):
        Camera(4, 4, np.eye(4), np.full((4, 4), np.nan))
    with pytest.raises(SSDOInputError, match="not invertible"):
        Camera(4, 4, np.zeros((4, 4)), camera.world_to_ndc)
