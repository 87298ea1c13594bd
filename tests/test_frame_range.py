"""`render --frames` against the scene's frame range (frame_range.check_in_scene; batch.py calls it once the
scene is open, before the first frame renders)."""

import pytest

from ssdo_addon.config.frame_range import check_in_scene, describe
from ssdo_addon.config.settings import parse_frames
from ssdo_addon.errors import SSDOInputError


def test_a_million_frames_of_a_250_frame_scene_are_refused_before_any_render():
    with pytest.raises(SSDOInputError, match=r"999750 of them outside scene 'Shot' \(frames 1-250\).*"
                                             r"--frames 1-250"):
        check_in_scene(parse_frames("1-1000000"), 1, 250, "Shot", warn=pytest.fail)


def test_a_few_frames_past_the_end_are_rendered_with_one_warning():
    said = []
    check_in_scene(parse_frames("240-260"), 1, 250, "Shot", warn=said.append)
    assert said == ["ssdo: warning: 10 of the frames asked for lie outside scene 'Shot' (frames 1-250): "
                    "251-260; rendering them as asked"]


def test_frames_inside_the_scene_or_none_say_nothing():
    check_in_scene(parse_frames("1-250:5"), 1, 250, "Shot", warn=pytest.fail)
    check_in_scene(None, 1, 250, "Shot", warn=pytest.fail)


def test_a_short_scene_is_not_refused_a_short_hold():
    said = []
    check_in_scene(parse_frames("1-20"), 1, 1, "Still", warn=said.append)
    assert len(said) == 1 and "19 of the frames" in said[0]
    with pytest.raises(SSDOInputError):
        check_in_scene(parse_frames("1-101"), 1, 1, "Still", warn=pytest.fail)


def test_describe_collapses_runs():
    assert describe([9, 1, 2, 3, 7, 10, 11]) == "1-3, 7, 9-11"
