"""The best any screen-space bounce can do on each sample scene, by exact ray casting.

    python -m bench.screen_space_limit [--pixels 1500] [--rays 512] [--scenes ...]

For a fixed random set of interior pixels, cosine-weighted rays are cast from the visible surface
with Blender's own `scene.ray_cast`. A ray brings the light leaving the surface it hits (lamp light
from the add-on's pass render plus the reference's world light, times albedo) when the camera sees
that surface, and nothing when the surface is hidden. That is the Indirect layer of a perfect
screen-space method: exact visibility and exact senders, but only the senders on screen. With the
reference's own world light as Direct, its final-image error on those pixels is a floor under every
screen-space estimator's; it is printed beside the default's and Classic's error on the same pixels.
References come from the benchmark's cache (run `python -m bench` first).

--second-layer also renders the surfaces just behind the visible ones (depth peeling: every
material lets camera rays pass its first surface) and lets hits on those bring their light too:
what a second depth layer could add to a screen-space bounce.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

from ssdo_addon.scene.synthetic import cosine_directions

from .config import FULL
from .references import reference


def peel_first_surface(bpy):
    """Make every node material transparent to camera rays at their first surface, so that a
    render shows the second layer (the Position and Normal passes skip transparent surfaces)."""
    for material in bpy.data.materials:
        if not material.use_nodes:
            continue
        tree = material.node_tree
        output = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.is_active_output), None)
        if output is None or not output.inputs["Surface"].links:
            continue
        surface = output.inputs["Surface"].links[0].from_socket
        path = tree.nodes.new("ShaderNodeLightPath")
        first = tree.nodes.new("ShaderNodeMath")
        first.operation = "LESS_THAN"
        first.inputs[1].default_value = 0.5
        tree.links.new(path.outputs["Transparent Depth"], first.inputs[0])
        camera_first = tree.nodes.new("ShaderNodeMath")
        camera_first.operation = "MULTIPLY"
        tree.links.new(path.outputs["Is Camera Ray"], camera_first.inputs[0])
        tree.links.new(first.outputs[0], camera_first.inputs[1])
        mix = tree.nodes.new("ShaderNodeMixShader")
        tree.links.new(camera_first.outputs[0], mix.inputs[0])
        tree.links.new(surface, mix.inputs[1])
        tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], output.inputs["Surface"])


def _keys(camera, passes):
    rows, _ = camera.relative_transforms()
    p_rel = passes.position.astype(np.float64) - camera.origin_world
    return np.where(passes.mask, np.einsum("c,hwc->hw", rows[2, :3], p_rel) + rows[2, 3], np.nan)


def screen_space_indirect(scene, depsgraph, camera, passes, senders, pixels, rays, rng, layer2=None):
    """Indirect light (before albedo) at each (row, col) from on-screen senders only; with
    layer2 = (passes, senders) of the peeled render, from senders in either layer."""
    import mathutils

    rows, _ = camera.relative_transforms()
    origin = camera.origin_world
    height, width = passes.mask.shape
    key = _keys(camera, passes)
    key2 = _keys(camera, layer2[0]) if layer2 is not None else None
    out = np.zeros((len(pixels), 3))
    for index, (row, col) in enumerate(pixels):
        point = passes.position[row, col].astype(np.float64)
        normal = passes.normal[row, col].astype(np.float64)
        normal /= np.linalg.norm(normal)
        start = mathutils.Vector(point + normal * 1e-4 * max(1.0, np.abs(point).max()))
        total = np.zeros(3)
        for direction in cosine_directions(normal, rays, rng):
            hit, location, *_ = scene.ray_cast(depsgraph, start, mathutils.Vector(direction))
            if not hit:
                continue
            projected = rows @ np.append(np.asarray(location) - origin, 1.0)
            if projected[2] <= 0:
                continue
            c, r = int(projected[0] / projected[2]), int(projected[1] / projected[2])
            if not (0 <= r < height and 0 <= c < width):
                continue
            tolerance = 0.01 * projected[2] + 1e-3
            if abs(projected[2] - key[r, c]) <= tolerance:
                total += senders[r, c]
            elif key2 is not None and abs(projected[2] - key2[r, c]) <= tolerance:
                total += layer2[1][r, c]                  # hidden, but in the second layer
            # else hidden behind what the camera sees there (NaN keys compare false)
        out[index] = total / rays
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pixels", type=int, default=1500)
    parser.add_argument("--rays", type=int, default=512)
    parser.add_argument("--scenes", nargs="*", default=list(FULL.scenes))
    parser.add_argument("--second-layer", action="store_true",
                        help="also let hits on the second depth layer (peeled render) bring their light")
    args = parser.parse_args(argv)
    import bpy

    from . import blender_runs as blender
    from .metrics import interior_mask, relative_rmse

    config = FULL
    limit_name = "screen-space limit, layers 1+2" if args.second_layer else "screen-space limit"
    lines = [f"| scene | {limit_name} | default | Classic N=16 r=0.5 | default / Classic | limit / Classic |",
             "| --- | --- | --- | --- | --- | --- |"]
    with tempfile.TemporaryDirectory(prefix="ssdo_limit_") as folder:
        for name in args.scenes:
            ref = reference(blender, name, config, folder, print)
            scene = blender.open_scene(name, config.width, config.height)
            from ssdo_addon import SSDOSettings  # loaded by open_scene
            from ssdo_addon.lighting.recipe import BLACK_WORLD_RENDER, light_passes

            # Black-world passes: the limit itself adds the exact world light (ref["world_direct"]).
            passes, _, _, _ = blender.ssdo_pass_render(scene, folder, config.gbuffer_samples, keep_world=False)
            camera, environment = blender.ssdo_inputs(scene)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            rng = np.random.default_rng(0)
            interior = np.argwhere(interior_mask(ref["normal"]) & passes.mask)
            pixels = interior[rng.choice(len(interior), min(args.pixels, len(interior)), replace=False)]
            albedo = passes.diffuse_color
            senders = passes.radiance + ref["world_direct"] * albedo
            layer2 = None
            if args.second_layer:
                import time
                peel_first_surface(bpy)
                start = time.perf_counter()
                peeled, _, _, _ = blender.ssdo_pass_render(scene, folder, config.gbuffer_samples, keep_world=False)
                print(f"{name}: second layer rendered in {time.perf_counter() - start:.2f} s; mean radiance "
                      f"{peeled.radiance[peeled.mask].mean():.3g} (first layer {passes.radiance[passes.mask].mean():.3g})")
                layer2 = (peeled, peeled.radiance)      # world light of hidden surfaces: not known
                depsgraph = bpy.context.evaluated_depsgraph_get()
            indirect = screen_space_indirect(scene, depsgraph, camera, passes, senders, pixels, args.rays,
                                             rng, layer2)
            r, c = pixels[:, 0], pixels[:, 1]
            truth = ref["final"][r, c]

            error = lambda final: relative_rmse(final, truth)
            limit = error(passes.radiance[r, c] + (ref["world_direct"][r, c] + indirect) * albedo[r, c])
            scores = {}
            # one bounce each, as the reference (bench/config.py's ONE_BOUNCE)
            for label, settings in (("default", SSDOSettings(diffuse_bounces=1)),
                                    ("classic", SSDOSettings(samples=16, radius=config.classic_radius, mode="classic",
                                                             diffuse_bounces=1))):
                lighting = light_passes(passes, camera, settings, BLACK_WORLD_RENDER, environment)
                scores[label] = error(lighting.lit[r, c])
            lines.append(f"| {name} | {limit:.3f} | {scores['default']:.3f} | {scores['classic']:.3f} | "
                         f"{scores['default'] / scores['classic']:.2f} | {limit / scores['classic']:.2f} |")
            print(lines[-1], flush=True)
    print("\n".join(lines))
    sys.stdout.flush()
    from ssdo_blender.pipeline.console import remove_blender_session_folder

    remove_blender_session_folder()
    os._exit(0)   # PyPI bpy can hang in its exit handlers


if __name__ == "__main__":
    main()
