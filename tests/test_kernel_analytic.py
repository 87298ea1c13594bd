"""The estimator against scenes whose answer is known."""

import numpy as np
import pytest
from conftest import cosine_weighted_wall_visibility, plane_scene, ray_cast_sky_share, wall_scene

from ssdo_addon import Camera, SSDOSettings, compute_ssdo
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes

SKY = (0.3, 0.6, 0.9)


@pytest.mark.parametrize("orthographic", [False, True])
@pytest.mark.parametrize("denoise", [False, True])
def test_open_plane_under_uniform_sky_is_unoccluded(orthographic, denoise):
    camera, scene = plane_scene(orthographic=orthographic)
    result = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                          environment=SKY, settings=SSDOSettings(samples=16, radius=0.5, denoise=denoise, mode="classic"))
    geometry = scene.mask
    assert geometry.all()
    # Exact: the normalised estimator gives L_env for an open hemisphere (float32 rounding only).
    np.testing.assert_allclose(result.direct[geometry], np.broadcast_to(SKY, result.direct[geometry].shape),
                               rtol=1e-5)
    np.testing.assert_allclose(result.ao[geometry], 1.0, atol=1e-6)
    assert np.all(result.indirect == 0)


@pytest.mark.parametrize("distance", [0.1, 0.25, 0.5])
def test_point_beside_a_wall_matches_closed_form_visibility(distance):
    radius = 1.0
    camera, scene = wall_scene(240, 180)
    result = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                          settings=SSDOSettings(samples=32, radius=radius, denoise=False, mode="classic"))
    x, y, z = np.moveaxis(scene.position, -1, 0)
    band = scene.mask & (z == 0) & (np.abs(x - distance) < 0.03) & (np.abs(y) < 0.8)
    assert band.sum() > 40
    expected = np.mean([cosine_weighted_wall_visibility(d, radius) for d in x[band]])
    # 16 interleaved sets x 32 stratified samples averaged over the band: error well under 0.03.
    assert abs(result.ao[band].mean() - expected) < 0.03, (result.ao[band].mean(), expected)
    assert expected < 0.95  # the wall really occludes at this distance


def test_a_point_further_than_the_radius_from_the_wall_is_open():
    camera, scene = wall_scene()
    result = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                          settings=SSDOSettings(samples=16, radius=0.3, denoise=False, mode="classic"))
    x, _, z = np.moveaxis(scene.position, -1, 0)
    far = scene.mask & (z == 0) & (x > 0.35)
    np.testing.assert_allclose(result.ao[far], 1.0, atol=1e-6)


def test_coloured_wall_bleeds_its_colour_onto_the_floor():
    camera, scene = wall_scene(wall_color=(1.0, 0.0, 0.0))
    result = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                          settings=SSDOSettings(samples=16, radius=1.0, mode="classic", resolution=1, smoothing=0))
    x, y, z = np.moveaxis(scene.position, -1, 0)
    near = scene.mask & (z == 0) & (x < 0.3) & (np.abs(y) < 0.8)
    far = scene.mask & (z == 0) & (x > 1.1)
    red = result.indirect[..., 0]
    assert red[near].mean() > 0.05
    assert np.all(result.indirect[..., 1:] == 0)     # only red light exists in the scene
    assert np.all(red[far] == 0)                     # beyond r_max nothing is gathered
    # Nearer the wall, more bounce.
    closer = scene.mask & (z == 0) & (x < 0.1) & (np.abs(y) < 0.8)
    assert red[closer].mean() > red[near].mean()


def test_back_facing_sender_gives_no_bounce_but_still_occludes():
    """A red panel above the floor, lit on top and seen from above: its visible face turns away
    from the floor beside it, so the floor is shadowed by it but gets none of its light."""
    camera = look_at_camera((0.0, -3.0, 3.0), (0.0, 0.0, 0.0), 160, 120, fov_deg=50.0)
    panel = Box((-0.5, -0.2, 0.25), (0.5, 1.5, 0.3))
    scene = render_boxes(camera, [Box((-10, -10, -1), (10, 10, 0)), panel])
    top = scene.mask & (scene.object_id == 1) & (scene.normal[..., 2] > 0.5)
    radiance = np.where(top[..., None], np.float32([1.0, 0.0, 0.0]), np.float32(0))
    result = compute_ssdo(scene.position, scene.normal, camera, radiance=radiance, mask=scene.mask,
                          settings=SSDOSettings(samples=16, radius=0.6, denoise=False, mode="classic"))
    x, y, z = np.moveaxis(scene.position, -1, 0)
    beside = scene.mask & (scene.object_id == 0) & (np.abs(x) < 0.4) & (y > -0.45) & (y < -0.2)
    assert beside.sum() > 20
    assert result.ao[beside].mean() < 0.97                    # the panel does occlude
    assert np.all(result.indirect[beside] == 0)               # but sends nothing downwards


def _transformed(camera: Camera, scale: float, offset):
    """The same shot of a scene moved by `offset` and scaled by `scale` (camera moved too)."""
    world = np.diag([scale, scale, scale, 1.0])
    world[:3, 3] = offset
    inverse = np.linalg.inv(world)
    return Camera(camera.width, camera.height, camera.world_to_camera @ inverse, camera.world_to_ndc @ inverse)


@pytest.mark.parametrize("scale, offset", [(1.0, (25000.0, -25000.0, 300.0)), (3.0, (0.0, 0.0, 0.0)),
                                           (0.01, (-12.0, 40.0, 7.0))])
def test_translating_and_scaling_the_scene_leaves_the_output_unchanged(scale, offset):
    camera, scene = wall_scene(wall_color=(0.8, 0.4, 0.1))
    settings = SSDOSettings(samples=16, radius=0.8, mode="classic")
    reference = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                             settings=settings)
    moved_position = (scene.position.astype(np.float64) * scale + np.asarray(offset)).astype(np.float32)
    moved = compute_ssdo(moved_position, scene.normal, _transformed(camera, scale, offset),
                         radiance=scene.radiance, mask=scene.mask, settings=settings.with_(radius=0.8 * scale))
    for name in ("ao", "direct", "indirect"):
        a, b = getattr(reference, name), getattr(moved, name)
        # float32 positions 25 km out are quantised to 2 mm; a few samples flip near surfaces.
        assert np.mean(np.abs(a - b)) < 2e-3, name
        assert np.percentile(np.abs(a - b), 99) < 0.02, name


def test_a_sky_lit_wall_bounces_sky_light_when_albedo_is_given():
    """Without lamps the radiance buffer is black; with the albedo the wall passes on the sky."""
    camera, scene = wall_scene(wall_color=(0.0, 0.0, 0.0))
    albedo = np.where((scene.object_id == 1)[..., None], np.float32([1.0, 0.2, 0.2]), np.float32(0.5))
    settings = SSDOSettings(samples=16, radius=1.0, mode="classic")
    without = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                           environment=(1, 1, 1), settings=settings)
    with_sky = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                            environment=(1, 1, 1), settings=settings, albedo=albedo)
    x, y, z = np.moveaxis(scene.position, -1, 0)
    near = scene.mask & (z == 0) & (x < 0.3) & (np.abs(y) < 0.8)
    assert np.all(without.indirect == 0)
    assert with_sky.stats["world_bounce"]
    red, green = with_sky.indirect[near, 0].mean(), with_sky.indirect[near, 1].mean()
    assert red > 0.05 and red > 2 * green            # the reddish wall tints the floor
    np.testing.assert_array_equal(with_sky.direct, without.direct)


def ray_cast_wall_visibility(distance, radius, steps=400):
    """Closed form for a marched ray: a direction is blocked when it reaches the wall (x = 0)
    within r_max, i.e. w_x < 0 and distance / |w_x| <= r_max."""
    theta = (np.arange(steps) + 0.5) / steps * (np.pi / 2)
    phi = (np.arange(2 * steps) + 0.5) / (2 * steps) * (2 * np.pi)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    wx = np.sin(t) * np.cos(p)
    blocked = (wx < 0) & (distance <= radius * -wx)
    d_omega = (np.pi / 2 / steps) * (2 * np.pi / (2 * steps)) * np.sin(t)
    return 1.0 - float(np.sum(np.cos(t) * blocked * d_omega) / np.pi)


MARCHING = ["marched", "bitmask"]   # the estimators that march, sharing these closed forms


@pytest.mark.parametrize("mode", MARCHING)
@pytest.mark.parametrize("orthographic", [False, True])
def test_marching_open_plane_under_uniform_sky_is_unoccluded(orthographic, mode):
    camera, scene = plane_scene(orthographic=orthographic)
    result = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                          environment=SKY, settings=SSDOSettings(samples=16, radius=2.0, mode=mode, steps=8))
    np.testing.assert_allclose(result.direct[scene.mask], np.broadcast_to(SKY, result.direct[scene.mask].shape),
                               rtol=1e-5)
    assert np.all(result.indirect == 0)


@pytest.mark.parametrize("mode", MARCHING)
@pytest.mark.parametrize("distance", [0.1, 0.3, 0.6])
def test_marching_visibility_beside_a_wall_matches_the_ray_cast_closed_form(distance, mode):
    camera, scene = wall_scene(240, 180)
    result = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                          settings=SSDOSettings(samples=32, radius=1.0, denoise=False, mode=mode, steps=16))
    x, y, z = np.moveaxis(scene.position, -1, 0)
    band = scene.mask & (z == 0) & (np.abs(x - distance) < 0.03) & (np.abs(y) < 0.8)
    expected = np.mean([ray_cast_wall_visibility(d, 1.0) for d in x[band]])
    # Marched: 16 steps resolve the hit distance to r/16, 512 cosine-weighted directions per block.
    # Bitmask: 32 sectors per slice; the radius is the screen-space reach at the pixel's depth.
    assert abs(result.ao[band].mean() - expected) < 0.04, (result.ao[band].mean(), expected)


@pytest.mark.parametrize("mode", MARCHING)
def test_marching_bounce_from_a_lit_wall_is_its_radiance_times_its_view_factor(mode):
    """At the foot of an infinite wall of radiance L, the wall fills half of the floor point's
    projected solid angle (pi / 2 of pi), so the light arriving before albedo is L / 2."""
    camera, scene = wall_scene(240, 180, wall_color=(1.0, 1.0, 1.0))
    result = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                          settings=SSDOSettings(samples=32, radius=50.0, denoise=False, mode=mode, steps=32))
    x, y, z = np.moveaxis(scene.position, -1, 0)
    foot = scene.mask & (z == 0) & (x < 0.05) & (np.abs(y) < 0.5)
    # The wall is 4 high (L/2 x 0.994 at x = 0.025) and its top is above the frame: Marched loses
    # what the frame does not show; Bitmask takes the wall to continue flat past the border.
    low, high = (0.49, 0.51) if mode == "bitmask" else (0.3, 0.5)
    assert low < result.indirect[foot, 0].mean() < high


@pytest.mark.parametrize("mode", MARCHING)
def test_thickness_lets_light_pass_behind_a_thin_object(mode):
    """A rail 5 cm thick floating 25 cm above the floor: rays from the floor pass under it. Taken
    as infinitely thick, it is a wall down to the floor behind it (measured: ray cast 0.967,
    thickness 0.05 0.990, infinite 0.908, for both marching modes)."""
    camera = look_at_camera((3.0, -1.5, 2.5), (0.6, 0.0, 0.2), 160, 120, fov_deg=60.0)
    rail = Box((-0.05, -10, 0.25), (0, 10, 0.3))
    scene = render_boxes(camera, [Box((-10, -10, -1), (10, 10, 0)), rail])
    thick = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                         settings=SSDOSettings(samples=16, radius=1.0, mode=mode, steps=8, thickness=0.0))
    thin = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                        settings=SSDOSettings(samples=16, radius=1.0, thickness=0.05, mode=mode, steps=8))
    x, _, z = np.moveaxis(scene.position, -1, 0)
    near = scene.mask & (z == 0) & (x < 0.3)
    some = np.flatnonzero(near)[::max(1, near.sum() // 60)]
    exact = ray_cast_sky_share(scene.position.reshape(-1, 3)[some], scene.normal.reshape(-1, 3)[some], [rail]).mean()
    assert thin.ao[near].mean() > thick.ao[near].mean() + 0.05
    assert abs(thin.ao[near].mean() - exact) < abs(thick.ao[near].mean() - exact)


@pytest.mark.parametrize("mode", MARCHING)
def test_marching_modes_are_translation_and_scale_invariant(mode):
    camera, scene = wall_scene(wall_color=(0.8, 0.4, 0.1))
    settings = SSDOSettings(samples=16, radius=0.8, thickness=0.3, mode=mode, steps=8)
    reference = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                             settings=settings)
    scale, offset = 3.0, (1000.0, -200.0, 50.0)
    moved_position = (scene.position.astype(np.float64) * scale + np.asarray(offset)).astype(np.float32)
    moved = compute_ssdo(moved_position, scene.normal, _transformed(camera, scale, offset), radiance=scene.radiance,
                         mask=scene.mask, settings=settings.with_(radius=0.8 * scale, thickness=0.3 * scale))
    for name in ("ao", "direct", "indirect"):
        assert np.mean(np.abs(getattr(reference, name) - getattr(moved, name))) < 2e-3, name


def test_bitmask_sectors_have_equal_cosine_weighted_solid_angle():
    """The sector table splits each slice's half-circle above the surface into 32 parts of equal
    measure cos(h - gamma) |sin h| dh, so that counting set bits counts projected solid angle."""
    from ssdo_addon.estimators import sectors as bitmask

    for gamma in (-1.2, -0.4, 0.0, 0.7, 1.3):
        h = np.linspace(gamma - np.pi / 2, gamma + np.pi / 2, 200001)
        density = np.cos(h - gamma) * np.abs(np.sin(h))
        cumulative = np.concatenate([[0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(h))])
        cumulative /= cumulative[-1]
        a = np.sign(np.sin(h)) * (1 - np.cos(h) / (np.abs(np.cos(h)) + np.abs(np.sin(h))))   # pseudo-angle
        gamma_bin = int(np.rint((gamma + bitmask.GAMMA_LIMIT) * (bitmask.GAMMA_BINS - 1) / (2 * bitmask.GAMMA_LIMIT)))
        index = np.rint(a * bitmask.ANGLE_BINS / 4 + bitmask.ANGLE_BINS // 2).astype(int)
        boundary = bitmask.BOUNDARY[gamma_bin * (bitmask.ANGLE_BINS + 1) + index]
        centre = bitmask.gamma_centres()[gamma_bin]
        # the table is built at the bin's centre gamma; compare with the exact fraction there
        assert np.max(np.abs(boundary / 32 - cumulative)) < 0.04 + abs(gamma - centre), gamma


def test_bitmask_finds_the_world_map_s_bright_side():
    """With an environment map, Bitmask looks each slice's visible sectors up in it."""
    from ssdo_addon.scene.environment import EquirectEnvironment
    from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes
    camera = look_at_camera((0, -6, 1), (0, 0, 1), 96, 64, fov_deg=60)
    scene = render_boxes(camera, [Box((-3, -1, 0), (-2, 1, 2)), Box((2, -1, 0), (3, 1, 2))])
    image = np.zeros((32, 64, 3), np.float32)
    image[8:24, 24:40] = 5.0           # a bright patch around +X
    settings = SSDOSettings(samples=8, mode="bitmask", steps=8, radius=4.0)
    result = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                          environment=EquirectEnvironment(image), settings=settings)
    classic = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                           environment=EquirectEnvironment(image), settings=settings.with_(mode="classic", samples=64))
    facing_plus_x = scene.mask & (scene.normal[..., 0] > 0.5)
    facing_minus_x = scene.mask & (scene.normal[..., 0] < -0.5)
    assert result.direct[facing_plus_x, 0].mean() > 10 * result.direct[facing_minus_x, 0].mean() + 0.1
    # the same light as the point estimator with many samples, within the prefiltering's blur
    assert result.direct[facing_plus_x, 0].mean() == pytest.approx(classic.direct[facing_plus_x, 0].mean(), rel=0.15)


@pytest.mark.parametrize("mode", MARCHING)
def test_bounce_strength_scales_the_marching_modes_indirect_light(mode):
    camera, scene = wall_scene(96, 72, wall_color=(0.9, 0.5, 0.2))
    light = lambda bounce: compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance,
                                        mask=scene.mask, settings=SSDOSettings(mode=mode, samples=4, radius=1.0,
                                                                               steps=8, bounce=bounce))
    once, twice = light(1.0), light(2.0)
    assert once.indirect.max() > 0.05
    np.testing.assert_allclose(twice.indirect, 2 * once.indirect, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(twice.ao, once.ao)          # visibility does not depend on it


def test_ratio_layers_are_divided_by_their_weight_after_the_blur():
    """Bitmask writes weighted sums and their weight; `normalise` divides, leaving weightless
    (background) pixels as they were and AO within [0, 1]."""
    from ssdo_addon.estimators.kernel import normalise

    planes = np.zeros((8, 3), np.float32)
    planes[:7, 0], planes[7, 0] = 0.6, 1.2              # weight 1.2: every layer 0.5
    planes[:7, 1], planes[7, 1] = 3.0, 2.0              # AO sum above its weight clips to 1
    planes[0, 2], planes[7, 2] = 1.0, 0.0               # background: AO 1, no light, kept
    layers = normalise(planes)
    np.testing.assert_allclose(layers[:, 0], 0.5, rtol=1e-6)
    assert layers[0, 1] == 1.0 and layers[1, 1] == pytest.approx(1.5)
    assert layers[0, 2] == 1.0 and np.all(layers[1:, 2] == 0)
    # blurring sums and weight, then dividing, gives the neighbourhood's ratio (3.6 / 3.2), not
    # the mean of the pixels' ratios ((0.5 + 1.5) / 2)
    blurred = planes[:, :2].mean(axis=1, keepdims=True)
    assert normalise(blurred)[1, 0] == pytest.approx(3.6 / 3.2)


def _open_box(wall_light, block_light):
    """A Cornell-like box open towards the camera, every wall sending `wall_light`, and a block
    on its floor in front of the back wall sending `block_light`."""
    camera = look_at_camera((0, -3.9, 1.0), (0, 0, 1.0), 160, 120, fov_deg=54.4)
    w, light = 1.05, (wall_light,) * 3
    boxes = [Box((-w - 0.1, -w, -0.1), (w + 0.1, w, 0.0), light), Box((-w - 0.1, -w, 2.0), (w + 0.1, w, 2.1), light),
             Box((-w - 0.1, w, 0.0), (w + 0.1, w + 0.1, 2.0), light), Box((-w - 0.1, -w, 0.0), (-w, w, 2.0), light),
             Box((w, -w, 0.0), (w + 0.1, w, 2.0), light), Box((-0.5, 0.0, 0.0), (0.5, 0.5, 1.2), (block_light,) * 3)]
    scene = render_boxes(camera, boxes)
    result = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                          settings=SSDOSettings(mode="bitmask", denoise=False))
    return scene, result


def test_a_sender_seen_from_behind_still_sends_when_it_is_lit_like_its_receiver():
    """Every surface of the box sends 1 (no dependence on orientation to fit), so every sector a
    sample claims brings 1: the bounce is exactly the occluded share (1 - AO), the backs of the
    block and the far sides of the walls' edges included. Counted black, they cost the back wall
    up to a fifth of its bounce."""
    scene, result = _open_box(1.0, 1.0)
    np.testing.assert_allclose(result.indirect[scene.mask][:, 0], 1.0 - result.ao[scene.mask], atol=2e-4)
    back = scene.mask & (scene.object_id == 2)
    assert (1.0 - result.ao[back]).mean() > 0.6          # the back wall does see the box's inside


@pytest.mark.parametrize("towards_camera", [True, False])
def test_a_sender_seen_from_behind_is_lit_as_the_frame_s_light_turns_with_orientation(towards_camera):
    """Every surface sends 0.55 + 0.45 n . s (a light along s, the camera's side or the far
    side), so the frame's fitted dependence on orientation is exact. The back wall beside the
    block sees the block's hidden side, which faces it: lit from the camera's side, that side is
    nearly dark (0.1 of the block's front); lit from behind, it would be brighter than the front,
    and is counted as the front (never more). Black, the walls behind would get nothing from it."""
    camera = look_at_camera((0, -3.9, 1.0), (0, 0, 1.0), 160, 120, fov_deg=54.4)
    w = 1.05
    boxes = [Box((-w - 0.1, -w, -0.1), (w + 0.1, w, 0.0)), Box((-w - 0.1, w, 0.0), (w + 0.1, w + 0.1, 2.0)),
             Box((-0.5, 0.0, 0.0), (0.5, 0.5, 1.2))]
    scene = render_boxes(camera, boxes)
    s = np.array([0.0, -1.0, 0.0]) if towards_camera else np.array([0.0, 1.0, 0.0])
    light = (0.55 + 0.45 * scene.normal @ s).astype(np.float32)
    radiance = np.where(scene.mask[..., None], light[..., None] * np.ones(3, np.float32), 0).astype(np.float32)
    only_block = np.where((scene.object_id == 2)[..., None], radiance, 0).astype(np.float32)

    def block_light(side):
        settings = SSDOSettings(mode="bitmask", denoise=False, hidden_side=side)
        # the fit reads every sender; only the block's light reaches the receivers
        full = compute_ssdo(scene.position, scene.normal, camera, radiance=radiance, mask=scene.mask,
                            settings=settings)
        walls = compute_ssdo(scene.position, scene.normal, camera,
                             radiance=np.where((scene.object_id == 2)[..., None], 0, radiance).astype(np.float32),
                             mask=scene.mask, settings=settings)
        return full.indirect[..., 0] - walls.indirect[..., 0]

    x, y, z = np.moveaxis(scene.position, -1, 0)
    beside = scene.mask & (scene.object_id == 1) & (np.abs(x) > 0.55) & (np.abs(x) < 0.95) & (z < 1.1) & (z > 0.2)
    assert beside.sum() > 20 and only_block.any()
    fitted, visible, black = (block_light(side)[beside].mean() for side in ("fitted", "visible", "black"))
    assert black < fitted and visible > 0
    front, back = 0.55 + 0.45 * (-s[1]), 0.55 + 0.45 * s[1]     # the block's front faces -y
    expected = min(back / front, 1.0)
    assert abs(fitted / visible - expected) < 0.05, (fitted, visible, expected)


def test_a_wall_that_runs_out_of_the_frame_lights_the_floor_with_all_of_it():
    """A floor in front of a wall far taller and wider than the frame: the wall fills half of every
    floor point's hemisphere, so its bounce there is exactly half the wall's radiance (view factor
    1/2 for any distance). The frame shows only the wall's lower part; what the border shows is
    taken to continue past it, and a march the border stopped does not lose the rest."""
    camera = look_at_camera((0, -2, 1), (0, 3, 0.6), 160, 120, fov_deg=60)
    scene = render_boxes(camera, [Box((-500, -500, -1), (500, 500, 0)), Box((-500, 3, 0), (500, 4, 500), (1, 1, 1))])
    floor = scene.mask & (scene.normal[..., 2] > 0.5)
    floor[:, :16] = floor[:, -16:] = False      # keep clear of the side borders' own clipping
    settings = SSDOSettings(samples=8, steps=32, resolution=1, smoothing=0)
    run = lambda: compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                               environment=SKY, settings=settings)
    continued = run()
    assert continued.indirect[floor, 0].mean() == pytest.approx(0.5, abs=0.04)
    assert continued.ao[floor].mean() == pytest.approx(0.5, abs=0.04)
    settings = settings.with_(continue_past_border=False)
    cut = run()
    assert cut.indirect[floor, 0].mean() < 0.45     # the wall above the frame, lost


def test_a_street_seen_down_its_length_sees_the_sky_between_its_walls_only():
    """A street between two long walls, seen from its end at eye height: the walls are seen at
    grazing angles, so consecutive samples on them lie metres apart in depth and slabs of the
    default thickness (0.6) leave most of the gaps between them open; the sky leaked through the
    walls (AO 0.68 on the street where the ray-cast sky share is 0.44). Samples on one surface
    cover the sectors between them (bitmask_surfaces.connect_samples): the street and the walls then see the sky
    the ray casting sees."""
    boxes = [Box((-50, -50, -1), (50, 100, 0)), Box((-3, 0, 0), (-1, 100, 2)), Box((1, 0, 0), (3, 100, 2))]
    camera = look_at_camera((0, -1, 0.5), (0, 10, 0.8), 160, 120, fov_deg=60)
    scene = render_boxes(camera, boxes)
    x, y, z = np.moveaxis(scene.position, -1, 0)
    deep = scene.mask & (y > 6) & (y < 14)
    street = deep & (scene.normal[..., 2] > 0.5) & (np.abs(x) < 0.6)
    wall = deep & (scene.normal[..., 0] > 0.5) & (z > 0.3) & (z < 1.5)
    assert street.sum() > 50 and wall.sum() > 100
    settings = SSDOSettings(samples=8, steps=32, resolution=1, smoothing=0)
    run = lambda settings: compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                                        environment=(1, 1, 1), settings=settings)
    connected, slabs = run(settings), run(settings.with_(connect_surfaces=False))
    for region in (street, wall):
        some = np.flatnonzero(region)[::max(1, region.sum() // 60)]
        exact = ray_cast_sky_share(scene.position.reshape(-1, 3)[some], scene.normal.reshape(-1, 3)[some], boxes).mean()
        assert connected.ao[region].mean() == pytest.approx(exact, abs=0.03), exact   # measured 0.441 / 0.436
        assert slabs.ao[region].mean() > exact + 0.2                                  # 0.684 / 0.436


def test_an_orthographic_camera_connects_the_street_s_samples_too():
    """The same street seen down its length by an orthographic camera (its planes' depth is
    affine in the pixel itself, not its inverse: bitmask_surfaces.plane_slopes). The walls' inner faces
    are edge-on to it, so what screen space can know of them is their tops: measured 0.518 on the
    street where ray casting gives 0.436, 0.823 with slabs alone."""
    boxes = [Box((-50, -50, -1), (50, 100, 0)), Box((-3, 0, 0), (-1, 100, 2)), Box((1, 0, 0), (3, 100, 2))]
    camera = look_at_camera((0, -1, 0.9), (0, 10, 0.6), 160, 120, fov_deg=60, orthographic_scale=6.0)
    scene = render_boxes(camera, boxes)
    x, y, _ = np.moveaxis(scene.position, -1, 0)
    street = scene.mask & (y > 6) & (y < 14) & (scene.normal[..., 2] > 0.5) & (np.abs(x) < 0.6)
    assert street.sum() > 100
    settings = SSDOSettings(samples=8, steps=32, resolution=1, smoothing=0)
    run = lambda settings: compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask,
                                        environment=(1, 1, 1), settings=settings)
    connected, slabs = run(settings), run(settings.with_(connect_surfaces=False))
    some = np.flatnonzero(street)[::max(1, street.sum() // 60)]
    exact = ray_cast_sky_share(scene.position.reshape(-1, 3)[some], scene.normal.reshape(-1, 3)[some], boxes).mean()
    assert abs(connected.ao[street].mean() - exact) < 0.1
    assert slabs.ao[street].mean() > exact + 0.3


def test_a_floor_running_under_the_frame_shadows_a_wall_above_and_below_the_camera_alike():
    """A wall facing the camera on an infinite floor: the floor fills the lower half of every wall
    point's hemisphere (exact AO 1/2 at any height). Past the frame's bottom edge the floor goes on
    towards the camera, which is the camera's 'past', whichever side of it the receiver is: no
    seam at camera height. (High on the wall, rays towards the camera meet the floor behind it,
    which no frame shows: there AO stays above 1/2.)"""
    camera = look_at_camera((0, -5, 1), (0, 0, 1), 160, 120, fov_deg=60)
    scene = render_boxes(camera, [Box((-500, -500, -1), (500, 500, 0), (1, 1, 1)), Box((-500, 0, 0), (500, 1, 500))])
    wall = scene.mask & (scene.normal[..., 1] < -0.5) & (np.abs(scene.position[..., 0]) < 1.0)
    z = scene.position[..., 2]
    settings = SSDOSettings(samples=16, steps=32, resolution=1, smoothing=0)
    band = lambda result, lo, hi: float(result.ao[wall & (z > lo) & (z < hi)].mean())
    continued = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask, environment=SKY, settings=settings)
    cut = compute_ssdo(scene.position, scene.normal, camera, mask=scene.mask, environment=SKY,
                       settings=settings.with_(continue_past_border=False))
    assert band(continued, 0.1, 0.3) == pytest.approx(0.5, abs=0.02)
    assert band(continued, 0.4, 0.7) == pytest.approx(0.5, abs=0.05)
    assert abs(band(continued, 1.0, 1.2) - band(continued, 0.8, 1.0)) < 0.06    # was a 0.115 step
    for lo, hi in ((0.1, 0.3), (0.4, 0.7), (0.8, 1.0), (1.0, 1.2), (1.5, 1.8)):
        assert band(continued, lo, hi) < band(cut, lo, hi) - 0.04


def test_a_second_diffuse_bounce_lights_the_wall_with_the_floor_it_lit():
    """A lit wall (radiance 1) on an unlit floor, both of albedo a. One bounce: the floor gets half
    the wall's radiance (view factor 1/2), the wall nothing. Two: the floor now sends a / 2 and
    fills half of each wall point's hemisphere, so the wall gets a / 4; the floor's light is
    unchanged (the wall sent nothing more in the first pass)."""
    camera = look_at_camera((0, -5, 1), (0, 0, 1), 160, 120, fov_deg=60)    # the floor runs under the frame
    scene = render_boxes(camera, [Box((-500, -500, -1), (500, 500, 0)), Box((-500, 0, 0), (500, 1, 500), (1, 1, 1))])
    albedo = np.where(scene.mask[..., None], np.float32(0.8), np.float32(0)) * np.ones(3, np.float32)
    floor = scene.mask & (scene.normal[..., 2] > 0.5)
    floor[:, :16] = floor[:, -16:] = False
    wall = scene.mask & (scene.normal[..., 1] < -0.5) & (np.abs(scene.position[..., 0]) < 1.0) \
        & (scene.position[..., 2] > 0.1) & (scene.position[..., 2] < 0.7)
    settings = SSDOSettings(samples=16, steps=32, resolution=1, smoothing=0)
    run = lambda bounces: compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance,
                                       mask=scene.mask, albedo=albedo, environment=(0, 0, 0),
                                       settings=settings.with_(diffuse_bounces=bounces))
    one, two, three, four = (run(bounces) for bounces in (1, 2, 3, 4))
    mean = lambda result, where: float(result.indirect[where, 0].mean())
    assert mean(one, wall) == 0.0
    assert mean(two, wall) == pytest.approx(0.8 / 4, abs=0.03)
    assert mean(two, floor) == pytest.approx(mean(one, floor), rel=0.02)
    assert mean(one, floor) == pytest.approx(0.5, abs=0.04)
    # Three: the wall sends its light back, each bounce on the surface the last one did not reach.
    # At most a x a / 4 over half the floor's hemisphere, a^2 / 8: the wall is lit a / 4 low down,
    # less higher up, where the floor it sees lies past the frame's bottom.
    assert 0.02 < mean(three, floor) - mean(two, floor) < 0.8 ** 2 / 8
    assert mean(three, wall) == mean(two, wall)
    assert mean(four, floor) == mean(three, floor)
    assert mean(four, wall) - mean(three, wall) > 0.004


def test_a_second_bounce_carries_the_sky_light_twice_in_screen_space():
    """Sky-lit wall and floor of albedo 0.8, no lamps: the second bounce adds the sky light the
    floor bounced onto the wall and back, in proportion to the albedo (a black albedo adds none)."""
    camera = look_at_camera((0, -5, 1), (0, 0, 1), 160, 120, fov_deg=60)
    scene = render_boxes(camera, [Box((-500, -500, -1), (500, 500, 0)), Box((-500, 0, 0), (500, 1, 500))])
    floor = scene.mask & (scene.normal[..., 2] > 0.5) & (np.abs(scene.position[..., 0]) < 1.0) \
        & (scene.position[..., 1] > -1.0)
    settings = SSDOSettings(samples=16, steps=32, resolution=1, smoothing=0)
    run = lambda albedo, bounces: compute_ssdo(
        scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask, environment=(1, 1, 1),
        albedo=np.full(scene.position.shape, albedo, np.float32), settings=settings.with_(diffuse_bounces=bounces))
    one, two = run(0.8, 1), run(0.8, 2)
    assert one.indirect[floor].mean() > 0.1
    assert two.indirect[floor].mean() > 1.1 * one.indirect[floor].mean()
    np.testing.assert_array_equal(two.direct, one.direct)
    assert run(0.0, 2).indirect[floor].mean() == 0.0
