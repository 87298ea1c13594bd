"""The converged one-bounce references every contender is scored against, cached on disk (apart
from the run, so bench.pipeline and bench.screen_space_limit score against the same ones)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

CACHE = Path(__file__).resolve().parent / "cache"
BENCH_VERSION = 1


def scene_key(blender, scene_name, parts: tuple) -> str:
    """A cached reference's key: the scene file and what else it was rendered with (`parts`)."""
    digest = hashlib.sha1()
    digest.update(blender.scene_file(scene_name).read_bytes())
    digest.update(repr(parts).encode())
    return digest.hexdigest()[:16]


def _reference_key(blender, scene_name, config) -> str:
    import bpy
    return scene_key(blender, scene_name, (BENCH_VERSION, bpy.app.version_string, config.width, config.height,
                                           config.reference_samples))


def reference(blender, scene_name, config, folder, log):
    """Converged one-bounce passes and the world-only direct light, cached on disk."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"{scene_name}_{_reference_key(blender, scene_name, config)}.npz"
    if path.is_file():
        log(f"{scene_name}: reference from cache {path.name}")
        return dict(np.load(path))
    log(f"{scene_name}: rendering the reference ({config.reference_samples} samples, one bounce)")
    half = max(1, config.reference_samples // 2)
    scene = blender.open_scene(scene_name, config.width, config.height)
    a, _ = blender.render_cycles(scene, folder, half, max_bounces=1, seed=1, tag="ref_a")
    b, _ = blender.render_cycles(scene, folder, half, max_bounces=1, seed=2, tag="ref_b")
    # Direct light from the world alone converges much faster than the bounce.
    world, _ = blender.render_cycles(scene, folder, max(1, half // 2), max_bounces=0, lamps=False, seed=3,
                                     tag="ref_world")
    final_a, final_b = a["combined"], b["combined"]
    data = {"final": 0.5 * (final_a + final_b), "final_a": final_a, "final_b": final_b,
            "indirect": 0.5 * (a["diffuse_indirect"] + b["diffuse_indirect"]),
            "world_direct": world["diffuse_direct"], "diffuse_color": a["diffuse_color"],
            "normal": a["normal"]}
    np.savez_compressed(path, **data)
    return data
