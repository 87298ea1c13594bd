"""`python -m ssdo_blender render|camera ...`: the commands that need Blender's Python module.

They live with the add-on and run with the one engine, `ssdo_addon`,
so one process holds one engine; the bpy-free `python -m ssdo_addon passes` never loads this
side. What the user typed is checked with the core's parsers and checks before Blender's module
is imported; then the scene opens, and every path ends by os._exit (bpy's own exit handlers can
hang), removing Blender's session folder on the way.

    render SCENE.blend --out DIR [--frames 1-100:5] [settings]   render and light frames (batch.py)
    camera SCENE.blend -o camera.json [--frame N] [--view NAME]    the render camera (camera_export.py)
"""

from __future__ import annotations

import json
import os
import sys

from ssdo_addon.commands import requirements
from ssdo_addon.commands.cli import (DEFAULTS, INT, PATH, _attach_negative_values, _declared_options, _Parser,
                                     command_parser, kernel_settings)
from ssdo_addon.commands.exits import exit_code, terminate_as_interrupt
from ssdo_addon.config.settings import check_frame, parse_frames
from ssdo_addon.errors import SSDOInputError
from ssdo_addon.files import paths
from ssdo_addon.options import OPTIONS, check_values
from ssdo_addon.scene.camera import Camera


def build_parser() -> _Parser:
    parser, commands = command_parser(
        "python -m ssdo_blender", "SSDO for Blender's commands that need Blender's Python module (pip install bpy).")
    render = commands.add_parser(
        "render", help="render a .blend's passes with Blender (the bpy module) and light them",
        description="Open SCENE.blend with Blender's Python module, render the passes SSDO needs for each frame, "
                    "and write DIR/<scene>_<frame>.exr (the SSDO layers, the finished frame SSDO Combined, the "
                    "camera; the passes too with --exr-passes) and DIR/<scene>_<frame>.png (the finished frame "
                    "in the scene's view transform), each atomically. Existing frames there are replaced (see "
                    "--skip-existing). A frame that fails on "
                    "its input is reported and the others still run; the exit code is then 2. Settings not given "
                    "come from the scene's SSDO panel. Every option is checked before Blender starts; the .blend "
                    "is never written.")
    render.add_argument("blend", type=PATH, help="the .blend file to render")
    render.add_argument("--out", type=PATH, required=True, help="output folder (made if missing)")
    render.add_argument("--frames", help="frames to render: 5, 1-10, 1-100:5 (every 5th) or 1,3,5-7 "
                                         "(default: the scene's current frame)")
    _declared_options(render, "render", defaults=False)
    render.add_argument("--skip-existing", action="store_true",
                        help="leave frames whose EXR and PNG are both in DIR alone (a farm's re-run)")
    render.add_argument("--shot", metavar="FRAMES",
                        help="the whole shot --frames belongs to, when a farm task renders a part of it: each frame "
                             "is lit with the frames of its Shot Window in the shot (default: --frames)")
    render.add_argument("--stage", choices=("all", "trace", "finish", "clean"), default="all",
                        help="trace: render and light --frames alone into --records; finish: finish and write them "
                             "from there with their shot's light (a farm's two steps); clean: remove this job's "
                             "records; all: trace and finish here (the default)")
    render.add_argument("--records", type=PATH, metavar="DIR",
                        help="the folder a shot's frames wait in between --stage trace and finish")
    render.add_argument("-v", "--verbose", action="store_true", help="show Blender's own render output too")

    camera = commands.add_parser(
        "camera", help="write a .blend's render camera as the JSON that passes --camera reads",
        description="Open SCENE.blend with Blender's Python module and write its active camera at the render "
                    "resolution, as {width, height, world_to_camera, world_to_ndc} JSON: what `python -m "
                    "ssdo_addon passes --camera` needs for EXRs Blender wrote itself (they carry no camera). The "
                    ".blend is never written.")
    camera.add_argument("blend", type=PATH, help="the .blend file whose camera to write")
    camera.add_argument("-o", "--output", type=PATH, required=True, help="the .json to write (atomically)")
    camera.add_argument("--frame", type=INT, help="the frame whose camera to write (default: the scene's current)")
    camera.add_argument("--view", metavar="NAME",
                        help="the view of a Stereo 3D or Multi-View scene whose camera to write (left, right, "
                             "...): each eye's, for passes --view of the multi-view EXR it rendered")
    camera.add_argument("-v", "--verbose", action="store_true", help="show Blender's own output too")
    return parser


def _require_bpy(what: str) -> None:
    absent = requirements.missing(("bpy",))
    if absent:
        raise SSDOInputError(requirements.message(absent, what))


def _registered():
    """The add-on, registered once in this process (Scene.ssdo and its operators)."""
    import bpy

    from .. import register

    if not hasattr(bpy.types.Scene, "ssdo"):
        register(install_presets=False)      # a command never writes into the user's Blender profile


def run_render(args) -> int:
    """Check everything the user typed, then render and light the frames (batch.main)."""
    kernel_settings(args, DEFAULTS)                       # the overrides alone, before any Blender work
    check_values({option.name: getattr(args, option.name) for option in OPTIONS
                  if "render" in option.surfaces and option.group != "kernel"})
    frames = parse_frames(args.frames)
    shot = _shot(args, frames)
    blend = paths.blend_input(args.blend)
    if args.out.exists() and not args.out.is_dir():
        raise SSDOInputError(f"--out {args.out} is a file; name a folder (it is made if missing)")
    paths.writable_folder(args.out, f"--out {args.out}")
    _require_bpy("the render command")
    _registered()
    from . import batch

    # {setting name: value as typed}, None for "keep the scene's": the names are the properties' own
    overrides = {option.name: _plain(getattr(args, option.name)) for option in OPTIONS if "render" in option.surfaces}
    return batch.main(str(blend.resolve()), str(args.out.resolve()), frames, overrides, verbose=args.verbose,
                      skip_existing=args.skip_existing, shot=shot, stage=args.stage,
                      records=str(args.records.resolve()) if args.records else None)


def _shot(args, frames):
    """The shot's frames (--shot, else --frames), its stage checked against them and --records."""
    shot = parse_frames(args.shot) if args.shot else frames
    if args.shot and not frames and args.stage != "clean":
        raise SSDOInputError("--shot needs --frames: the part of the shot to render")
    if shot and frames and not set(frames) <= set(shot):
        outside = sorted(set(frames) - set(shot))
        raise SSDOInputError(f"--frames {', '.join(map(str, outside[:5]))} not in --shot {args.shot}")
    if args.stage != "all" and not args.records:
        raise SSDOInputError(f"--stage {args.stage} needs --records DIR: where the shot's frames wait between stages")
    if args.records and args.stage == "all":
        raise SSDOInputError("--records is for --stage trace, finish or clean (a farm's steps)")
    if args.records:
        if args.records.exists() and not args.records.is_dir():
            raise SSDOInputError(f"--records {args.records} is a file; name a folder (it is made if missing)")
        paths.writable_folder(args.records, f"--records {args.records}")
    return shot


def _plain(value):
    """A number as typed (cli's INT/FLOAT keep the text for messages) as the plain int or float
    that a Blender property takes; strings, booleans and None as they are."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return value
    return float(value) if isinstance(value, float) else int(value)


def run_camera(args) -> None:
    """`camera SCENE.blend -o camera.json`: checked first, then Blender opens the scene."""
    if args.frame is not None:
        check_frame(int(args.frame), "--frame")
    blend = paths.blend_input(args.blend)
    paths.check_outputs([blend], {"-o": (args.output, (".json",), "the camera (JSON)")})
    _require_bpy(f"reading the camera of {blend}")
    from . import camera_export

    data = camera_export.camera_data(str(blend.resolve()), args.frame, verbose=args.verbose, view=args.view or "")
    Camera.from_dict(data, source=f"camera of {blend}")       # what passes --camera will accept
    paths.write_text_atomically(args.output, "{\n" + ",\n".join(f"  {json.dumps(key)}: {json.dumps(value)}"
                                                           for key, value in data.items()) + "\n}\n")
    print(f"ssdo: wrote {args.output} (scene '{data['scene']}', camera '{data['camera']}'"
          f"{f', view {args.view}' if args.view else ''}, frame {data['frame']}, {data['width']}x{data['height']})",
          file=sys.stderr)


def main(argv=None) -> int:
    """The command's exit code (exits.exit_code); never returns once Blender's module has started
    (it leaves by os._exit: bpy's own exit handlers can hang)."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)

    def work():
        args = parser.parse_args(_attach_negative_values(argv, parser))
        terminate_as_interrupt()     # until batch.py installs its own, which Cycles cannot swallow
        return run_camera(args) if args.command == "camera" else run_render(args)

    code = exit_code(work)
    if "bpy" not in sys.modules:
        return code
    from ..pipeline.console import remove_blender_session_folder

    remove_blender_session_folder()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
