"""A filtered frame's silhouette pixels: each surface the pixel covers gets its own light
(lighting/edge_coverage.py), not the light of the surface at the pixel centre. A box stands before
a wall under a tilted camera, so its edges step across pixels; the filtered frame is the scene
rendered 4x4 times finer and averaged, as a pixel filter does; every surface's light is known."""

import numpy as np
import pytest

from ssdo_addon.lighting.edge_coverage import NarrowPasses, covered_light
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes

WIDTH, HEIGHT, FINE = 64, 48, 4
# per surface: albedo, the direct light on it, and SSDO's light on it (before albedo)
SURFACES = {0: ((0.75, 0.75, 0.7), 1.0, 1.2),      # the wall: bright bounce
            1: ((0.7, 0.72, 0.75), 0.3, 0.1),      # the box: in shadow, a dark bounce
            2: ((0.2, 0.6, 0.2), 1.0, 0.6)}        # a green block beside it


def scene(width, height):
    camera = look_at_camera((0.3, -6.0, 1.5), (0.0, 0.0, 1.0), width, height, fov_deg=40.0, up=(0.35, 0.0, 1.0))
    boxes = [Box((-6, 1, -3), (6, 1.5, 6)), Box((-1.2, -1.0, 0), (0.2, 0.4, 1.8)), Box((0.6, -0.5, 0), (1.6, 0.5, 1.0))]
    return camera, render_boxes(camera, boxes)


def per_surface(ids, index):
    table = np.zeros((len(SURFACES) + 1, 3), np.float32)       # the last row: the background (-1)
    for key, values in SURFACES.items():
        table[key] = values[index] if index == 0 else (values[index],) * 3
    return table[ids]


def filtered(image):
    return image.reshape(HEIGHT, FINE, WIDTH, FINE, -1).mean(axis=(1, 3))


@pytest.fixture(scope="module")
def frames():
    _, narrow = scene(WIDTH, HEIGHT)
    _, fine = scene(WIDTH * FINE, HEIGHT * FINE)
    albedo_fine, direct_fine, light_fine = (per_surface(fine.object_id, i) for i in range(3))
    image = filtered(albedo_fine * direct_fine)                      # the frame without its bounce
    truth = image + filtered(albedo_fine * light_fine)               # each covered surface its own light
    albedo, direct, light = (per_surface(narrow.object_id, i) for i in range(3))
    passes = NarrowPasses(albedo=albedo, radiance=albedo * direct, position=narrow.position, normal=narrow.normal,
                          geometry=narrow.mask)
    filtered_albedo = filtered(albedo_fine)
    before = image + light * filtered_albedo                         # the centre surface's light for all
    after = image + covered_light(light, passes, filtered_albedo, image)
    mixed = filtered(fine.object_id[..., None].astype(np.float32)) != narrow.object_id[..., None]
    return dict(truth=truth, before=before, after=after, mixed=mixed[..., 0] & narrow.mask)


def test_silhouette_pixels_get_each_covered_surfaces_own_light(frames):
    mixed = frames["mixed"]
    assert mixed.sum() > 100                    # the box's and the block's stepped edges
    error = {name: float(np.sqrt(np.mean((frames[name][mixed] - frames["truth"][mixed]) ** 2)))
             for name in ("before", "after")}
    assert error["after"] < 0.35 * error["before"], error
    worst = {name: float(np.abs(frames[name][mixed] - frames["truth"][mixed]).max()) for name in ("before", "after")}
    assert worst["after"] < 0.5 * worst["before"], worst        # the dots: the largest steps go


def test_pixels_inside_one_surface_are_lit_as_before(frames):
    inside = ~frames["mixed"]
    # beside an edge, a pixel one surface covers whole is solved to that surface (to the prior's 1e-3)
    assert np.allclose(frames["after"][inside], frames["before"][inside], atol=1e-3)
