"""Shared scene builders: analytic G-buffers whose SSDO answer is known."""

import numpy as np
import pytest

from ssdo_addon.files import exr_io
from ssdo_addon.scene.synthetic import Box, cosine_directions, look_at_camera, render_boxes

FLOOR = Box((-10, -10, -1), (10, 10, 0))


def wall_scene(width=160, height=120, wall_color=(0.0, 0.0, 0.0)):
    """A floor (z = 0, normal +z) and a tall wall filling x < 0 (face at x = 0, normal +x)."""
    camera = look_at_camera((3.0, -1.5, 2.5), (0.6, 0.0, 0.2), width, height, fov_deg=60.0)
    boxes = [FLOOR, Box((-3, -10, 0), (0, 10, 4), wall_color)]
    return camera, render_boxes(camera, boxes)


def plane_scene(width=64, height=48, orthographic=False):
    camera = look_at_camera((0.5, -3.0, 2.0), (0.0, 0.0, 0.0), width, height, fov_deg=50.0,
                            orthographic_scale=3.0 if orthographic else None)
    return camera, render_boxes(camera, [Box((-50, -50, -1), (50, 50, 0), (0.5, 0.5, 0.5))])


@pytest.fixture
def plane():
    return plane_scene()


def cosine_weighted_wall_visibility(distance, radius, steps=400):
    """Closed form AO beside a wall: 1 - (1/pi) * integral of cos(theta) * P(occluded | w) dw,
    where a direction with w_x < 0 is blocked for the part of [0, r] beyond distance / |w_x|."""
    theta = (np.arange(steps) + 0.5) / steps * (np.pi / 2)
    phi = (np.arange(2 * steps) + 0.5) / (2 * steps) * (2 * np.pi)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    wx = np.sin(t) * np.cos(p)
    blocked = np.where(wx < 0, np.clip(1.0 - distance / (radius * np.maximum(-wx, 1e-12)), 0.0, 1.0), 0.0)
    d_omega = (np.pi / 2 / steps) * (2 * np.pi / (2 * steps)) * np.sin(t)
    return 1.0 - float(np.sum(np.cos(t) * blocked * d_omega) / np.pi)


def ray_cast_sky_share(points, normals, boxes, rays=4096, seed=0) -> np.ndarray:
    """Exact visibility by ray casting: the share of each point's cosine-weighted rays that hit
    none of the boxes (slab method), (K,) for K points and their normals."""
    rng = np.random.default_rng(seed)
    shares = []
    for point, normal in zip(points, normals):
        directions = cosine_directions(normal, rays, rng)
        origin = point + 1e-6 * normal
        hit = np.zeros(rays, bool)
        for box in boxes:
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (np.array(box.lo) - origin) / directions, (np.array(box.hi) - origin) / directions
            near = np.nanmax(np.minimum(t1, t2), axis=1)
            far = np.nanmin(np.maximum(t1, t2), axis=1)
            hit |= far >= np.maximum(near, 1e-5)
        shares.append(1.0 - hit.mean())
    return np.array(shares)


def ssdo_layers(path) -> dict:
    """{channel name: (H, W) array} of every SSDO layer channel of an EXR."""
    exr = exr_io.open_exr(path)
    try:
        return {name: exr.read(name) for name in exr.channels if ".SSDO " in name}
    finally:
        exr.close()
