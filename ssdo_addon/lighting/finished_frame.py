"""The finished frame (`SSDO Combined`): a render's whole image with its diffuse bounce SSDO's.

What a user keeps is the render as Blender shows it (background, glossy, transmission, emission,
volume, film transparency, the render's own pixel filter) with one change: the diffuse light that
bounced off other surfaces is SSDO's, in place of the render's own, never on top of it. In
Blender's pass algebra, with every term from the one render that made `image`:

    finished = image - Diffuse Indirect x Diffuse Color + SSDO light x Diffuse Color

This holds at a filtered edge too: Cycles divides its light passes by the colour pass, so a
partly covered pixel's Diffuse Indirect is the light on the part its surface covers (not scaled by
the coverage, as Diffuse Color is), and Diffuse Indirect x Diffuse Color is the image's own bounce
there (tests/test_blender.py checks it on a transparent film).

A render with 0 diffuse bounces has no Diffuse Indirect, so SSDO's bounce is added; one with 4 has
its own swapped out. "SSDO light" is SSDO Indirect, plus SSDO Direct when the image was rendered
without the world's light (the add-on's black-world pass render): the world then enters once, as
SSDO's screen-space world light, and its background is put back from the world itself.

The SSDO layers are traced on exact, unfiltered geometry; the frame's albedo comes filtered from
the render that made the image. Light before albedo is smooth across a silhouette, so the layers
are spread one pixel into the background around geometry (a filtered edge pixel whose centre
missed the surface still holds part of it) and multiplied by that filtered albedo: the finished
frame's edges are as smooth as the render's pixel filter made them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.memory import zeros
from ..base.parallel import over_row_bands
from ..files.passes import FrameSource, as_rgba
from .edge_coverage import covered_light

BOUNCE_ADDED = "SSDO's bounce added (the render has no diffuse bounce)"
BOUNCE_REPLACED = "the render's diffuse bounce replaced by SSDO's"
DIFFUSE_ONLY = "the diffuse image only (the input has no Combined pass)"
RENDER_KEPT = ("the render's image as rendered: its own light cannot be taken apart (Eevee writes no "
               "Diffuse Indirect and keeps its world probe's light in Diffuse Light), and SSDO's bounce "
               "added to it measured worse than Eevee's own frame outdoors")


@dataclass
class FinishedFrame:
    rgba: np.ndarray      # (H, W, 4) float32, linear, finite
    note: str             # which it was: BOUNCE_ADDED, BOUNCE_REPLACED or DIFFUSE_ONLY


def spread_into_edges(light: np.ndarray, geometry: np.ndarray) -> np.ndarray:
    """`light` (H, W, C) with each non-geometry pixel given the mean of its geometry neighbours
    (3x3); pixels with none stay as they are (zero: nothing was lit there). In blocks of rows on
    threads, each with a row of its neighbours above and below: full-frame temporaries cost more
    in fresh pages than in arithmetic."""
    geometry = np.asarray(geometry, bool)
    if geometry.all() or not geometry.any():
        return light
    height, width = geometry.shape
    out = np.empty(light.shape, np.float32)

    def spread(rows):
        first, stop = max(rows.start - 1, 0), min(rows.stop + 1, height)
        pad_rows = (1 - (rows.start - first), 1 - (stop - rows.stop))     # zero rows outside the frame
        near = geometry[first:stop]
        weights = np.pad(near.astype(np.float32), (pad_rows, (1, 1)))
        values = np.pad(np.where(near[..., None], light[first:stop], 0).astype(np.float32),
                        (pad_rows, (1, 1), (0, 0)))
        count_rows = rows.stop - rows.start
        total = np.zeros((count_rows,) + light.shape[1:], np.float32)
        count = np.zeros((count_rows, width), np.float32)
        for dy in (0, 1, 2):
            for dx in (0, 1, 2):
                total += values[dy:dy + count_rows, dx:dx + width]
                count += weights[dy:dy + count_rows, dx:dx + width]
        fill = ~geometry[rows] & (count > 0)
        band = out[rows]
        band[...] = light[rows]
        band[fill] = total[fill] / count[fill][:, None]
    over_row_bands(height, spread)
    return out


def bounce_light(lighting, geometry: np.ndarray, world_in_image: bool = True, world_light=None) -> np.ndarray:
    """The light before albedo that the finished frame adds in place of the render's own bounce:
    SSDO Indirect (and SSDO Direct when the image lacks the world's diffuse light, and the
    world's light traced apart when the image has the lamps alone: FrameSource.world_light),
    spread one pixel into the background around geometry for the render's filtered edge pixels.
    The compositor's group adds this same light (writeback's `SSDO Bounce` image)."""
    light = lighting.indirect if world_in_image else lighting.indirect + lighting.direct
    light = spread_into_edges(np.asarray(light, np.float32), geometry)
    if world_light is not None:
        light = light + spread_into_edges(np.asarray(world_light, np.float32), geometry)
    return light


def finished_frame(source: FrameSource | None, lighting, geometry: np.ndarray, background=None,
                   narrow=None) -> FinishedFrame:
    """The finished frame from `source` and SSDO's `lighting` (a recipe.Lighting of the same frame).

    geometry: (H, W) bool, the pixels SSDO lit. background: (H, W, 3) world radiance along each
    pixel's view ray, used only when the source was rendered without the world (and the film is
    not transparent). narrow: the pass render's edge_coverage.NarrowPasses when the source is a
    filtered frame of its own: its silhouette pixels then give each surface they cover its own
    light. Without a source (an input with no Combined pass), the diffuse image
    `SSDO Lit` with the geometry as alpha. Made in blocks of rows on threads (spread_into_edges).
    """
    if source is None:
        lit, alpha = lighting.lit, np.asarray(geometry, np.float32)[..., None]
        return FinishedFrame(_in_bands(lit.shape[:2], lambda rows: (lit[rows], alpha[rows])), DIFFUSE_ONLY)
    image = as_rgba(np.asarray(source.image, np.float32))
    if source.own_light_inseparable:
        # bench/eevee_frames.py: Eevee's image + SSDO's bounce 0.118 against Eevee's own 0.070
        # outdoors (1.52 against 1.22 in the street canyon): never deliver a frame worse than it
        return FinishedFrame(_in_bands(image.shape[:2], lambda rows: (image[rows],)), RENDER_KEPT)
    albedo = np.asarray(source.diffuse_color, np.float32)
    light = bounce_light(lighting, geometry, source.world_in_image, source.world_light)
    own = source.diffuse_indirect
    replaced = own is not None and bool(np.any(own))
    black_world = not source.shows_world and not source.film_transparent and background is not None
    added = None
    if narrow is not None:          # the image only picks the pixels looked at (edge_coverage.covered_light)
        with np.errstate(invalid="ignore", over="ignore"):
            added = covered_light(light, narrow, albedo, image)

    def made(rows):
        with np.errstate(invalid="ignore", over="ignore"):     # a render's inf/NaN: made 0 after
            colour = albedo[rows, :, :3]
            rgb = image[rows, :, :3] + (light[rows] * colour if added is None else added[rows])
            alpha = image[rows, :, 3:4]
            if replaced:
                rgb = rgb - np.asarray(own[rows], np.float32)[..., :3] * colour
            if black_world:
                # the render's world was black: what it would have shown is the world's own
                # radiance, behind whatever part of each pixel the geometry does not cover
                rgb = rgb + (1.0 - alpha) * np.asarray(background[rows], np.float32)[..., :3]
                alpha = np.ones_like(alpha)
            return np.maximum(rgb, 0.0), alpha
    return FinishedFrame(_in_bands(image.shape[:2], made), BOUNCE_REPLACED if replaced else BOUNCE_ADDED)


def _in_bands(shape, parts) -> np.ndarray:
    """(H, W, 4) float32 from parts(rows) -> arrays whose channels, side by side, are the RGBA of
    those rows, with NaN and inf made 0; in blocks of rows on threads."""
    out = np.empty(tuple(shape) + (4,), np.float32)

    def fill(rows):
        band, first = out[rows], 0
        for part in parts(rows):
            band[..., first:first + part.shape[-1]] = part
            first += part.shape[-1]
        band[~np.isfinite(band)] = 0.0
    over_row_bands(shape[0], fill)
    return out


def world_background(camera, environment) -> np.ndarray:
    """(H, W, 3) radiance of `environment` (UniformEnvironment or EquirectEnvironment) along each
    pixel's view ray: the background a render with that world shows."""
    from ..scene.camera import camera_rays
    from ..scene.environment import UniformEnvironment, direction_to_equirect_uv

    shape = (camera.height, camera.width, 3)
    if environment is None:
        return zeros(shape)
    if not hasattr(environment, "image"):       # a colour, or a UniformEnvironment
        environment = environment if isinstance(environment, UniformEnvironment) else UniformEnvironment(environment)
        return np.broadcast_to(environment.color.astype(np.float32), shape).copy()
    _, direction = camera_rays(camera)
    u, v = direction_to_equirect_uv(direction[..., 0], direction[..., 1], direction[..., 2])
    image = environment.image[..., :3].astype(np.float32)
    height, width = image.shape[:2]
    # bilinear between texel centres: a 128x64 bake seen through a 50 mm lens would show its texels
    y = np.clip((1.0 - v) * height - 0.5, 0.0, height - 1.0)
    x = u * width - 0.5
    y0, x0 = np.floor(y).astype(np.int64), np.floor(x).astype(np.int64)
    fy, fx = (y - y0)[..., None].astype(np.float32), (x - x0)[..., None].astype(np.float32)
    y1, x0, x1 = np.minimum(y0 + 1, height - 1), np.mod(x0, width), np.mod(x0 + 1, width)   # u wraps round
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float32)
