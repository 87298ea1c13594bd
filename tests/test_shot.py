"""A shot's frames lit with what its other frames see (ssdo_addon/shot), without Blender: analytic
boxes ray-cast through moving cameras, lit as the add-on lights them (frame_path.light_frame)."""

import math
import pickle
from dataclasses import replace

import numpy as np
import pytest

from ssdo_addon import SSDOInputError, SSDOSettings
from ssdo_addon.files.passes import RenderPasses
from ssdo_addon.lighting.frame_path import light_frame
from ssdo_addon.lighting.recipe import NORMAL_RENDER
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes
from ssdo_addon.shot.blend import blended_light
from ssdo_addon.shot.motion import moving_mask
from ssdo_addon.shot.records import ShotRecord, has_record, load_record, save_record
from ssdo_addon.shot.shot_path import finished_in_shot, window_of
from ssdo_addon.shot.surfaces import SurfaceView, landing

WIDTH, HEIGHT, FRAMES = 96, 54, 6
ROOM = [Box((-6, -6, -1), (6, 6, 0), (0.5, 0.5, 0.5)), Box((-6, 2, 0), (6, 2.5, 3), (0.5, 0.5, 0.5)),
        Box((-6.5, -6, 0), (-6, 2, 3), (0.8, 0.1, 0.1))]
SETTINGS = SSDOSettings(diffuse_bounces=1)


def crate(frame):
    """A crate that slides diagonally over the floor, 0.3 units a frame."""
    x, y = -1.0 + 0.3 * frame, 0.2 - 0.15 * frame
    return Box((x - 0.5, y - 0.5, 0), (x + 0.5, y + 0.5, 1.0), (0.2, 0.6, 0.2))


def pan_camera(frame):
    t = frame / (FRAMES - 1)
    return look_at_camera((2.0 + 1.5 * t, -5.0, 2.0), (-2.0 + 2.5 * t, 0.5, 0.8), WIDTH, HEIGHT, fov_deg=60.0)


def lit_shot(boxes_of=lambda frame: ROOM, radiance_scale=lambda frame: 1.0):
    records = []
    for frame in range(FRAMES):
        camera = pan_camera(frame)
        surfaces = render_boxes(camera, boxes_of(frame))
        passes = surfaces.as_render_passes()
        passes = replace(passes, radiance=passes.radiance * np.float32(radiance_scale(frame)))
        records.append((ShotRecord(frame, light_frame(passes, camera, SETTINGS, NORMAL_RENDER)), surfaces))
    return records


def in_shot(records, index, window=3):
    frames = list(range(len(records)))
    return finished_in_shot(records[index][0], ((o, records[f][0]) for o, f in window_of(frames, index, window)))


def shared_change(lit_a, lit_b):
    """Mean relative change of SSDO Indirect on the points both frames see."""
    land = landing(SurfaceView.of(lit_a), SurfaceView.of(lit_b))
    mine = lit_a.lighting.indirect[land.seen]
    theirs = lit_b.lighting.indirect[land.rows[land.seen], land.cols[land.seen]]
    return float(np.abs(theirs - mine).mean() / mine.mean())


def test_a_window_lists_its_nearest_frames_first_and_stops_at_the_shot_ends():
    assert window_of([10, 20, 30, 40], 1, 2) == [(-1, 10), (1, 30), (2, 40)]
    assert window_of([10, 20, 30, 40], 0, 0) == []


def test_a_static_shot_holds_its_light_still_as_the_camera_moves():
    records = lit_shot()
    alone = [record.lit for record, _ in records]
    shot = [in_shot(records, i) for i in range(FRAMES)]
    before = np.mean([shared_change(a, b) for a, b in zip(alone, alone[1:])])
    after = np.mean([shared_change(a, b) for a, b in zip(shot, shot[1:])])
    # the same wall's light changes at least 3x less from frame to frame (measured 0.060 -> 0.013)
    assert after < before / 3, (before, after)
    assert all(np.isfinite(lit.lighting.combined).all() for lit in shot)
    assert "blended with 3 other frame(s)" in shot[0].notes[-1]


def test_a_moving_object_keeps_its_own_frames_light():
    records = lit_shot(boxes_of=lambda frame: ROOM + [crate(frame)])
    for record, surfaces in records:        # as the Vector pass states it (test_motion_* below)
        record.moving = surfaces.object_id == len(ROOM)
    index = 2
    finished, alone = in_shot(records, index), records[index][0].lit
    on_crate = records[index][1].object_id == len(ROOM)
    assert on_crate.sum() > 100
    # no other frame sees the crate's points where they are now: its light is exactly its own frame's
    np.testing.assert_array_equal(finished.lighting.indirect[on_crate], alone.lighting.indirect[on_crate])
    # while the room around it took its neighbours' light
    room = records[index][1].mask & ~on_crate
    assert np.abs(finished.lighting.indirect[room] - alone.lighting.indirect[room]).mean() > 1e-3


def test_frames_lit_differently_are_left_out():
    # a lamp animated: every sender brighter by a fifth from frame 3 on
    records = lit_shot(radiance_scale=lambda frame: 1.0 if frame < 3 else 1.2)
    finished = in_shot(records, 2)
    note = finished.notes[-1]
    assert "+1 (lit differently)" in note and "+2 (lit differently)" in note and "+3 (lit differently)" in note
    assert "blended with 2 other frame(s)" in note            # -1 and -2, lit as frame 2 is
    centre = SurfaceView.of(records[2][0].lit)
    later_only = blended_light(centre, [(1, SurfaceView.of(records[3][0].lit))])
    np.testing.assert_array_equal(later_only.indirect, records[2][0].lit.lighting.indirect)


def test_another_world_light_is_left_out():
    records = lit_shot()
    centre = SurfaceView.of(records[2][0].lit, environment=None)
    other = replace(SurfaceView.of(records[3][0].lit), lights_key="another sky")
    blended = blended_light(centre, [(1, other)])
    assert blended.left_out == {1: "another world light"}
    np.testing.assert_array_equal(blended.direct, centre.direct)


def test_records_are_refused_from_another_job(tmp_path):
    record = lit_shot()[0][0]
    save_record(str(tmp_path), record, key="job a")
    assert has_record(str(tmp_path), 0, "job a") and not has_record(str(tmp_path), 0, "job b")
    loaded = load_record(str(tmp_path), 0, "job a")
    np.testing.assert_array_equal(loaded.lit.lighting.indirect, record.lit.lighting.indirect)
    with pytest.raises(SSDOInputError, match="another job or build"):
        load_record(str(tmp_path), 0, "job b")
    with pytest.raises(SSDOInputError, match="has not run"):
        load_record(str(tmp_path), 7, "job a")
    assert [p.name for p in tmp_path.iterdir()] == ["frame_000000.ssdo-shot"]      # nothing staged left


def test_a_frame_in_a_shot_depends_on_its_window_alone_whatever_was_loaded_before():
    records = lit_shot()
    first = in_shot(records, 3)
    in_shot(records, 0), in_shot(records, 5)
    again = in_shot([(pickle.loads(pickle.dumps(r)), s) for r, s in records], 3)
    for name in ("direct", "indirect", "lit", "combined"):
        np.testing.assert_array_equal(getattr(first.lighting, name), getattr(again.lighting, name))


def test_huge_coordinates_and_an_orthographic_camera_stay_finite():
    far = [Box(tuple(v + 2.5e4 for v in b.lo), tuple(v + 2.5e4 for v in b.hi), b.color) for b in ROOM]
    views = []
    for frame in range(2):
        camera = look_at_camera((2.5e4 + 2.0 + 0.1 * frame, 2.5e4 - 5.0, 2.5e4 + 2.0), (2.5e4 - 2.0, 2.5e4 + 0.5,
                                2.5e4 + 0.8), WIDTH, HEIGHT, fov_deg=60.0, orthographic_scale=12.0)
        views.append(SurfaceView.of(light_frame(render_boxes(camera, far).as_render_passes(), camera, SETTINGS,
                                                NORMAL_RENDER)))
    blended = blended_light(views[0], [(1, views[1])])
    assert np.isfinite(blended.indirect).all() and blended.shared[1] > 0.5


def test_motion_a_surface_that_moves_on_its_own_is_told_from_the_cameras_motion():
    camera, before, after = pan_camera(2), pan_camera(1), pan_camera(3)
    surfaces = render_boxes(camera, ROOM + [crate(2)])
    passes = surfaces.as_render_passes()
    on_crate = surfaces.object_id == len(ROOM)
    step = np.array([0.3, -0.15, 0.0], np.float32)          # the crate's own motion per frame
    earlier = np.where(on_crate[..., None], passes.position - step, passes.position)
    later = np.where(on_crate[..., None], passes.position + step, passes.position)
    vector = np.concatenate([_vector_pass(earlier, passes.mask, before), -_vector_pass(later, passes.mask, after)], -1)
    moving = moving_mask(replace(passes, vector=np.nan_to_num(vector)), camera, before, after)
    # the crate's own motion is a few pixels a frame here: every crate pixel moving, no room pixel
    assert np.array_equal(moving, on_crate)
    assert moving_mask(passes, camera, before, after) is None           # no Vector pass: nothing stated


def _vector_pass(points_then, mask, camera_then):
    """Blender's Vector pass towards another frame: where `camera_then` sees each pixel's point
    (as it is then), less the pixel's own centre, in pixels with y up."""
    rows, cols = np.indices(mask.shape)
    pixel_rows, _ = camera_then.relative_transforms()
    q = (points_then.astype(np.float64) - camera_then.origin_world) @ pixel_rows[:, :3].T + pixel_rows[:, 3]
    col, row = q[..., 0] / q[..., 2], q[..., 1] / q[..., 2]
    return np.where(mask[..., None], np.stack([col - (cols + 0.5), (rows + 0.5) - row], -1), np.nan)


def test_what_moves_keeps_its_surroundings_apart_by_its_own_size():
    from ssdo_addon.shot.motion import with_surroundings

    moving = np.zeros((100, 200), bool)
    moving[40:44, 50:54] = True                      # 16 pixels: grown by 4 on every side
    grown = with_surroundings(moving)
    assert grown[36:48, 46:58].all() and grown.sum() == 12 * 12
    assert with_surroundings(np.zeros((4, 4), bool)).sum() == 0 and with_surroundings(None) is None
