"""exr_io: every part read once, the same pixels whichever way it is read; light written within half range."""

import numpy as np
import OpenImageIO as oiio

from ssdo_addon.files import exr_io


def _write(path, names, pixels, window=None):
    height, width = pixels.shape[:2]
    spec = oiio.ImageSpec(width, height, len(names), "float")
    spec.channelnames = tuple(names)
    spec.attribute("compression", "zip")
    if window is not None:                      # a data window inside a larger display window
        spec.x, spec.y, spec.full_width, spec.full_height = window
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(pixels)
    out.close()


def test_wanted_channels_among_many_others_read_in_bands_equal_the_file(tmp_path):
    rng = np.random.default_rng(7)
    names = [f"L.Other{i}.V" for i in range(30)] + ["L.Normal.X", "L.Normal.Y", "L.Normal.Z"] + ["L.Depth.Z"]
    pixels = rng.random((600, 70, len(names)), np.float32)     # 600 rows: bands of 256, 256, 88
    _write(tmp_path / "many.exr", names, pixels)
    exr = exr_io.open_exr(tmp_path / "many.exr")
    try:
        read = exr_io.read_passes(exr, {"normal": names[30:33], "depth": names[33:], "odd": [names[5], names[2]]})
    finally:
        exr.close()
    assert np.array_equal(read["normal"], pixels[..., 30:33])
    assert np.array_equal(read["depth"], pixels[..., 33:])
    assert np.array_equal(read["odd"], pixels[..., [5, 2]])


def test_a_part_of_mostly_wanted_channels_is_read_whole_with_the_same_pixels(tmp_path):
    rng = np.random.default_rng(8)
    names = ["L.Position.X", "L.Position.Y", "L.Position.Z", "L.Spare.V", "L.Normal.X", "L.Normal.Y", "L.Normal.Z"]
    pixels = rng.random((40, 50, len(names)), np.float32)
    _write(tmp_path / "few.exr", names, pixels)
    exr = exr_io.open_exr(tmp_path / "few.exr")
    try:
        read = exr_io.read_passes(exr, {"position": names[:3], "normal": names[4:], "mixed": [names[6], names[0]]})
    finally:
        exr.close()
    assert np.array_equal(read["position"], pixels[..., :3]) and np.array_equal(read["normal"], pixels[..., 4:])
    assert np.array_equal(read["mixed"], pixels[..., [6, 0]])


def test_a_data_window_inside_the_display_window_is_placed_and_the_rest_is_zero(tmp_path):
    pixels = np.full((300, 20, 3), 0.5, np.float32)
    _write(tmp_path / "window.exr", ["L.Normal.X", "L.Normal.Y", "L.Normal.Z"], pixels, window=(5, 7, 40, 320))
    exr = exr_io.open_exr(tmp_path / "window.exr")
    try:
        normal = exr_io.read_passes(exr, {"normal": ["L.Normal.X", "L.Normal.Y", "L.Normal.Z"]})["normal"]
    finally:
        exr.close()
    assert normal.shape == (320, 40, 3)
    assert np.all(normal[7:307, 5:25] == 0.5) and normal.sum() == 0.5 * 300 * 20 * 3


def test_a_tiled_part_with_many_other_channels_is_read_too(tmp_path):
    rng = np.random.default_rng(9)
    names = ["L.Normal.X", "L.Normal.Y", "L.Normal.Z"] + [f"L.Other{i}.V" for i in range(20)] + ["L.Depth.Z"]
    pixels = rng.random((70, 50, len(names)), np.float32)
    spec = oiio.ImageSpec(50, 70, len(names), "float")
    spec.channelnames = tuple(names)
    spec.tile_width = spec.tile_height = 32
    out = oiio.ImageOutput.create(str(tmp_path / "tiled.exr"))
    assert out.open(str(tmp_path / "tiled.exr"), spec) and out.write_image(pixels)
    out.close()
    exr = exr_io.open_exr(tmp_path / "tiled.exr")
    try:
        read = exr_io.read_passes(exr, {"normal": names[:3], "depth": names[-1:]})
    finally:
        exr.close()
    assert np.array_equal(read["normal"], pixels[..., :3]) and np.array_equal(read["depth"], pixels[..., -1:])


def _read_all(path):
    image = oiio.ImageInput.open(str(path))
    try:
        names = image.spec().channelnames
        return names, image.read_image(0, 0, 0, len(names), "float")
    finally:
        image.close()


def test_light_beyond_the_largest_half_is_stored_as_that_value_never_as_inf(tmp_path):
    """A sun disc or an emitter seen directly can pass 65504: SSDO's half layers hold 65504 there,
    in a file of half layers alone and beside float32 passes, while the passes keep their value."""
    light = np.float32([1e5, -1e6, 0.3, 65504.0, 7e4])[:, None, None] * np.ones((5, 3, 4), np.float32)
    expected = np.clip(light, -65504, 65504).astype(np.float16).astype(np.float32)
    for name, layers in (("light.exr", {"SSDO Combined": light}),
                         ("mixed.exr", {"Position": light[..., :3], "SSDO Combined": light})):
        exr_io.write_layers(tmp_path / name, layers, letters={"Position": "XYZ"})
        names, pixels = _read_all(tmp_path / name)
        combined = pixels[..., [names.index(f"ViewLayer.SSDO Combined.{c}") for c in "RGBA"]]
        assert np.isfinite(pixels).all()
        assert np.array_equal(combined, expected)
        if "Position" in layers:
            position = pixels[..., [names.index(f"ViewLayer.Position.{c}") for c in "XYZ"]]
            assert np.array_equal(position, light[..., :3])
