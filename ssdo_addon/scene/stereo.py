"""Stereo 3D: where each eye of a stereo camera sits and how its frame is shifted.

Blender renders one view per eye from one camera (its Stereo settings): the eye is the camera
moved along its own x axis (and turned in, for toe-in), and with off-axis convergence its lens is
shifted so that both frames meet at the convergence distance. Each eye's passes must be lit with
the camera that rendered them, so these follow Blender's `camera_stereo3d_model_matrix` and
`camera_stereo3d_shift_x` (blenkernel camera.cc) step by step.

Matrices are column-vector 4x4 (mathutils' [row][column]), as in camera.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StereoRig:
    """A camera's Stereo 3D settings, as Blender names them (Camera.stereo)."""

    interocular_distance: float
    convergence_distance: float
    convergence_mode: str = "OFFAXIS"   # OFFAXIS, PARALLEL or TOE
    pivot: str = "LEFT"                 # LEFT, RIGHT or CENTER: the eye that is the camera itself

    def is_pivot(self, left: bool) -> bool:
        """The pivot eye sees through the camera unchanged."""
        return self.pivot == ("LEFT" if left else "RIGHT")

    def _share(self, left: bool) -> float:
        """How much of the interocular distance this eye moves, signed: + left, - right."""
        share = 0.5 if self.pivot == "CENTER" else 1.0
        return share if left else -share


def _turn_y(angle: float) -> np.ndarray:
    """Rotation about the camera's y axis (Blender's toe-in matrix)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, -s, 0], [0, 1, 0, 0], [s, 0, c, 0], [0, 0, 0, 1]], np.float64)


def _moved_x(distance: float) -> np.ndarray:
    matrix = np.eye(4)
    matrix[0, 3] = distance
    return matrix


def eye_model_matrix(rig: StereoRig, model, left: bool) -> np.ndarray:
    """The camera-to-world matrix of one eye, given the camera's own (`model`, scale kept)."""
    model = np.asarray(model, np.float64)
    if rig.is_pivot(left):
        return model
    size = np.linalg.norm(model[:3, :3], axis=0)
    unscaled = model.copy()
    unscaled[:3, :3] /= size
    scale = np.diag([*size, 1.0])
    share = rig._share(left)
    if rig.convergence_mode != "TOE":          # off-axis and parallel: moved, not turned
        return unscaled @ _moved_x(-rig.interocular_distance * share) @ scale
    angle = math.atan(rig.interocular_distance * 0.5 / rig.convergence_distance)
    if rig.pivot == "CENTER":                  # each eye half the distance out, turned in by angle
        toe_in = _turn_y(angle if left else -angle)
        toe_in[0, 3] = -rig.interocular_distance * share
        return unscaled @ toe_in @ scale
    turn = _turn_y(angle * share)              # the other eye: turned, moved along that, turned
    return unscaled @ turn @ _moved_x(-rig.interocular_distance * share) @ turn @ scale


def eye_shift_x(rig: StereoRig, shift_x: float, lens: float, sensor_x: float, left: bool) -> float:
    """The lens shift one eye renders with: off-axis eyes are shifted so that their frames meet
    at the convergence distance (Blender divides by the sensor width whatever the sensor fit)."""
    if rig.convergence_mode != "OFFAXIS" or rig.is_pivot(left):
        return shift_x
    return shift_x + rig.interocular_distance / sensor_x * lens / rig.convergence_distance * rig._share(left)


def ndc_per_shift(sensor_fit: str, width: int, height: int, aspect_x: float = 1.0, aspect_y: float = 1.0) -> float:
    """How far the image moves in NDC x per unit of lens shift: a shift is in units of the
    dimension the sensor fits (the width, or the height x pixel aspect), NDC spans 2 widths."""
    fit = sensor_fit
    if fit == "AUTO":
        fit = "HORIZONTAL" if aspect_x * width >= aspect_y * height else "VERTICAL"
    fitted = width if fit == "HORIZONTAL" else aspect_y / aspect_x * height
    return 2.0 * fitted / width


def shifted_projection(projection, shift_delta: float, ndc_per_unit_shift: float) -> np.ndarray:
    """`projection` with its lens shifted `shift_delta` more along x: the view plane moves by
    that much, so x/w moves by the opposite (row 0 minus the offset times the w row)."""
    projection = np.array(projection, np.float64)
    projection[0] -= shift_delta * ndc_per_unit_shift * projection[3]
    return projection
