"""A window of the frame (a render border cropped to itself): its camera puts every point on the
pixel it covers in the whole frame, moved by the window's corner; the window's edges are
Blender's."""

import numpy as np
import pytest

from ssdo_addon import SSDOSettings, compute_ssdo
from ssdo_addon.errors import SSDOInputError
from ssdo_addon.scene.camera import border_window
from ssdo_addon.scene.context import widened_camera
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes

SCENE = [Box((-50, -50, -1), (50, 50, 0), (0.6, 0.6, 0.6)), Box((-0.5, -0.5, 0), (0.5, 0.5, 1.0), (0.9, 0.3, 0.2))]


def _pixel(camera, point):
    rows, _ = camera.relative_transforms()
    q = rows @ np.append(np.asarray(point, np.float64) - camera.origin_world, 1.0)
    return q[0] / q[2], q[1] / q[2]


@pytest.mark.parametrize("ortho", [False, True])
def test_a_window_moves_every_point_by_its_corner(ortho):
    camera = look_at_camera((2, -6, 3), (0, 0, 0.5), 64, 48, fov_deg=50, orthographic_scale=6.0 if ortho else None)
    window = camera.window(10, 7, 30, 20)
    assert (window.width, window.height) == (30, 20)
    for point in ((0, 0, 0.5), (0.4, -0.3, 1.0), (-1.0, 0.7, 0.0)):
        col, row = _pixel(camera, point)
        col_w, row_w = _pixel(window, point)
        assert col_w == pytest.approx(col - 10, abs=1e-9) and row_w == pytest.approx(row - 7, abs=1e-9)
    wide = widened_camera(camera, 6, 5)          # a window is the inverse of widening
    assert np.allclose(wide.window(6, 5, 64, 48).world_to_ndc, camera.world_to_ndc)


def test_a_window_is_lit_as_the_same_pixels_of_the_whole_frame_see_it():
    """Rendered through the window's camera, the passes are the whole frame's pixels of that
    window: the same positions, so the lighting runs (and what the frame's other pixels would
    add is what differs)."""
    camera = look_at_camera((2, -6, 3), (0, 0, 0.5), 64, 48, fov_deg=50)
    whole = render_boxes(camera, SCENE)
    window = camera.window(16, 12, 32, 24)
    part = render_boxes(window, SCENE)
    assert np.allclose(part.position[part.mask], whole.position[12:36, 16:48][part.mask], atol=1e-4)
    lit = compute_ssdo(part.position, part.normal, window, radiance=part.radiance, mask=part.mask,
                       settings=SSDOSettings(threads=1))
    assert lit.indirect.shape == (24, 32, 3) and np.isfinite(lit.indirect).all() and lit.indirect.max() > 0


def test_border_window_truncates_as_blender_does():
    # 0.25..0.8 of 48 columns: 12..38 (38.4 truncated); 0.2..0.7 of 36 rows from the bottom: 7..25,
    # so from the top row 36 - 25 = 11, 18 rows
    assert border_window((0.25, 0.8, 0.2, 0.7), 48, 36) == (12, 11, 26, 18)
    assert border_window((0.0, 1.0, 0.0, 1.0), 1920, 1080) == (0, 0, 1920, 1080)
    assert border_window((0.5, 0.5, 0.2, 0.7), 48, 36) is None            # no pixel inside


def test_a_window_outside_the_frame_is_refused():
    camera = look_at_camera((2, -6, 3), (0, 0, 0.5), 64, 48, fov_deg=50)
    with pytest.raises(SSDOInputError, match="not inside"):
        camera.window(40, 0, 30, 20)
