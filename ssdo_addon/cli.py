"""Command line: `python -m ssdo_addon passes IN.exr -o OUT.exr [options]`.

A user error prints one line `ssdo: error: ...` and exits with code 2; nothing is written.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


from . import __version__, exr_io
from .api import compute_ssdo
from .camera import Camera
from .environment import EquirectEnvironment, UniformEnvironment
from .errors import SSDOInputError
from .passes import lit_image, load_passes
from .settings import MAX_SAMPLES, MODES, SSDOSettings

DEFAULTS = SSDOSettings()

EXIT_INPUT_ERROR = 2


def _color(text: str):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected R,G,B numbers, got {text!r}") from None
    if len(values) == 1:
        values *= 3
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected R,G,B (three numbers), got {text!r}")
    return values


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ssdo_addon",
        description="Screen-Space Directional Occlusion (Ritschel et al. 2009) for Blender renders.")
    parser.add_argument("--version", action="version", version=f"ssdo {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)

    passes = commands.add_parser(
        "passes", help="light the passes of a Blender multilayer EXR",
        description="Read Position, Normal, Diffuse Color, Diffuse Direct (and Emission, Depth) from a "
                    "Blender multilayer EXR, compute SSDO, and write the layers SSDO Direct, SSDO "
                    "Indirect and SSDO AO to a multilayer EXR. Direct and Indirect are light before "
                    "albedo, like Blender's Diffuse Direct/Indirect: (Direct + Indirect) x Diffuse "
                    "Color is their diffuse image.")
    passes.add_argument("input", type=Path, help="multilayer EXR written by Blender (or one with the same passes)")
    passes.add_argument("-o", "--output", type=Path, required=True, help="multilayer EXR to write (atomically)")
    passes.add_argument("--camera", type=Path,
                        help="camera JSON {width, height, world_to_camera, world_to_ndc}; default: the "
                             "EXR's worldToCamera/worldToNDC attributes")
    passes.add_argument("--samples", type=int, default=DEFAULTS.samples,
                        help=f"directions per pixel (slices in bitmask mode), 1..{MAX_SAMPLES} (default {DEFAULTS.samples})")
    passes.add_argument("--radius", type=float, default=DEFAULTS.radius,
                        help=f"r_max in scene units: how far occluders and senders are looked for (default {DEFAULTS.radius:g})")
    passes.add_argument("--bounce", type=float, default=DEFAULTS.bounce,
                        help=f"indirect bounce strength, 0 = off (default {DEFAULTS.bounce:g})")
    passes.add_argument("--seed", type=int, default=DEFAULTS.seed, help=f"sample pattern seed (default {DEFAULTS.seed})")
    passes.add_argument("--no-denoise", action="store_true", help="write the raw estimate, without the geometry-aware blur")
    passes.add_argument("--mode", choices=MODES, default=DEFAULTS.mode,
                        help="classic: the paper's estimator; marched: march each direction to the radius and take "
                             "the first surface as the sender; bitmask: march screen-space slices and integrate "
                             f"each slice in 32 sectors (default {DEFAULTS.mode}, chosen by the benchmark)")
    passes.add_argument("--steps", type=int, default=DEFAULTS.steps,
                        help=f"march steps per direction in marched and bitmask modes (default {DEFAULTS.steps})")
    passes.add_argument("--thickness", type=float, default=DEFAULTS.thickness,
                        help=f"assumed surface thickness in scene units; 0 = infinitely thick (default {DEFAULTS.thickness:g})")
    passes.add_argument("--threads", type=int, default=0, help="worker processes, 0 = one per core (default)")
    world = passes.add_mutually_exclusive_group()
    world.add_argument("--world-color", type=_color, metavar="R,G,B",
                       help="uniform world radiance, linear (default 1,1,1)")
    world.add_argument("--world-map", type=Path, metavar="EQUIRECT.exr",
                       help="equirectangular world radiance map in Blender's orientation")
    passes.add_argument("--preview", type=Path, metavar="PNG",
                        help="also write the lit image, (Direct + Indirect) x Diffuse Color + the render's own "
                             "direct light, as an sRGB PNG to look at")
    passes.add_argument("--view-layer", help="view layer to read (default: the first with a Position pass)")
    for kind, example in (("position", "Position"), ("normal", "Normal"), ("color", "Diffuse Color"),
                          ("direct", "Diffuse Direct"), ("emission", "Emission")):
        passes.add_argument(f"--{kind}-pass", metavar="NAME",
                            help=f"name of the {example} pass if it is named differently "
                                 f"(a pass name, or Layer.Pass)")
    passes.add_argument("-q", "--quiet", action="store_true", help="no progress or summary on stderr")

    render = commands.add_parser(
        "render", help="render a .blend's passes with Blender (the bpy module) and light them",
        description="Open SCENE.blend with Blender's Python module (pip install bpy), render the passes SSDO "
                    "needs for each frame, and write DIR/<scene>_<frame>.exr (passes, SSDO layers, camera) "
                    "and a PNG of the lit image. Settings not given come from the scene's SSDO panel.")
    render.add_argument("blend", type=Path, help="the .blend file to render")
    render.add_argument("--out", type=Path, required=True, help="output folder (made if missing)")
    render.add_argument("--frames", help="frames to render, e.g. 1-10 or 1,3,5-7 (default: the current frame)")
    render.add_argument("--samples", type=int, help=f"directions per pixel, 1..{MAX_SAMPLES}")
    render.add_argument("--radius", type=float, help="sample radius r_max in scene units")
    render.add_argument("--bounce", type=float, help="indirect bounce strength, 0 = off")
    render.add_argument("--seed", type=int, help="sample pattern seed")
    render.add_argument("--no-denoise", action="store_true", help="write the raw estimate")
    render.add_argument("--mode", choices=MODES, help="estimator (see passes --help)")
    render.add_argument("--steps", type=int, help="march steps per direction (marched and bitmask modes)")
    render.add_argument("--thickness", type=float, help="assumed surface thickness in scene units")
    render.add_argument("--guard-band", type=float, metavar="PERCENT",
                        help="render the passes with this border (percent of the frame) and crop back")
    return parser


class _Progress:
    """One line on stderr, updated in place on a terminal, every 10% otherwise."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.last = -1

    def __call__(self, fraction: float):
        if not self.enabled:
            return
        percent = int(fraction * 100)
        step = 1 if self.tty else 10
        if percent // step == self.last // step:
            return
        self.last = percent
        end = "\r" if self.tty and percent < 100 else "\n"
        print(f"ssdo: lighting {percent:3d}%", end=end, file=sys.stderr, flush=True)


def run_passes(args) -> None:
    log = (lambda message: None) if args.quiet else (lambda message: print(f"ssdo: {message}", file=sys.stderr))
    if args.input.resolve() == args.output.resolve():
        raise SSDOInputError("the output would overwrite the input; choose another -o path")
    settings = SSDOSettings(samples=args.samples, radius=args.radius, bounce=args.bounce, seed=args.seed,
                            denoise=not args.no_denoise, threads=args.threads, mode=args.mode, steps=args.steps,
                            thickness=args.thickness).validated()
    overrides = {"position": args.position_pass, "normal": args.normal_pass, "diffuse_color": args.color_pass,
                 "diffuse_direct": args.direct_pass, "emission": args.emission_pass}
    passes = load_passes(args.input, args.view_layer, {k: v for k, v in overrides.items() if v})
    camera = Camera.from_json(args.camera) if args.camera else passes.camera
    if camera is None:
        raise SSDOInputError(f"{args.input} has no worldToCamera/worldToNDC attributes; pass --camera CAMERA.json")
    if args.world_map:
        environment = EquirectEnvironment(exr_io.read_image(args.world_map))
    else:
        environment = UniformEnvironment(args.world_color or (1.0, 1.0, 1.0))
    for note in passes.notes:
        log(note)

    start = time.perf_counter()
    result = compute_ssdo(passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask,
                          environment=environment, settings=settings, progress=_Progress(not args.quiet))
    seconds = time.perf_counter() - start
    exr_io.write_layers(args.output, {"SSDO Direct": result.direct, "SSDO Indirect": result.indirect,
                                      "SSDO AO": result.ao}, camera=camera, layer_prefix=passes.layer)
    unit = "slice" if settings.mode == "bitmask" else "sample"
    log(f"wrote {args.output} ({camera.width}x{camera.height}, {settings.mode}, {settings.samples} "
        f"{unit}{'s' if settings.samples != 1 else ''}, {result.stats['geometry_pixels']} geometry pixels, "
        f"{seconds:.2f} s)")
    if args.preview:
        exr_io.write_preview(args.preview, lit_image(passes, result))
        log(f"wrote preview {args.preview}")


def run_render(args) -> None:
    """Load the Blender side of the add-on from beside this package; only it imports bpy."""
    root = Path(__file__).resolve().parents[1]
    if not (root / "blender_manifest.toml").is_file():
        raise SSDOInputError(f"the render command needs the SSDO add-on sources around {root}")
    import importlib
    import importlib.util
    import pkgutil

    # The add-on imports this engine as `ssdo_blender.ssdo_addon`: give it this very package, so
    # there is one SSDOInputError (and one Camera...) on both sides.
    engine = sys.modules[__package__]
    for info in pkgutil.iter_modules(engine.__path__):
        if info.name != "__main__":
            importlib.import_module(f"{__package__}.{info.name}")
    for name in [n for n in sys.modules if n == __package__ or n.startswith(__package__ + ".")]:
        sys.modules["ssdo_blender." + name] = sys.modules[name]
    try:
        spec = importlib.util.spec_from_file_location("ssdo_blender", root / "__init__.py",
                                                      submodule_search_locations=[str(root)])
        package = importlib.util.module_from_spec(spec)
        sys.modules["ssdo_blender"] = package
        spec.loader.exec_module(package)
    except ImportError as error:
        raise SSDOInputError(f"the render command needs Blender's Python module ({error}); "
                             "pip install bpy, or run bpy.ops.ssdo.render() inside blender -b") from None
    batch = importlib.import_module("ssdo_blender.operators.batch")
    overrides = {"samples": args.samples, "radius": args.radius, "bounce": args.bounce, "seed": args.seed,
                 "denoise": False if args.no_denoise else None,
                 "mode": args.mode.upper() if args.mode else None, "steps": args.steps, "thickness": args.thickness,
                 "guard_band": args.guard_band}
    batch.render_frames(str(args.blend.resolve()), str(args.out.resolve()), args.frames, overrides,
                        register=package.register, log=lambda message: print(message, file=sys.stderr))


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "passes":
            run_passes(args)
        elif args.command == "render":
            run_render(args)
            # bpy can hang in its own exit handlers (a delayed-close thread); leave without them.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)
    except SSDOInputError as error:
        print(f"ssdo: error: {error}", file=sys.stderr)
        return EXIT_INPUT_ERROR
    except KeyboardInterrupt:
        print("ssdo: interrupted; nothing was written", file=sys.stderr)
        return 130
    return 0
