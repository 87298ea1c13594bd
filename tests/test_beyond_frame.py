"""Auto Context's measure (ssdo_addon/estimators/beyond_frame.py): how much of the frame's view leaves it over
surfaces that run on past its border, against scenes whose answer is known."""

import numpy as np
from conftest import FLOOR, plane_scene, wall_scene

from ssdo_addon.estimators.beyond_frame import continuing_share, open_share
from ssdo_addon.lighting.recipe import AUTO_CONTEXT_CONTINUING, AUTO_CONTEXT_VIEW, context_share
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes


def _street():
    """Eye height between two long blocks, looking down the street: facades and the street run
    out of the frame on every side."""
    camera = look_at_camera((0.0, -8.0, 1.7), (0.0, 10.0, 1.7), 160, 120, fov_deg=60.0)
    return camera, render_boxes(camera, [FLOOR, Box((-6, -10, 0), (-2, 40, 8)), Box((2, -10, 0), (6, 40, 8))])


def _box_in_frame(on_floor: bool):
    camera = look_at_camera((4.0, -5.0, 3.0), (0.0, 0.0, 0.5), 160, 120, fov_deg=50.0)
    return camera, render_boxes(camera, [FLOOR] * on_floor + [Box((-0.5, -0.5, 0), (0.5, 0.5, 1))])


def _measure(scene):
    camera, passes = scene
    return (open_share(passes.position, passes.normal, camera, passes.mask),
            continuing_share(passes.position, passes.normal, camera, passes.mask))


def test_under_open_sky_everything_leaves_the_frame_and_nothing_runs_on_past_it():
    """A plane seen from above, the horizon out of the frame: every direction of its sky vanishes
    past the border (perspective and orthographic alike), and nothing occludes any."""
    for orthographic in (False, True):
        opened, continuing = _measure(plane_scene(orthographic=orthographic))
        assert opened == 1.0 and continuing == 0.0, orthographic
    opened, continuing = _measure(_box_in_frame(on_floor=False))
    assert opened == 1.0 and continuing == 0.0         # a box floating whole in the frame


def test_a_floor_in_its_own_plane_covers_little_and_walls_and_streets_much():
    """The floor runs out of the frame, but in its own plane, which covers nothing above its own
    receivers: only the box's sides see it, and the box on it stays under the threshold; a wall
    rising out of the frame top and a street's facades are far over it."""
    _, box = _measure(_box_in_frame(on_floor=True))
    _, wall = _measure(wall_scene())
    street_open, street = _measure(_street())
    assert 0 < box < AUTO_CONTEXT_CONTINUING
    assert wall > 10 * AUTO_CONTEXT_CONTINUING and street > 10 * AUTO_CONTEXT_CONTINUING
    assert street < street_open < 1.0          # the continuation covers part of what leaves the frame


def test_no_geometry_measures_nothing():
    camera, passes = plane_scene()
    assert open_share(passes.position, passes.normal, camera, np.zeros(passes.mask.shape, bool)) == 0.0


def test_auto_context_renders_a_context_view_where_surfaces_run_past_the_border():
    assert context_share(0.0, True, 0.19) == AUTO_CONTEXT_VIEW > 0
    assert context_share(0.0, True, 0.005) == 0.0           # a space the frame holds whole
    assert context_share(0.0, True, None) == 0.0            # not measured (a guard band set)
    assert context_share(0.0, False, 0.19) == 0.0           # Auto Context off: as set
    assert context_share(60.0, True, 0.005) == context_share(60.0, False, None) == 60.0
