"""Analytic G-buffers: axis-aligned boxes ray-cast through a Blender-style camera.

Used by the tests (scenes whose answer is known in closed form) and the kernel benchmark (any
resolution without Blender). Pure numpy; nothing here is needed to light a real render.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import Camera, camera_rays


def look_at_camera(eye, target, width, height, fov_deg=50.0, up=(0.0, 0.0, 1.0),
                   orthographic_scale=None, near=0.1, far=1000.0) -> Camera:
    """A camera with Blender's conventions (looks down local -Z, local Y up, horizontal fit)."""
    eye, target, up = (np.asarray(v, np.float64) for v in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        right = np.cross(forward, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    camera_to_world = np.eye(4)
    camera_to_world[:3, 0], camera_to_world[:3, 1], camera_to_world[:3, 2] = right, true_up, -forward
    camera_to_world[:3, 3] = eye
    world_to_camera = np.linalg.inv(camera_to_world)
    aspect = width / height
    projection = np.zeros((4, 4))
    if orthographic_scale is None:
        tan_half = np.tan(np.radians(fov_deg) / 2.0)
        projection[0, 0] = 1.0 / tan_half
        projection[1, 1] = aspect / tan_half
        projection[2, 2] = -(far + near) / (far - near)
        projection[2, 3] = -2.0 * far * near / (far - near)
        projection[3, 2] = -1.0
    else:
        projection[0, 0] = 2.0 / orthographic_scale
        projection[1, 1] = 2.0 * aspect / orthographic_scale
        projection[2, 2] = -2.0 / (far - near)
        projection[2, 3] = -(far + near) / (far - near)
        projection[3, 3] = 1.0
    return Camera(width=width, height=height, world_to_camera=world_to_camera,
                  world_to_ndc=projection @ world_to_camera)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box; `color` is the radiance its faces send out (the L_pixel buffer)."""

    lo: tuple
    hi: tuple
    color: tuple = (0.0, 0.0, 0.0)


@dataclass
class SyntheticPasses:
    position: np.ndarray   # (H, W, 3) float32, world
    normal: np.ndarray     # (H, W, 3) float32, 0 on background
    radiance: np.ndarray   # (H, W, 3) float32
    mask: np.ndarray       # (H, W) bool
    object_id: np.ndarray  # (H, W) int, -1 on background

    def as_render_passes(self):
        """These passes as a render hands them to the recipe (recipe.light_passes): `radiance` is
        the senders' light, and with no Diffuse Color pass the lit image is radiance + the layers."""
        from ..files.passes import RenderPasses

        return RenderPasses(layer="ViewLayer", position=self.position, normal=self.normal, mask=self.mask,
                            diffuse_color=None, radiance=self.radiance, camera=None, notes=[])


def cosine_directions(normal, count: int, rng) -> np.ndarray:
    """(count, 3) cosine-weighted unit directions around a unit normal: the rays that score a
    screen-space estimate against exact ray casting (tests, bench.screen_space_limit)."""
    u1, u2 = rng.random(count), rng.random(count)
    radius, phi = np.sqrt(u1), 2 * np.pi * u2
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    tangent = np.cross(normal, helper)
    tangent /= np.linalg.norm(tangent)
    bitangent = np.cross(normal, tangent)
    return (np.outer(radius * np.cos(phi), tangent) + np.outer(radius * np.sin(phi), bitangent)
            + np.outer(np.sqrt(1 - u1), normal))


def render_boxes(camera: Camera, boxes) -> SyntheticPasses:
    """Nearest hit of each pixel's ray against the boxes (slab method), with face normals."""
    origin, direction = camera_rays(camera)
    h, w = camera.height, camera.width
    best_t = np.full((h, w), np.inf)
    best_normal = np.zeros((h, w, 3))
    best_id = np.full((h, w), -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_dir = 1.0 / direction
        for index, box in enumerate(boxes):
            lo, hi = np.asarray(box.lo, float), np.asarray(box.hi, float)
            t1, t2 = (lo - origin) * inv_dir, (hi - origin) * inv_dir
            t_near = np.nanmax(np.minimum(t1, t2), axis=-1)
            t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (t_near <= t_far) & (t_near > 0) & (t_near < best_t)
            axis = np.nanargmax(np.minimum(t1, t2), axis=-1)
            normal = np.zeros((h, w, 3))
            sign = -np.sign(np.take_along_axis(direction, axis[..., None], axis=-1))[..., 0]
            np.put_along_axis(normal, axis[..., None], sign[..., None], axis=-1)
            best_t = np.where(hit, t_near, best_t)
            best_normal = np.where(hit[..., None], normal, best_normal)
            best_id = np.where(hit, index, best_id)
    mask = best_id >= 0
    position = np.where(mask[..., None], origin + direction * np.where(mask, best_t, 0)[..., None], 0.0)
    colors = np.array([b.color for b in boxes] + [(0.0, 0.0, 0.0)], np.float32)
    return SyntheticPasses(position=position.astype(np.float32), normal=best_normal.astype(np.float32),
                           radiance=colors[best_id], mask=mask, object_id=best_id)


ROOM_EYE = (4.0, -5.0, 3.5)


def room_scene(width=320, height=240, eye=ROOM_EYE):
    """A floor with a wall and a box on it, seen from above at an angle (benchmarks, CLI demo)."""
    camera = look_at_camera(eye, (0.0, 0.0, 0.6), width, height, fov_deg=55.0)
    boxes = [Box((-6, -6, -1), (6, 6, 0), (0.5, 0.5, 0.5)),
             Box((-6, 2, 0), (6, 2.5, 3), (0.8, 0.1, 0.1)),
             Box((-0.7, -0.7, 0), (0.7, 0.7, 1.4), (0.1, 0.6, 0.1)),
             Box((1.5, -1.5, 0), (1.9, -1.1, 2.0), (0.2, 0.2, 0.8))]
    return camera, render_boxes(camera, boxes)
