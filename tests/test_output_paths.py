"""Output paths numbered for each frame (paths.numbered_exr): '#' as Blender writes it, in the file name only."""

import pytest

from ssdo_addon.files.paths import numbered_exr


@pytest.mark.parametrize("path, number_always, expected", [
    ("/r/shot.exr", True, "/r/shot0007.exr"),               # an animation's frames: four digits appended
    ("/r/shot.exr", False, "/r/shot.exr"),                  # one frame, no '#': the name as given
    ("/r/shot_##.exr", False, "/r/shot_07.exr"),
    ("/r/shot_#.exr", True, "/r/shot_7.exr"),
    ("/r/a##_b###.exr", True, "/r/a##_b007.exr"),           # the last run of '#' only
    ("/r/take#1/shot.exr", True, "/r/take#1/shot0007.exr"),  # a folder's '#' is part of its name
    ("/r/take#1/shot##", False, "/r/take#1/shot07.exr"),
    ("/r/shot.png", True, "/r/shot0007.exr"),               # another image format's extension is replaced
    ("/r/shot.PNG", False, "/r/shot.exr"),
    ("/r/shot.v2", False, "/r/shot.v2.exr"),                # not an image extension: kept, .exr appended
    ("/r/", True, "/r/ssdo_0007.exr"),                      # a folder
    ("C:\\r\\", True, "C:\\r\\ssdo_0007.exr"),              # a folder in Windows' spelling, on any system
    ("C:\\r\\take#1\\shot##", True, "C:\\r\\take#1\\shot07.exr"),
])
def test_frames_are_numbered_in_the_file_name_as_blender_does(path, number_always, expected):
    assert numbered_exr(path, 7, number_always) == expected


def test_a_frame_number_is_written_as_blender_writes_it_whole_and_signed():
    """Blender's %.*d: the hashes count digits, a sign comes before them (RenderSettings.frame_path
    gives f-0005 and shot_-05 on 4.5 and 5.3)."""
    assert numbered_exr("/r/f##.exr", 12345) == "/r/f12345.exr"
    assert numbered_exr("/r/f####.exr", -5) == "/r/f-0005.exr"
    assert numbered_exr("/r/shot_##.exr", -5) == "/r/shot_-05.exr"


@pytest.mark.parametrize("path, expected", [
    ("/r/", "/r/ssdo_0007_L.exr"),                          # after the number, as Blender names a view's file
    ("/r/shot.exr", "/r/shot0007_L.exr"),
    ("/r/shot_##_v2.png", "/r/shot_07_v2_L.exr"),           # after the whole name, before the extension
])
def test_a_view_or_layer_suffix_goes_after_the_frame_number(path, expected):
    assert numbered_exr(path, 7, True, "_L") == expected
