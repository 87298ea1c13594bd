"""Guard band: render the passes with a border around the frame, so occluders and senders just
off-screen count, then crop the layers back to the frame.

The border keeps the frame's aspect exactly where the resolution allows (border_x / W = border_y / H),
and the camera is widened to match: the lens (or orthographic scale) and the shift are scaled so
that the original frame lands exactly inside the bigger image. The camera used by the kernel is
read back from Blender after the change, so it always matches what was rendered.
"""

import math


def border_pixels(width: int, height: int, percent: float) -> tuple[int, int]:
    """(border_x, border_y) per side, about `percent` of the frame, in the frame's exact ratio."""
    if percent <= 0:
        return 0, 0
    unit = math.gcd(width, height)
    steps = round(percent / 100.0 * unit)
    if steps >= 1:
        return steps * (width // unit), steps * (height // unit)
    return max(1, round(percent / 100.0 * width)), max(1, round(percent / 100.0 * height))


def apply(guard, scene, width: int, height: int, percent: float) -> tuple[int, int]:
    """Widen the render by the border (recorded in `guard`); returns the border in pixels."""
    border_x, border_y = border_pixels(width, height, percent)
    if not (border_x or border_y):
        return 0, 0
    render, camera = scene.render, scene.camera.data
    # Blender fits the sensor to the larger side (AUTO) or to the chosen one.
    fit_x = camera.sensor_fit == "HORIZONTAL" or (camera.sensor_fit == "AUTO" and
                                                  width * render.pixel_aspect_x >= height * render.pixel_aspect_y)
    grow = (width + 2 * border_x) / width if fit_x else (height + 2 * border_y) / height
    guard.set(render, "resolution_percentage", 100)
    guard.set(render, "resolution_x", width + 2 * border_x)
    guard.set(render, "resolution_y", height + 2 * border_y)
    if camera.type == "ORTHO":
        guard.set(camera, "ortho_scale", camera.ortho_scale * grow)
    else:
        guard.set(camera, "lens", camera.lens / grow)
    guard.set(camera, "shift_x", camera.shift_x / grow)
    guard.set(camera, "shift_y", camera.shift_y / grow)
    return border_x, border_y


def crop(array, border):
    """The frame inside an overscanned (H, W, ...) array."""
    border_x, border_y = border
    if not (border_x or border_y):
        return array
    return array[border_y:array.shape[0] - border_y, border_x:array.shape[1] - border_x]
