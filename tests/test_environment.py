"""World light: Blender's equirectangular orientation, pre-filtering, uniform shortcuts."""

import numpy as np
import pytest
from conftest import plane_scene

from ssdo_addon import EquirectEnvironment, SSDOSettings, compute_ssdo
from ssdo_addon.scene.environment import OctahedralMap, direction_to_equirect_uv, equirect_uv_to_direction


@pytest.mark.parametrize("direction, uv", [((0, 0, 1), (None, 1.0)), ((0, 0, -1), (None, 0.0)),
                                           ((1, 0, 0), (0.5, 0.5)), ((0, 1, 0), (0.25, 0.5)),
                                           ((0, -1, 0), (0.75, 0.5))])
def test_equirect_orientation_matches_blender(direction, uv):
    u, v = direction_to_equirect_uv(*(np.float64(c) for c in direction))
    if uv[0] is not None:
        assert u == pytest.approx(uv[0])
    assert v == pytest.approx(uv[1])


def test_equirect_mapping_round_trips():
    rng = np.random.default_rng(1)
    u, v = rng.random(100), rng.uniform(0.01, 0.99, 100)
    u2, v2 = direction_to_equirect_uv(*equirect_uv_to_direction(u, v))
    np.testing.assert_allclose(v2, v, atol=1e-9)
    np.testing.assert_allclose(np.mod(u2 - u + 0.5, 1) - 0.5, 0, atol=1e-9)


def sky_map(height=32, width=64, above=2.0, below=0.0):
    image = np.full((height, width, 3), below, np.float32)
    image[: height // 2] = above   # row 0 is the zenith
    return image


def test_octahedral_map_keeps_a_constant_map_constant():
    octa = OctahedralMap.from_equirect(np.full((16, 32, 3), 0.7, np.float32), samples=16)
    np.testing.assert_allclose(octa.planes, 0.7, rtol=1e-5)


def test_prefiltered_map_reads_sky_up_and_ground_down():
    octa = OctahedralMap.from_equirect(sky_map(), samples=64)
    up = octa.lookup(np.zeros(1), np.zeros(1), np.ones(1))
    down = octa.lookup(np.zeros(1), np.zeros(1), -np.ones(1))
    assert up[0, 0] == pytest.approx(2.0, rel=1e-3) and down[0, 0] == pytest.approx(0.0, abs=1e-3)


def test_open_plane_under_a_bright_upper_hemisphere_receives_it():
    camera, scene = plane_scene()
    result = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                          environment=EquirectEnvironment(sky_map()), settings=SSDOSettings(samples=32))
    # Pre-filtering blurs the horizon a little; near-horizon samples carry little cosine weight.
    np.testing.assert_allclose(result.direct[scene.mask], 2.0, rtol=0.05)


def test_a_uniform_map_is_a_uniform_world_with_no_lookups():
    camera, scene = plane_scene()
    settings = SSDOSettings(samples=8)
    as_map = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                          environment=EquirectEnvironment(np.full((8, 16, 3), 0.25, np.float32)), settings=settings)
    as_color = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask, environment=(0.25, 0.25, 0.25),
                            settings=settings)
    assert as_map.stats["environment"] == "UniformEnvironment"
    np.testing.assert_array_equal(as_map.direct, as_color.direct)


def test_a_wall_facing_the_bright_side_of_the_world_gets_more_light():
    """Direct light is directional: SSDO, unlike AO, knows where the light comes from."""
    from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes
    camera = look_at_camera((0, -6, 1), (0, 0, 1), 96, 64, fov_deg=60)
    scene = render_boxes(camera, [Box((-3, -1, 0), (-2, 1, 2)), Box((2, -1, 0), (3, 1, 2))])
    image = np.zeros((32, 64, 3), np.float32)
    image[8:24, 24:40] = 5.0           # a bright patch around +X (u = 0.5, v = 0.5)
    result = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                          environment=EquirectEnvironment(image), settings=SSDOSettings(samples=32))
    facing_plus_x = scene.mask & (scene.normal[..., 0] > 0.5)
    facing_minus_x = scene.mask & (scene.normal[..., 0] < -0.5)
    assert result.direct[facing_plus_x, 0].mean() > 10 * result.direct[facing_minus_x, 0].mean() + 0.1
