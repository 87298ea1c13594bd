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


def context_cells(traced_width: int, traced_height: int, percent: float) -> tuple[int, int]:
    """(cells per side) of a context view `percent` of the traced grid wider on every side."""
    if percent <= 0:
        return 0, 0
    return max(1, round(percent / 100.0 * traced_width)), max(1, round(percent / 100.0 * traced_height))


def apply_context(guard, scene, width: int, height: int, factor: int, cells: tuple[int, int]) -> tuple[int, int]:
    """Set the render up as the context view (recorded in `guard`): the traced grid's camera
    (cells of factor x factor frame pixels, cell i centred on frame pixel factor i) widened by
    `cells` on every side (ssdo_addon.scene.context.widened_camera). Returns its resolution.

    In frame pixels (x right, y down), the frame's window is centred at (W/2, H/2) and its optical
    axis at (W/2 - shift_x S, H/2 + shift_y S), S the side the sensor fits. The context's cells
    span from -b f + 1/2 - f/2 over c f pixels; its lens (orthographic scale) and shift follow
    from its own fitted side S' f and its centre."""
    traced_w, traced_h = -(-width // factor), -(-height // factor)
    cols, rows = traced_w + 2 * cells[0], traced_h + 2 * cells[1]
    render, camera = scene.render, scene.camera.data

    def fitted(w, h):
        fit_x = camera.sensor_fit == "HORIZONTAL" or (camera.sensor_fit == "AUTO" and w >= h)
        return w if fit_x else h

    side, context_side = fitted(width, height), fitted(cols, rows) * factor
    axis_x, axis_y = width / 2 - camera.shift_x * side, height / 2 + camera.shift_y * side
    centre_x = -cells[0] * factor + 0.5 - factor / 2 + cols * factor / 2
    centre_y = -cells[1] * factor + 0.5 - factor / 2 + rows * factor / 2
    guard.set(render, "resolution_percentage", 100)
    guard.set(render, "resolution_x", cols)
    guard.set(render, "resolution_y", rows)
    if camera.type == "ORTHO":
        guard.set(camera, "ortho_scale", camera.ortho_scale * context_side / side)
    else:
        guard.set(camera, "lens", camera.lens * side / context_side)
    guard.set(camera, "shift_x", (centre_x - axis_x) / context_side)
    guard.set(camera, "shift_y", (axis_y - centre_y) / context_side)
    return cols, rows
