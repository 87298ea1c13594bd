"""Stereo 3D eyes as Blender places them: the pivot eye is the camera, the other moves along the
camera's x axis, and both frames meet at the convergence distance (off-axis by a lens shift,
toe-in by turning)."""

import numpy as np
import pytest

from ssdo_addon.scene.stereo import StereoRig, eye_model_matrix, eye_shift_x, ndc_per_shift, shifted_projection

LENS, SENSOR, WIDTH, HEIGHT = 50.0, 36.0, 64, 48
# a perspective projection with the sensor fitting the width (Blender's, near 0.1, far 100)
PROJECTION = np.array([[2 * LENS / SENSOR, 0, 0, 0], [0, 2 * LENS / SENSOR * WIDTH / HEIGHT, 0, 0],
                       [0, 0, -100.1 / 99.9, -20 / 99.9], [0, 0, -1, 0]])
# the camera: somewhere and turned; SCALED also scaled 2x (Blender moves the eye in world units)
MODEL = np.array([[0, -1, 0, 3.0], [1, 0, 0, -1.0], [0, 0, 1, 0.5], [0, 0, 0, 1]])
SCALED = MODEL @ np.diag([2.0, 2.0, 2.0, 1.0])


def ndc_x(model, projection, point_camera):
    world = MODEL @ np.append(point_camera, 1.0)
    clip = projection @ np.linalg.inv(model) @ world
    return clip[0] / clip[3]


@pytest.mark.parametrize("mode", ["OFFAXIS", "PARALLEL", "TOE"])
def test_the_pivot_eye_is_the_camera_itself(mode):
    rig = StereoRig(0.065, 1.95, mode, "LEFT")
    assert np.array_equal(eye_model_matrix(rig, MODEL, left=True), MODEL)
    assert eye_shift_x(rig, 0.1, LENS, SENSOR, left=True) == 0.1


@pytest.mark.parametrize("mode", ["OFFAXIS", "PARALLEL"])
def test_the_other_eye_moves_the_interocular_distance_along_the_cameras_x(mode):
    right = eye_model_matrix(StereoRig(0.065, 1.95, mode, "LEFT"), SCALED, left=False)
    assert np.allclose(right[:3, :3], SCALED[:3, :3])                         # not turned, scale kept
    assert np.allclose(right[:3, 3], MODEL[:3, 3] + 0.065 * MODEL[:3, 0])     # 0.065 world units along x


@pytest.mark.parametrize("pivot", ["LEFT", "RIGHT", "CENTER"])
def test_off_axis_frames_meet_at_the_convergence_distance(pivot):
    rig = StereoRig(0.3, 2.5, "OFFAXIS", pivot)
    per_shift = ndc_per_shift("AUTO", WIDTH, HEIGHT)
    for left in (True, False):
        shift = eye_shift_x(rig, 0.0, LENS, SENSOR, left)
        projection = shifted_projection(PROJECTION, shift, per_shift)
        x = ndc_x(eye_model_matrix(rig, MODEL, left), projection, np.array([0.0, 0.0, -2.5]))
        assert abs(x) < 1e-9, (left, x)


def test_toe_in_eyes_look_at_the_convergence_point():
    rig = StereoRig(0.3, 2.5, "TOE", "CENTER")
    for left in (True, False):
        x = ndc_x(eye_model_matrix(rig, MODEL, left), PROJECTION, np.array([0.0, 0.0, -2.5]))
        assert abs(x) < 1e-9, (left, x)


def test_a_shift_moves_the_image_by_its_share_of_the_fitted_dimension():
    assert ndc_per_shift("AUTO", 64, 48) == 2.0
    assert ndc_per_shift("AUTO", 48, 64) == pytest.approx(2.0 * 64 / 48)    # portrait: the height fits
    assert ndc_per_shift("VERTICAL", 64, 48) == pytest.approx(1.5)
    moved = shifted_projection(PROJECTION, 0.25, 2.0)
    assert ndc_x(MODEL, moved, np.array([0, 0, -3.0])) == pytest.approx(-0.5)   # the view plane went right
