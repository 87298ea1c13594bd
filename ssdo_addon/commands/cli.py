"""Command line: `python -m ssdo_addon passes IN.exr -o OUT.exr [options]`.

A user error prints one line `ssdo: error: ...` and exits with code 2; nothing is written.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..config.settings import SSDOSettings
from ..errors import SSDOInputError
from ..files import exr_io, paths, preview, provenance
from ..files.display import ViewSettings
from ..files.frame_exr import write_frame_exr
from ..files.passes import load_context, load_passes
from ..lighting.compute import trace_camera
from ..lighting.frame_path import COMPILED_NOTE, light_frame
from ..lighting.recipe import BLACK_WORLD_RENDER, NORMAL_RENDER
from ..options import OPTIONS
from ..options import kernel_settings as declared_kernel_settings
from ..scene.camera import Camera
from ..scene.context import border_of
from ..scene.environment import EquirectEnvironment, UniformEnvironment
from .exits import exit_code, terminate_as_interrupt

DEFAULTS = SSDOSettings()



class _Parser(argparse.ArgumentParser):
    """Argument errors as one `ssdo: error:` line (the usage stays in --help)."""

    def error(self, message):
        raise SSDOInputError(message)


class _Typed:
    """A number type that remembers what the user typed, so messages name it ('got -1')."""

    def __init__(self, kind):
        self.kind = kind
        self.__name__ = kind.__name__

    def __call__(self, text):
        try:
            value = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if self.kind is int else 'a number'}, "
                                             f"got {text!r}") from None
        typed = type(f"Typed{self.kind.__name__}", (self.kind,), {"__repr__": lambda _self: text})
        return typed(value)


INT, FLOAT = _Typed(int), _Typed(float)


def PATH(text: str) -> Path:
    """A file or folder as typed (a type, like INT): an empty one is refused, where Path("")
    would be ".", this folder."""
    if not text.strip():
        raise argparse.ArgumentTypeError("is empty")
    return Path(text)


def _color(text: str):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected R,G,B numbers, got {text!r}") from None
    if len(values) == 1:
        values *= 3
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected R,G,B (three numbers), got {text!r}")
    if not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"world colour must be three finite non-negative numbers, got {text!r}")
    return values


_NUMBER_LIKE = re.compile(r"-[0-9.][0-9.,eE+-]*")


def _attach_negative_values(argv, parser):
    """`--radius -1` and `--world-color -1,-1,-1` as `--radius=-1`: argparse would take a value
    that starts with '-' (and is not a plain negative number) for an option."""
    takes_value = {option for action in _all_actions(parser) if action.nargs is None and action.option_strings
                   and not isinstance(action, (argparse._StoreTrueAction, argparse._VersionAction))
                   for option in action.option_strings}
    out, index = [], 0
    while index < len(argv):
        token = argv[index]
        if token in takes_value and index + 1 < len(argv) and _NUMBER_LIKE.fullmatch(argv[index + 1]):
            out.append(f"{token}={argv[index + 1]}")
            index += 2
            continue
        out.append(token)
        index += 1
    return out


def _all_actions(parser):
    for action in parser._actions:
        yield action
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _all_actions(sub)


def _declared_options(command, surface: str, defaults: bool) -> None:
    """The settings declared for `surface` ("passes" or "render") in options.py, one option each,
    named as everywhere else. None when not given: `passes` starts from what its input's header
    states, else from the defaults that --help shows (`defaults`); `render` from the scene's panel."""
    for option in OPTIONS:
        if surface not in option.surfaces:
            continue
        shown = f" (default {_spelled(option.default)})" if defaults and option.group == "kernel" else ""
        extra = {"metavar": "PERCENT"} if option.unit == "PERCENTAGE" else {}
        if option.kind == "bool":
            command.add_argument(option.flag, action=argparse.BooleanOptionalAction, default=None,
                                 help=_literal(f"{option.help}{shown}"))
        elif option.kind == "enum":
            described = "; ".join(f"{value}: {help_}" for value, _, help_ in option.choices)
            command.add_argument(option.flag, choices=option.values, default=None,
                                 help=_literal(f"{option.help}. {described}{shown}"))
        else:
            limits = f", {_spelled(option.minimum)}..{_spelled(option.maximum)}" if option.maximum is not None else ""
            command.add_argument(option.flag, type=INT if option.kind == "int" else FLOAT, default=None,
                                 help=_literal(f"{option.help}{limits}{shown}"), **extra)


def _literal(help_text: str) -> str:
    """A declared help text as argparse shows it: argparse %-formats help, and the panel's
    tooltips (the same text) speak of "25 %"."""
    return help_text.replace("%", "%%")


def _spelled(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value).lower() if isinstance(value, bool) else str(value)


def command_parser(prog: str, description: str):
    """(parser, its subcommands) with one-line errors: the core's and the Blender side's commands."""
    parser = _Parser(prog=prog, description=description)
    parser.add_argument("--version", action="version", version=f"ssdo {__version__}")
    return parser, parser.add_subparsers(dest="command", required=True, parser_class=_Parser)


def build_parser() -> argparse.ArgumentParser:
    parser, commands = command_parser(
        "python -m ssdo_addon", "Screen-Space Directional Occlusion (Ritschel et al. 2009) for Blender renders.")

    passes = commands.add_parser(
        "passes", help="light the passes of a Blender multilayer EXR",
        description="Read Position, Normal, Diffuse Color, Diffuse Direct (and Emission, Depth, Combined) from a "
                    "Blender multilayer EXR, compute SSDO, and write the layers SSDO Combined (the finished "
                    "frame), SSDO Direct, SSDO Indirect, SSDO Lit (the diffuse image alone) and, with "
                    "--ao-layer, SSDO AO to a multilayer EXR (with --exr-passes the input's passes too). "
                    "Direct and Indirect are light before albedo, like Blender's Diffuse Direct/Indirect. "
                    "Every file is checked before any work; the input is never written.")
    passes.add_argument("input", type=PATH, help="multilayer EXR written by Blender (or one with the same passes)")
    passes.add_argument("-o", "--output", type=PATH, required=True,
                        help="multilayer .exr to write (atomically; its folder is made if missing)")
    passes.add_argument("--camera", type=PATH,
                        help="camera JSON {width, height, world_to_camera, world_to_ndc}; default: the "
                             "EXR's worldToCamera/worldToNDC attributes")
    _declared_options(passes, "passes", defaults=True)   # an EXR written by this add-on states its own (ssdoSettings)
    passes.add_argument("--direct-without-world", action="store_true",
                        help="the input's Diffuse Direct holds no world light (a render with a black world, "
                             "like the add-on's screen-space pass render): SSDO then adds the world's light "
                             "from --world-color or --world-map. Default: Blender's normal render, whose "
                             "Diffuse Direct already holds the world (SSDO adds the bounce only), unless the "
                             "file states otherwise (EXRs written by this add-on do)")
    world = passes.add_mutually_exclusive_group()
    world.add_argument("--world-color", type=_color, metavar="R,G,B",
                       help="uniform world radiance, linear, with --direct-without-world; an EXR written by "
                            "this add-on states the world it was lit with, and is lit with it again when "
                            "neither is given (1,1,1 is a white sky)")
    world.add_argument("--world-map", type=PATH, metavar="EQUIRECT.exr",
                       help="equirectangular world radiance map in Blender's orientation, with "
                            "--direct-without-world (8-bit images are taken as sRGB and made linear)")
    passes.add_argument("--preview", type=PATH, metavar="PNG",
                        help="also write the finished frame (SSDO Combined) as an 8-bit .png, .jpg or .tif, "
                             "through the view transform the input's header states (else plain sRGB)")
    passes.add_argument("--view-layer", help="view layer to read (default: the first with a Position pass)")
    passes.add_argument("--view", metavar="NAME",
                        help="the view of a multi-view (Stereo 3D) EXR to light, e.g. left; each view has its "
                             "own camera (python -m ssdo_blender camera SCENE.blend --view left)")
    for kind, example in (("position", "Position"), ("normal", "Normal"), ("color", "Diffuse Color"),
                          ("direct", "Diffuse Direct"), ("emission", "Emission")):
        passes.add_argument(f"--{kind}-pass", metavar="NAME",
                            help=f"name of the {example} pass if it is named differently "
                                 f"(a pass name, or Layer.Pass)")
    passes.add_argument("-q", "--quiet", action="store_true", help="no progress or summary on stderr")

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


def kernel_settings(args, base: SSDOSettings) -> SSDOSettings:
    """`base` with the options the user gave, validated (the message names what was typed)."""
    return declared_kernel_settings({option.name: getattr(args, option.name, None) for option in OPTIONS
                                     if option.group == "kernel"}, base)


def _context_view(source, passes, camera_file, settings, camera, log):
    """The context view `source` holds (an EXR Render SSDO wrote with EXR Passes), if it can light
    this frame with these settings; else None, and a line saying what is left out."""
    stated = (passes.attributes or {}).get(provenance.CONTEXT_VIEW_ATTRIBUTE)
    if not stated:
        return None
    context = load_context(source) if camera_file is None else None
    if context is not None and camera is not None and settings.mode == "bitmask":
        try:
            border_of(context.camera, trace_camera(camera, settings))
            log(f"lit with the {stated} % context view {source} holds")
            return context
        except SSDOInputError:
            pass
    log(f"{source} was lit with a {stated} % context view around the frame, which "
        f"{'this file does not hold' if context is None else 'these settings cannot use (its grid is another Resolution)'}"
        ": the light from beyond the frame is left out")
    return None


def run_passes(args) -> None:
    log = (lambda message: None) if args.quiet else (lambda message: print(f"ssdo: {message}", file=sys.stderr))
    job = _passes_job(args, log)
    start = time.perf_counter()
    lit = light_frame(job.passes, job.camera, job.settings, job.contents, job.environment,
                      progress=_Progress(not args.quiet), ao=bool(args.ao_layer), context=job.context)
    seconds = time.perf_counter() - start
    view = ViewSettings.from_attributes(job.passes.attributes or {})
    _write_outputs(args, job, lit, view, log)
    _summary(args, job, lit, seconds, view, log)


@dataclass
class _PassesJob:
    """What `passes` lights: the input's passes, camera, settings, world and context view."""

    source: Path
    passes: object
    camera: Camera
    settings: SSDOSettings
    contents: object
    environment: object
    context: object
    lit_with: dict


def _passes_job(args, log) -> _PassesJob:
    """Everything the user typed and the input states, checked before any lighting."""
    kernel_settings(args, DEFAULTS)
    source = paths.exr_input(args.input)
    camera_file = paths.camera_input(args.camera) if args.camera else None
    world_map = paths.existing_file(args.world_map, "world map") if args.world_map else None
    paths.check_outputs([source, camera_file, world_map], {
        "-o": (args.output, (".exr",), "the SSDO layers (a multilayer OpenEXR)"),
        "--preview": (args.preview, paths.PREVIEW_SUFFIXES, "the 8-bit sRGB preview")})
    fixed_camera = None
    if camera_file and paths.is_blend(camera_file):
        raise SSDOInputError(f"--camera {camera_file} is a .blend: its camera needs Blender; write it first with "
                             f"python -m ssdo_blender camera {camera_file} -o camera.json, then --camera camera.json")
    elif camera_file:
        fixed_camera = Camera.from_json(camera_file)
    given_map = EquirectEnvironment.from_file(world_map, log) if world_map else None   # checked, used or not

    overrides = {"position": args.position_pass, "normal": args.normal_pass, "diffuse_color": args.color_pass,
                 "diffuse_direct": args.direct_pass, "emission": args.emission_pass}
    passes = load_passes(source, args.view_layer, {k: v for k, v in overrides.items() if v}, view=args.view)
    stated = provenance.read(source, passes.attributes)            # what the file was lit with, if it says
    settings = kernel_settings(args, stated.base_settings(DEFAULTS))
    if stated.settings is not None:
        log(f"kernel settings as {source}'s header states them, with the options given")
    context = _context_view(source, passes, camera_file, settings, fixed_camera or passes.camera, log)
    camera = fixed_camera or passes.camera
    if camera is None:
        raise SSDOInputError(f"{source} has no worldToCamera/worldToNDC attributes; pass --camera CAMERA.json")
    contents = _contents(args, passes)
    environment = _environment(args, source, contents, stated, given_map, world_map, log)
    for note in passes.notes:
        log(note)
    lit_with = provenance.header(environment, settings)   # so that this output can be lit again as it was
    if context is not None:
        lit_with[provenance.CONTEXT_VIEW_ATTRIBUTE] = passes.attributes[provenance.CONTEXT_VIEW_ATTRIBUTE]
    return _PassesJob(source, passes, camera, settings, contents, environment, context, lit_with)


def _contents(args, passes):
    """What the input's Diffuse Direct holds: as the user says, else as the file states."""
    if args.direct_without_world:
        return BLACK_WORLD_RENDER
    if passes.direct_has_world is not None:
        return BLACK_WORLD_RENDER if not passes.direct_has_world else NORMAL_RENDER
    return NORMAL_RENDER


def _environment(args, source, contents, stated, given_map, world_map, log):
    """The world light SSDO brings (None where the passes hold it), and a line where one given is not used."""
    if contents.direct_has_world:
        if args.world_color or world_map:
            log(f"the input's Diffuse Direct already holds the world's light (a normal render), so "
                f"{f'--world-map {world_map}' if world_map else '--world-color'} is not used; add "
                "--direct-without-world if the render's world was black")
        return None
    environment = given_map or (UniformEnvironment(args.world_color) if args.world_color else None)
    if environment is None:
        environment = stated.environment(log)
        if environment is None:
            raise SSDOInputError(
                f"{source}'s Diffuse Direct holds no world light and nothing says what the world was: "
                "give --world-color R,G,B or --world-map EQUIRECT.exr (--world-color 1,1,1 is the white "
                "sky earlier versions assumed)")
        log(f"lighting with the world {source}'s header states ({stated.world})")
    return environment


def _write_outputs(args, job: _PassesJob, lit, view, log) -> None:
    """The EXR, and the preview encoded on a second thread meanwhile (both release the GIL: the
    two writes took 1.3-1.9x as long one after the other at 1080p). The preview is staged beside
    its path and moved there once the EXR is written, so a run whose EXR fails leaves neither."""
    with paths.staged(args.preview) if args.preview else contextlib.nullcontext() as staged, \
            ThreadPoolExecutor(1) as writer:          # left once the preview's encoding is done
        encoding = writer.submit(preview.write_preview, staged, lit.lighting.combined, view, log) if staged else None
        # the input's passes too, when asked: then this output can be lit again
        write_frame_exr(args.output, job.passes, lit.lighting, job.contents, job.camera, frame=lit.frame,
                        view=view, lit_with=job.lit_with, with_passes=bool(args.exr_passes), context=job.context,
                        codec=args.exr_codec or exr_io.DEFAULT_EXR_CODEC)
        if encoding is not None:
            encoding.result()


def _summary(args, job: _PassesJob, lit, seconds: float, view, log) -> None:
    settings, camera = job.settings, job.camera
    unit = "slice" if settings.mode == "bitmask" else "sample"
    world = {"traced": "world light traced by the render", "screen": "world light in screen space"}
    compiled = ", compiled march" if lit.stats["compiled_march"] else ""
    log(f"wrote {args.output} ({camera.width}x{camera.height}, {settings.mode}, {settings.samples} "
        f"{unit}{'s' if settings.samples != 1 else ''}{compiled}, {world[lit.lighting.world_light]}, "
        f"{lit.stats['geometry_pixels']} geometry pixels, {seconds:.2f} s)")
    for note in lit.notes:
        if note != COMPILED_NOTE:            # said in the line above
            log(note)
    if args.preview:
        # the finished frame as Blender would save it: the view transform the input states, else Standard
        log(f"wrote preview {args.preview} ({(view or ViewSettings()).view_transform} view)")


BLENDER_COMMANDS = ("render", "camera")


def main(argv=None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)

    def work():
        if argv and argv[0] in BLENDER_COMMANDS:
            raise SSDOInputError(f"`{argv[0]}` needs Blender's Python module and runs with the add-on: "
                                 f"python -m ssdo_blender {argv[0]} ... (after pip install -e . in this folder), "
                                 f"or python ADDON_FOLDER {argv[0]} ...")
        args = parser.parse_args(_attach_negative_values(argv, parser))
        terminate_as_interrupt()
        run_passes(args)

    return exit_code(work)
