"""How much of a receiver's light no view from the camera holds (issue 23: beyond the frame, or the estimate?).

    python -m bench.hidden_share --scenes cornell_box window_interior street_eye_level

For a fixed random set of interior pixels of Render SSDO's pass render (the sample scene as the
benchmark sizes it, bench.frame_quality), cosine-weighted rays are cast against the scene's own
triangles. A ray's hit is *seen* when the pass render shows that very point (the pixel it projects
to holds a surface through it); otherwise it is *hidden*: behind the camera, past the frame's
edges or behind what the frame shows. Printed per scene: the share of rays that hit hidden
surfaces (and of all rays, those hitting surfaces behind the camera's plane, and those in front
of it but past the frame's edges: what a backward view and a wider one could add), the share that
hit nothing, and SSDO's Indirect against what the seen surfaces alone
send (the screen-space-limited bounce, the pass render's own sender radiance).
"""

from __future__ import annotations

import argparse
import importlib
import tempfile

import numpy as np

from . import frame_quality as fq


def _triangles(scene) -> np.ndarray:
    """(T, 3, 3) world-space triangles of every visible mesh, as evaluated for the render."""
    import bpy

    depsgraph = bpy.context.evaluated_depsgraph_get()
    triangles = []
    for obj in scene.objects:
        if obj.type != "MESH" or obj.hide_render:
            continue
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        mesh.calc_loop_triangles()
        matrix = np.array(evaluated.matrix_world)
        corners = np.array([v.co for v in mesh.vertices]) @ matrix[:3, :3].T + matrix[:3, 3]
        triangles += [corners[list(t.vertices)] for t in mesh.loop_triangles]
        evaluated.to_mesh_clear()
    return np.array(triangles)


def _nearest_hit(origin, direction, triangles) -> np.ndarray:
    """Distance to the nearest triangle along each ray (Moller-Trumbore), inf where none."""
    best = np.full(len(origin), np.inf)
    for a, b, c in triangles:
        e1, e2 = b - a, c - a
        p = np.cross(direction, e2)
        det = p @ e1
        with np.errstate(divide="ignore", invalid="ignore"):
            s = origin - a
            u = np.einsum("ij,ij->i", s, p) / det
            q = np.cross(s, e1)
            v = np.einsum("ij,ij->i", direction, q) / det
            t = (q @ e2) / det
        hit = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-5) & (t < best)
        best = np.where(hit, t, best)
    return best


def _cosine_rays(normal, rng) -> np.ndarray:
    u1, u2 = rng.random(len(normal)), rng.random(len(normal))
    helper = np.where(np.abs(normal[:, 0:1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    tangent = np.cross(normal, helper)
    tangent /= np.linalg.norm(tangent, axis=-1, keepdims=True)
    bitangent = np.cross(normal, tangent)
    radius, phi = np.sqrt(u1), 2 * np.pi * u2
    return ((radius * np.cos(phi))[:, None] * tangent + (radius * np.sin(phi))[:, None] * bitangent
            + np.sqrt(1 - u1)[:, None] * normal)


def measure(blender, name, pixels: int, rays: int) -> dict:
    from ssdo_addon.base.metrics import interior_mask

    scene = fq.open_scene(blender, name, fq.FULL.width, fq.FULL.height)
    package = blender.addon()
    package.pipeline.run.clear_cache()
    importlib.import_module("ssdo_addon.lighting.compute").forget_previous_frame()
    run = package.pipeline.run.SSDORun(scene, report=lambda level, message: None)
    run.run()
    passes = run.passes
    camera = package.pipeline.run.STATE.cache[run.key].camera
    mask = np.asarray(passes.mask, bool)
    position, normal = (np.asarray(a, np.float64) for a in (passes.position, passes.normal))
    radiance = np.asarray(passes.radiance, np.float64)
    rng = np.random.default_rng(0)
    picked = rng.choice(np.flatnonzero(interior_mask(mask).ravel()), pixels, replace=False)
    point, facing = position.reshape(-1, 3)[picked], normal.reshape(-1, 3)[picked]
    facing = facing / np.linalg.norm(facing, axis=-1, keepdims=True)
    triangles = _triangles(scene)
    height, width = mask.shape
    seen_light, hidden, missed = np.zeros((pixels, 3)), 0.0, 0.0
    behind, beside = 0.0, 0.0        # hidden hits behind the camera's plane; in front, past the frame's edges
    for _ in range(rays):
        direction = _cosine_rays(facing, rng)
        distance = _nearest_hit(point + facing * 1e-4, direction, triangles)
        hit = np.isfinite(distance)
        location = point + direction * np.where(hit, distance, 0.0)[:, None]
        clip = np.c_[location, np.ones(pixels)] @ camera.world_to_ndc.T
        ndc = clip[:, :3] / clip[:, 3:4]
        col = np.clip(((ndc[:, 0] + 1) / 2 * width).astype(int), 0, width - 1)
        row = np.clip(((1 - ndc[:, 1]) / 2 * height).astype(int), 0, height - 1)
        in_frame = hit & (clip[:, 3] > 0) & (np.abs(ndc[:, 0]) < 1) & (np.abs(ndc[:, 1]) < 1)
        shown = position[row, col]
        # seen: the pixel shows a surface through the hit point (on its tangent plane, nearby)
        seen = in_frame & mask[row, col] & (np.abs(np.einsum("ij,ij->i", normal[row, col], location - shown)) < 0.01) \
            & (np.linalg.norm(shown - location, axis=-1) < 0.2)
        seen_light += np.where(seen[:, None], radiance[row, col], 0.0)
        hidden += float((hit & ~seen).mean())
        behind += float((hit & (clip[:, 3] <= 0)).mean())
        beside += float((hit & (clip[:, 3] > 0) & ~in_frame).mean())
        missed += float((~hit).mean())
    seen_light /= rays
    indirect = np.asarray(run.result.indirect, np.float64).reshape(-1, 3)[picked]
    return dict(scene=name, hidden=hidden / rays, missed=missed / rays, behind=behind / rays, beside=beside / rays,
                ssdo_over_seen=float(indirect.mean() / max(seen_light.mean(), 1e-12)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", nargs="*", default=list(fq.SCENES))
    parser.add_argument("--pixels", type=int, default=1200)
    parser.add_argument("--rays", type=int, default=192)
    args = parser.parse_args(argv)
    from . import blender_runs as blender

    print("| scene | rays hitting hidden surfaces | of these, behind the camera | in front, past the frame's edges | "
          "within the frame, behind what it shows | rays hitting nothing | SSDO Indirect / seen senders' |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="ssdo_hidden_"):
        for name in args.scenes:
            row = measure(blender, name, args.pixels, args.rays)
            occluded = row['hidden'] - row['behind'] - row['beside']
            print(f"| {name} | {row['hidden']:.3f} | {row['behind']:.3f} | {row['beside']:.3f} | {occluded:.3f} | {row['missed']:.3f} | "
                  f"{row['ssdo_over_seen']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    from . import blender_runs

    blender_runs.run_as_script(main)
