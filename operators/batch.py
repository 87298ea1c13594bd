"""`python -m ssdo_addon render SCENE.blend --out DIR`: the pipeline over frames, headless.

Runs with PyPI bpy (or any Blender Python); the add-on is registered from this source tree.
Each frame gets DIR/<scene>_<frame>.exr (passes, SSDO layers, camera) and a PNG of the lit image.
"""

import os

import bpy

from ..ssdo_addon import SSDOInputError, exr_io
from ..ssdo_addon.passes import lit_image
from .pipeline import SSDORun



def parse_frames(text: str, current: int) -> list[int]:
    """'1-10', '5', '1,3,7-9' -> frame numbers; None or '' -> the current frame."""
    if not text:
        return [current]
    frames = []
    try:
        for part in text.split(","):
            if "-" in part.strip()[1:]:
                first, last = part.split("-", 1) if not part.startswith("-") else part[1:].split("-", 1)
                frames.extend(range(int(first), int(last) + 1))
            else:
                frames.append(int(part))
    except ValueError:
        raise SSDOInputError(f"--frames must look like 1-10 or 1,3,5-7, got {text!r}") from None
    if not frames:
        raise SSDOInputError(f"--frames {text!r} names no frame")
    return frames


def render_frames(blend_path, out_dir, frames_text=None, overrides=None, register=None, log=print) -> list[str]:
    if not os.path.isfile(blend_path):
        raise SSDOInputError(f"scene file {blend_path} does not exist")
    bpy.ops.wm.open_mainfile(filepath=str(blend_path))
    if not hasattr(bpy.types.Scene, "ssdo") and register is not None:
        register()
    scene = bpy.context.scene
    for name, value in (overrides or {}).items():
        if value is not None:
            setattr(scene.ssdo, name, value)
    scene.ssdo.kernel_settings()  # validate once, before any render
    os.makedirs(out_dir, exist_ok=True)
    written = []
    safe_name = bpy.path.clean_name(scene.name)
    for frame in parse_frames(frames_text, scene.frame_current):
        scene.frame_set(frame)
        path = os.path.join(out_dir, f"{safe_name}_{frame:04d}.exr")
        run = SSDORun(scene, bpy.context.view_layer, output_path=path,
                      report=lambda level, message: log(f"ssdo: frame {frame}: {message}"))
        result = run.run()
        passes = run.passes
        preview = os.path.splitext(path)[0] + ".png"
        exr_io.write_preview(preview, lit_image(passes, result))
        log(f"ssdo: frame {frame}: wrote {path} and {os.path.basename(preview)} ({run.summary()})")
        written.append(path)
    return written
