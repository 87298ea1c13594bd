"""A lit frame cut to what the render shows: the guard band's border off an overscanned render,
and the window of a render cropped to its border. The passes, the layers and the finished
frame's source are cut alike, so that they stay pixel for pixel in line."""

from __future__ import annotations

from dataclasses import replace

RESULT_LAYERS = ("direct", "indirect", "ao", "lit")
PASS_FIELDS = ("position", "normal", "mask", "diffuse_color", "radiance", "diffuse_direct", "emission", "depth",
               "combined", "diffuse_indirect", "vector", "world_direct", "glossy_color")
FRAME_FIELDS = ("image", "diffuse_color", "diffuse_indirect", "world_light")


def crop(array, border):
    """The frame inside an overscanned (H, W, ...) array; border: (columns, rows) on each side."""
    border_x, border_y = border
    if not (border_x or border_y):
        return array
    return array[border_y:array.shape[0] - border_y, border_x:array.shape[1] - border_x]


def _cut(record, names, cut):
    """`record` (a dataclass) with the arrays `names` (those it holds) cut the same way."""
    return replace(record, **{name: cut(getattr(record, name)) for name in names if getattr(record, name) is not None})


def cropped_result(result, border):
    if not any(border):
        return result
    return _cut(result, RESULT_LAYERS, lambda array: crop(array, border))


def cropped_passes(passes, border):
    if not any(border):
        return passes
    return _cut(passes, PASS_FIELDS, lambda array: crop(array, border))


def windowed(passes, result, frame, camera, window):
    """The passes, layers, frame source and camera of a window of the frame (left, top, width,
    height, rows from the top): what a render cropped to its border shows."""
    left, top, width, height = window
    cut = lambda array: array[top:top + height, left:left + width]
    return (_cut(passes, PASS_FIELDS, cut), _cut(result, RESULT_LAYERS, cut),
            _cut(frame, FRAME_FIELDS, cut) if frame is not None else None, camera.window(*window).as_stored())
