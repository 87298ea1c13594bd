"""The light a filtered frame's edge pixel adds: each surface under the pixel its own light.

SSDO lights the pass render's pixels, whose very narrow pixel filter makes every pass the surface
at the pixel centre. A frame rendered with the scene's pixel filter (the filtered frame) mixes,
in a pixel on a silhouette, the surfaces on both sides: its Diffuse Color is coverage x albedo
of each. Multiplying the centre surface's light by that mixed albedo gives the other surface the
centre's light: a dark face's light on the bright wall behind it, and back where the centre flips
along a slanted edge, a dotted line.

So at a pixel where a neighbour lies on another surface (off the pixel's plane, or turned away
from it), the frame's own filtered Diffuse Color says how much of each surface the pixel holds:
with a the pass render's albedo of each, the pixel's coverage of its centre surface is the alpha
that best explains

    filtered albedo = alpha a_centre + (1 - alpha) a_other

(least squares over the channels, leaning towards PRIOR_COVERAGE where the albedos cannot tell
the surfaces apart), and the pixel adds alpha a_centre L_centre + (1 - alpha) mean(a_other L_other),
each surface with its own light L. The frame's image would tell surfaces of one albedo apart too,
but its noise and denoiser against the pass render's measured worse on the benchmark's rooms
(bench/results/edge_crops.md): it only picks the pixels looked at. A neighbour in the background
leaves the pixel as it was (finished_frame spreads the light into the background side). Pixels
away from edges are a_filtered x L, as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# A neighbour is on another surface when it lies off the pixel's plane by more than this slope
# (its offset's sine against the plane) or its normal turns away by more than NORMAL_COS.
PLANE_SLOPE = 0.25
NORMAL_COS = 0.9
# What a pixel whose centre hit a surface holds of it when neither its albedo nor its image tells
# (two grey surfaces lit alike): about its mean for pixels beside an edge under a 1.5 px filter.
PRIOR_COVERAGE = 0.75
PRIOR_WEIGHT = 1e-3
# A pixel is looked at only where its filtered albedo (noise-free) or its image (in units of the
# frame's mean radiance, above a denoised render's noise) is not its centre surface's.
ALBEDO_GAP = 0.004
IMAGE_GAP = 0.15
_OFFSETS = tuple((dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0))


@dataclass(frozen=True)
class NarrowPasses:
    """The pass render's per-centre passes beside a filtered frame: albedo and what each surface
    sends before any bounce (H, W, 3), positions and normals (H, W, 3), geometry (H, W)."""

    albedo: np.ndarray
    radiance: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    geometry: np.ndarray


def narrow_beside(passes, frame) -> NarrowPasses | None:
    """The pass render's passes as NarrowPasses when `frame` (a FrameSource) is a filtered render
    of its own (its albedo not the passes'), else None: the passes are then the frame's own."""
    if frame is None or passes.diffuse_color is None or passes.radiance is None or \
            frame.diffuse_color is passes.diffuse_color or np.shape(frame.diffuse_color)[:2] != passes.mask.shape:
        return None
    return NarrowPasses(albedo=passes.diffuse_color, radiance=passes.radiance, position=passes.position,
                        normal=passes.normal, geometry=passes.mask)


def covered_light(light, narrow: NarrowPasses, filtered_albedo, filtered_image) -> np.ndarray:
    """(H, W, 3): what the bounce adds to each pixel of the filtered frame, light (before albedo,
    H, W, 3) times the albedo of each surface the pixel covers (module docstring). filtered_image:
    the frame's image (H, W, 3+). Only pixels whose filtered albedo or image is not their centre
    surface's are taken apart (a few per cent of a frame); the rest are light x filtered albedo."""
    light = np.asarray(light, np.float32)
    filtered_albedo = np.asarray(filtered_albedo, np.float32)[..., :3]
    out = light * filtered_albedo
    height, width = narrow.geometry.shape
    candidates = _candidates(narrow, filtered_albedo, np.asarray(filtered_image, np.float32)[..., :3],
                             _radiance_scale(narrow))
    if candidates.size == 0:
        return out
    flat = lambda array: np.asarray(array, np.float32).reshape(height * width, -1)[:, :3]
    albedo, light_flat = flat(narrow.albedo), flat(light)
    count = np.zeros(candidates.size, np.float32)
    background = np.zeros(candidates.size, bool)
    sums = np.zeros((2, candidates.size, 3), np.float32)      # the other surface's albedo, and albedo x light
    for near, empty, elsewhere in _neighbour_surfaces(candidates, narrow):
        background |= empty
        count += elsewhere
        sums[0] += np.where(elsewhere[:, None], albedo[near], 0)
        sums[1] += np.where(elsewhere[:, None], albedo[near] * light_flat[near], 0)
    edge = (count > 0) & ~background
    pixels = candidates[edge]
    if pixels.size == 0:
        return out
    other_albedo, other_lit = sums[:, edge] / count[edge][None, :, None]
    albedo_gap = albedo[pixels] - other_albedo
    seen_albedo = filtered_albedo.reshape(-1, 3)[pixels] - other_albedo
    numerator = np.sum(albedo_gap * seen_albedo, axis=-1) + PRIOR_WEIGHT * PRIOR_COVERAGE
    denominator = np.sum(albedo_gap ** 2, axis=-1) + PRIOR_WEIGHT
    alpha = np.clip(numerator / denominator, 0.0, 1.0)[:, None]
    out.reshape(-1, 3)[pixels] = alpha * (light_flat[pixels] * albedo[pixels]) + (1 - alpha) * other_lit
    return out


def surface_edges(position, normal, geometry) -> np.ndarray:
    """(H, W) bool: geometry pixels with a 3x3 neighbour on another surface or in the background,
    by the same tests as covered_light, and those on the frame's border (what the benchmark scores
    silhouettes on, bench/results/edge_crops.md)."""
    geometry = np.asarray(geometry, bool)
    narrow = NarrowPasses(albedo=None, radiance=None, position=position, normal=normal, geometry=geometry)
    pixels = np.flatnonzero(geometry)
    edge = np.zeros(pixels.size, bool)
    for _, empty, elsewhere in _neighbour_surfaces(pixels, narrow):
        edge |= empty | elsewhere
    edges = np.zeros(geometry.size, bool)
    edges[pixels[edge]] = True
    edges = edges.reshape(geometry.shape)
    for border in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
        edges[border] |= geometry[border]
    return edges


def _neighbour_surfaces(pixels, narrow: NarrowPasses):
    """For each 3x3 neighbour of the flat `pixels`: (its flat index, whether it is in the frame's
    background, whether it is geometry on another surface: off the pixel's plane or turned away).
    A neighbour past the frame's edge is neither."""
    height, width = narrow.geometry.shape
    position = np.asarray(narrow.position, np.float32).reshape(height * width, -1)[:, :3]
    normal = np.asarray(narrow.normal, np.float32).reshape(height * width, -1)[:, :3]
    geometry = narrow.geometry.reshape(-1)
    rows, cols = np.divmod(pixels, width)
    own_position, own_normal = position[pixels], normal[pixels]
    for dy, dx in _OFFSETS:
        inside = (rows + dy >= 0) & (rows + dy < height) & (cols + dx >= 0) & (cols + dx < width)
        near = np.where(inside, pixels + dy * width + dx, pixels)
        offset = position[near] - own_position
        slope = np.abs(np.einsum("kc,kc->k", offset, own_normal)) / np.maximum(np.linalg.norm(offset, axis=-1), 1e-30)
        turned = np.einsum("kc,kc->k", normal[near], own_normal) < NORMAL_COS
        yield near, inside & ~geometry[near], inside & geometry[near] & ((slope > PLANE_SLOPE) | turned)


def _candidates(narrow: NarrowPasses, filtered_albedo, filtered_image, scale: float) -> np.ndarray:
    """Flat indices of the geometry pixels whose filtered albedo or image differs from what their
    centre surface alone would give: the only pixels that can hold two surfaces."""
    albedo_gap = np.abs(filtered_albedo - np.asarray(narrow.albedo, np.float32)[..., :3]).max(axis=-1)
    image_gap = np.abs(filtered_image - np.asarray(narrow.radiance, np.float32)[..., :3]).max(axis=-1) * scale
    differs = (albedo_gap > ALBEDO_GAP) | (image_gap > IMAGE_GAP)
    return np.flatnonzero(differs & narrow.geometry)


def _radiance_scale(narrow: NarrowPasses) -> float:
    """Weights the image's equations against the albedo's: radiance in units of the frame's mean."""
    sent = narrow.radiance[narrow.geometry]
    mean = float(np.mean(sent)) if sent.size else 0.0
    return 1.0 / mean if mean > 1e-8 else 0.0
