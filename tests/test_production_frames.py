"""Faults that only show on production frames: 8K gather indices, radii wider than the screen,
huge distances in Classic's patch term, float32 positions far from the origin, absolute lengths
inside the kernel, and the environment prefilter at one slice."""

import numpy as np
import pytest
from conftest import plane_scene, wall_scene
from test_kernel_analytic import _transformed

from ssdo_addon import Camera, EquirectEnvironment, SSDOSettings, compute_ssdo
from ssdo_addon.base.metrics import relative_rmse
from ssdo_addon.scene.synthetic import room_scene


def _layers(result):
    return np.concatenate([result.ao[..., None], result.direct, result.indirect], axis=-1)


def test_gather_indices_stay_exact_on_an_8k_frame():
    """Above 2^24 padded pixels a float32 index reads the wrong pixel. The bottom band of the
    room at 7680x4320 (indices past 3e7) must give the AO of the same band at 3840x2160. Traced
    at full resolution (the default traces a quarter of the rows there), without the a-trous."""
    settings = SSDOSettings(radius=0.5, bounce=0.0, resolution=1, smoothing=0)
    bands = {}
    for width, height in ((3840, 2160), (7680, 4320)):
        camera, scene = room_scene(width, height)
        band = height // 8                                  # the floor near the camera, last rows
        mask = scene.mask.copy()
        mask[:-band] = False
        result = compute_ssdo(scene.position, scene.normal, camera, mask=mask, settings=settings)
        del scene
        assert np.isfinite(result.ao).all() and result.stats["non_finite_repaired"] == 0
        bands[width] = result.ao[-band:]
    coarse = bands[7680].reshape(bands[3840].shape[0], 2, bands[3840].shape[1], 2).mean(axis=(1, 3))
    # an open floor: both ~1; reading neighbours' depths lifts floor points above the plane
    assert abs(float(coarse.mean()) - float(bands[3840].mean())) < 0.01
    assert np.percentile(np.abs(coarse - bands[3840]), 99) < 0.1


@pytest.mark.parametrize("mode", ["bitmask"])
def test_a_radius_wider_than_the_screen_still_finds_the_surfaces_on_it(mode):
    camera, scene = room_scene(160, 120)
    run = lambda radius: compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                                      settings=SSDOSettings(radius=radius, mode=mode, samples=2, bounce=0.0))
    wide, room_sized = run(1e3), run(4.0)
    assert wide.ao[scene.mask].mean() < 0.97                 # today: 1.0, no occlusion at all
    assert wide.ao[scene.mask].mean() <= room_sized.ao[scene.mask].mean() + 0.02


def test_classic_patch_term_survives_huge_distances_and_strengths():
    """The patch term at the limits the settings accept (radius 1e6, bounce 1000), on a scene
    of the same size: finite, nothing repaired, and the same light as the unit-sized scene."""
    camera, scene = wall_scene(64, 48, wall_color=(0.8, 0.4, 0.1))
    settings = SSDOSettings(samples=8, radius=0.8, mode="classic", bounce=1000.0)
    reference = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                             settings=settings)
    scale = 1e6 / 0.8
    huge = compute_ssdo((scene.position.astype(np.float64) * scale).astype(np.float32), scene.normal,
                        _transformed(camera, scale, (0, 0, 0)), radiance=scene.radiance, mask=scene.mask,
                        settings=settings.with_(radius=1e6))
    assert huge.stats["non_finite_repaired"] == 0 and np.isfinite(huge.indirect).all()
    assert reference.indirect.max() > 0
    assert relative_rmse(huge.indirect, reference.indirect, scene.mask) < 0.01


@pytest.mark.parametrize("scale, offset", [(1.0, (25000.0, -25000.0, 300.0)), (100.0, (0.0, 0.0, 0.0))])
def test_the_default_gives_the_same_layers_far_from_the_origin_and_at_any_scale(scale, offset):
    camera, scene = room_scene(320, 240)
    settings = SSDOSettings(radius=1.5, thickness=0.4)
    reference = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                             settings=settings)
    moved_position = (scene.position.astype(np.float64) * scale + np.asarray(offset)).astype(np.float32)
    moved = compute_ssdo(moved_position, scene.normal, _transformed(camera, scale, offset), radiance=scene.radiance,
                         mask=scene.mask, settings=settings.with_(radius=1.5 * scale, thickness=0.4 * scale))
    error = relative_rmse(_layers(moved), _layers(reference), scene.mask)
    # 25 km out, float32 positions are stored to ~1 mm: with the plane test floored at that
    # rounding the layers differ by 0.001 (0.005 when the floor was 1e-5 x depth alone)
    assert error < 0.003, error


def test_one_slice_reads_a_sky_map_prefiltered_to_its_sector_groups():
    """An open plane under a sky brighter towards the zenith: E = (1/pi) int L cos dw exactly.
    Prefiltered over a whole hemisphere per lookup (one slice's solid angle) the map loses its
    gradient and the plane comes out too dark."""
    camera, scene = plane_scene(64, 48)
    height, width = 64, 128
    v = 1.0 - (np.arange(height) + 0.5) / height
    z = np.cos(np.pi * (1.0 - v))                             # direction's z per row
    sky = np.repeat(np.maximum(z, 0.0)[:, None] ** 3, width, axis=1)
    image = np.repeat(sky[..., None], 3, axis=-1).astype(np.float32)
    exact = 2.0 / 5.0                                         # (1/pi) int_0^{pi/2} cos^3 . cos . 2 pi sin = 2/5
    result = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                          environment=EquirectEnvironment(image), settings=SSDOSettings(bounce=0.0))
    direct = result.direct[scene.mask][:, 0]
    # 4 lookups per slice leave some quadrature error (+9% here); one slice's prefilter gave -30%
    assert abs(float(direct.mean()) - exact) / exact < 0.12, direct.mean()


@pytest.mark.parametrize("scale", [1e-4, 1e3])
def test_a_scaled_camera_object_gives_the_same_layers(scale):
    """A camera object scaled with the scene (its matrix_world holds the scale, so view depths come
    out in camera units): every tolerance is relative to the depth in scene units, so the layers
    stay (1e-6 gave AO 1 everywhere, at half and quarter resolution, when they were not)."""
    camera, scene = room_scene(320, 240)
    settings = SSDOSettings(radius=1.5, thickness=0.4)
    reference = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                             settings=settings)
    unscale = np.linalg.inv(np.diag([scale, scale, scale, 1.0]))
    scaled_camera = Camera(camera.width, camera.height, camera.world_to_camera @ unscale, camera.world_to_ndc @ unscale)
    assert abs(scaled_camera.scale - 1 / scale) < 1e-6 / scale
    for resolution in (1, 4):
        scaled = compute_ssdo(scene.position * np.float32(scale), scene.normal, scaled_camera, radiance=scene.radiance,
                              mask=scene.mask, settings=settings.with_(radius=1.5 * scale, thickness=0.4 * scale,
                                                                       resolution=resolution))
        same = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                            settings=settings.with_(resolution=resolution))
        assert relative_rmse(_layers(scaled), _layers(same), scene.mask) < 0.003
    assert reference.ao[scene.mask].mean() < 0.95
