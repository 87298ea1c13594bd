"""`python -m ssdo_blender camera SCENE.blend -o camera.json [--frame N] [--view NAME]` and `passes --camera SCENE.blend`:
the render camera of a .blend as the JSON that `passes --camera` reads (camera.Camera.from_dict).

Blender's own multilayer EXRs carry no worldToCamera/worldToNDC, so `passes` cannot light them
alone; the scene they were rendered from knows the camera. The .blend is opened, never saved.
"""

import contextlib
import sys

import bpy

from ssdo_addon.files import exr_io

from ..pipeline import scene_inputs


def camera_data(blend_path, frame=None, verbose=False, view: str = "") -> dict:
    """The active camera of the .blend's scene at `frame` (None: the scene's current frame), as
    Camera.to_dict() (at the precision EXRs store it) plus where it came from. Blender's own lines
    (`Read blend: ...`) are kept off the terminal unless `verbose`. view: one view of a Stereo 3D
    or Multi-View scene (its eye's camera, as Apply on Render lights it); "" the camera's own."""
    sys.stdout.flush()
    with contextlib.nullcontext() if verbose else exr_io.silenced(1):
        bpy.ops.wm.open_mainfile(filepath=str(blend_path), load_ui=False)
    scene = bpy.context.scene
    if frame is not None:
        scene.frame_set(frame)
    # the camera of the image the scene renders: a border cropped to itself renders its window alone
    camera = scene_inputs.rendered_camera(scene, bpy.context.evaluated_depsgraph_get(), view)
    data = camera.to_dict()
    seen_by = scene_inputs.view_camera_object(scene, scene.camera, view)     # Multi-View: Camera_R for right
    data.update(type=seen_by.data.type, scene=scene.name, camera=seen_by.name, frame=scene.frame_current)
    return data
