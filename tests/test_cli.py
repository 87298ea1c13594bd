"""The command line on EXRs laid out as Blender 4.x and 5.x write them."""

import json
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from conftest import wall_scene

from ssdo_addon import Camera, SSDOSettings
from ssdo_addon.commands.cli import main
from ssdo_addon.errors import SSDOInputError
from ssdo_addon.files import exr_io, preview

LETTERS = {"Position": "XYZ", "Normal": "XYZ", "Depth": "Z"}


@pytest.fixture(scope="module")
def passes():
    camera, scene = wall_scene(48, 36, wall_color=(0.8, 0.2, 0.1))
    albedo = np.where(scene.mask[..., None], np.float32([0.8, 0.3, 0.2]), 0).astype(np.float32)
    direct = np.where(scene.mask[..., None], np.float32(1.0), 0).astype(np.float32) * np.ones(3, np.float32)
    depth = np.where(scene.mask, 4.0, 1e10).astype(np.float32)[..., None]
    return camera, {"Position": scene.position, "Normal": scene.normal, "Depth": depth,
                    "Diffuse Color": albedo, "Diffuse Direct": direct}


def write_blender_4x(path, camera, layers):
    short = {"Diffuse Color": "DiffCol", "Diffuse Direct": "DiffDir"}
    exr_io.write_layers(path, {short.get(k, k): v for k, v in layers.items()}, camera=camera, letters=LETTERS)


def write_blender_5x(path, camera, layers):
    """One part (subimage) per pass, long pass names, as Blender 5.x writes."""
    specs, pixels = [], []
    for name, data in layers.items():
        letters = LETTERS.get(name, "RGB")
        spec = oiio.ImageSpec(data.shape[1], data.shape[0], len(letters), "float")
        spec.channelnames = tuple(f"ViewLayer.{name}.{c}" for c in letters)
        spec.attribute("name", f"ViewLayer.{name}")
        for key, value in camera.exr_attributes().items():
            spec.attribute(key, oiio.TypeMatrix, value)
        specs.append(spec)
        pixels.append(np.ascontiguousarray(data, np.float32))
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), tuple(specs))
    for index, (spec, data) in enumerate(zip(specs, pixels)):
        if index:
            assert out.open(str(path), spec, "AppendSubimage")
        assert out.write_image(data)
    out.close()


def read_output(path):
    exr = exr_io.open_exr(path)
    try:
        layers = {name: exr.read(name) for name in exr.channels}
        return layers, exr_io.camera_from_attributes(exr)
    finally:
        exr.close()


@pytest.mark.parametrize("writer", [write_blender_4x, write_blender_5x])
def test_round_trip_writes_the_four_layers_and_the_camera(tmp_path, passes, writer, capsys):
    camera, layers = passes
    source, target, preview = tmp_path / "in.exr", tmp_path / "out.exr", tmp_path / "preview.png"
    writer(source, camera, layers)
    before = source.read_bytes()
    assert main(["passes", str(source), "-o", str(target), "--samples", "8", "--radius", "0.7", "--ao-layer",
                 "--preview", str(preview), "--direct-without-world", "--world-color", "0.5,0.6,0.7"]) == 0
    assert source.read_bytes() == before
    channels, written_camera = read_output(target)
    assert sorted(channels) == sorted(
        [f"ViewLayer.SSDO {layer}.{c}" for layer in ("Direct", "Indirect", "Lit") for c in "RGB"]
        + ["ViewLayer.SSDO AO.X"] + [f"ViewLayer.SSDO Combined.{c}" for c in "RGBA"])
    assert channels["ViewLayer.SSDO Direct.B"].max() > 0.5   # the world's light, told it is not in the passes
    for data in channels.values():
        assert np.all(np.isfinite(data))
    np.testing.assert_allclose(written_camera.world_to_ndc, camera.world_to_ndc, rtol=1e-5, atol=1e-6)
    assert channels["ViewLayer.SSDO AO.X"].min() < 0.9       # the wall occludes the floor
    assert channels["ViewLayer.SSDO Indirect.R"].max() > 0   # and bleeds red onto it
    assert preview.stat().st_size > 0
    assert "wrote" in capsys.readouterr().err


def test_4x_and_5x_layouts_give_the_same_result(tmp_path, passes):
    camera, layers = passes
    results = []
    for writer in (write_blender_4x, write_blender_5x):
        source, target = tmp_path / f"{writer.__name__}.exr", tmp_path / f"{writer.__name__}_out.exr"
        writer(source, camera, layers)
        assert main(["passes", str(source), "-o", str(target), "-q"]) == 0
        results.append(read_output(target)[0])
    for name in results[0]:
        np.testing.assert_array_equal(results[0][name], results[1][name])


def write_multiview(path, camera, views, default_unnamed=False):
    """A Stereo 3D render as Blender saves it in one multilayer EXR: every pass once per view
    (`ViewLayer.Position.left.X`) and the views in the `multiView` attribute; default_unnamed:
    the first view's channels without its name, as OpenEXR's convention allows."""
    names, blocks = [], []
    for index, (view, layers) in enumerate(views.items()):
        for name, data in layers.items():
            letters = LETTERS.get(name, "RGB")
            tag = "" if default_unnamed and index == 0 else f".{view}"
            names += [f"ViewLayer.{name}{tag}.{c}" for c in letters]
            blocks.append(np.asarray(data, np.float32).reshape(data.shape[0], data.shape[1], -1))
    pixels = np.ascontiguousarray(np.concatenate(blocks, axis=-1))
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], len(names), "float")
    spec.channelnames = tuple(names)
    spec.attribute("multiView", oiio.TypeDesc(f"string[{len(views)}]"), tuple(views))
    for key, value in camera.exr_attributes().items():
        spec.attribute(key, oiio.TypeMatrix, value)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(pixels)
    out.close()


def write_view_parts(path, camera, views, cameras=None, multi_view=None):
    """A multi-view EXR of one part per view, each part's `view` attribute naming it and its
    channels plain (`ViewLayer.Position.X`): OpenEXR's multi-part layout; cameras: each view's;
    a view "" is a shared part (no `view` attribute); multi_view: a `multiView` attribute too."""
    specs, pixels = [], []
    for view, layers in views.items():
        camera = (cameras or {}).get(view, camera)
        names = [f"ViewLayer.{name}.{c}" for name in layers for c in LETTERS.get(name, "RGB")]
        data = np.ascontiguousarray(np.concatenate(
            [np.asarray(d, np.float32).reshape(d.shape[0], d.shape[1], -1) for d in layers.values()], axis=-1))
        spec = oiio.ImageSpec(data.shape[1], data.shape[0], len(names), "float")
        spec.channelnames = tuple(names)
        if view:
            spec.attribute("view", view)
        spec.attribute("name", view or "shared")
        if multi_view and not specs:
            spec.attribute("multiView", oiio.TypeDesc(f"string[{len(multi_view)}]"), tuple(multi_view))
        for key, value in camera.exr_attributes().items():
            spec.attribute(key, oiio.TypeMatrix, value)
        specs.append(spec)
        pixels.append(data)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), tuple(specs))
    for index, (spec, data) in enumerate(zip(specs, pixels)):
        assert index == 0 or out.open(str(path), spec, "AppendSubimage")
        assert out.write_image(data)
    out.close()


@pytest.mark.parametrize("layout", ["views_in_names", "default_view_unnamed", "a_part_per_view"])
def test_a_multi_view_exr_is_lit_one_view_at_a_time(tmp_path, passes, layout, capsys):
    """Each view of a stereo EXR is its own frame: lit with --view, it gives the bits a file of that
    view alone gives; without --view the command names the views and lights nothing (exit 2)."""
    camera, layers = passes
    right = dict(layers, **{"Diffuse Color": layers["Diffuse Color"][:, ::-1].copy()})   # the views differ
    source = tmp_path / "stereo.exr"
    if layout == "a_part_per_view":
        write_view_parts(source, camera, {"left": layers, "right": right})
    else:
        write_multiview(source, camera, {"left": layers, "right": right}, layout == "default_view_unnamed")
    assert main(["passes", str(source), "-o", str(tmp_path / "none.exr")]) == 2
    message = capsys.readouterr().err
    assert "multi-view EXR (views left, right)" in message and "--view left" in message
    assert not (tmp_path / "none.exr").exists()
    camera_file = tmp_path / "camera.json"
    camera_file.write_text(json.dumps(camera.to_dict()))
    for view, view_layers in (("left", layers), ("right", right)):
        # one header holds one camera, the default view's: the other view's comes from --camera
        own_camera = ["--camera", str(camera_file)] if view == "right" and layout != "a_part_per_view" else []
        alone = tmp_path / f"{view}_alone.exr"
        write_blender_4x(alone, camera, view_layers)
        assert main(["passes", str(alone), "-o", str(tmp_path / f"{view}_alone_out.exr"), "-q", *own_camera]) == 0
        if own_camera:
            assert main(["passes", str(source), "--view", view, "-o", str(tmp_path / "none.exr"), "-q"]) == 2
            assert "worldToCamera" in capsys.readouterr().err
        assert main(["passes", str(source), "--view", view, "-o", str(tmp_path / f"{view}_out.exr"), "-q",
                     *own_camera]) == 0
        expected, got = read_output(tmp_path / f"{view}_alone_out.exr")[0], read_output(tmp_path / f"{view}_out.exr")[0]
        assert set(got) == set(expected)
        for name in expected:
            np.testing.assert_array_equal(got[name], expected[name])
    assert main(["passes", str(source), "--view", "middle", "-o", str(tmp_path / "none.exr")]) == 2
    assert "no view 'middle' (its views: left, right)" in capsys.readouterr().err
    assert main(["passes", str(tmp_path / "left_alone.exr"), "--view", "left", "-o", str(tmp_path / "none.exr")]) == 2
    assert "is not a multi-view EXR" in capsys.readouterr().err


def test_a_file_that_names_one_view_is_a_file_of_one_view(tmp_path, passes):
    """Blender's per-view stereo files (`frame_L.exr`, Views Format Individual) name their one view
    (`multiView` = left, channels plain or named): lit as they are, with no --view, as before."""
    camera, layers = passes
    alone, named = tmp_path / "alone.exr", tmp_path / "frame_L.exr"
    write_blender_4x(alone, camera, layers)
    write_multiview(named, camera, {"left": layers}, default_unnamed=True)
    for source in (alone, named):
        assert main(["passes", str(source), "-o", str(source.with_name(source.stem + "_out.exr")), "-q"]) == 0
    expected, got = read_output(tmp_path / "alone_out.exr")[0], read_output(tmp_path / "frame_L_out.exr")[0]
    for name in expected:
        np.testing.assert_array_equal(got[name], expected[name])


def test_a_views_own_parts_come_before_shared_ones(tmp_path, passes):
    """Parts of a view (their `view` attribute) and a shared part with no view, listed first, all
    holding Position: a view reads its own; and a `multiView` attribute beside the parts' views
    changes nothing (their channels are plain)."""
    camera, layers = passes
    right = dict(layers, Position=layers["Position"] + np.float32(0.25))
    shared = tmp_path / "shared.exr"
    write_view_parts(shared, camera, {"": {"Position": layers["Position"] - 9}, "left": layers, "right": right})
    for view, expected in (("left", layers), ("right", right)):
        exr = exr_io.open_exr(shared, view)
        try:
            np.testing.assert_array_equal(exr_io.read_pass(exr, [f"ViewLayer.Position.{c}" for c in "XYZ"]),
                                          expected["Position"])
        finally:
            exr.close()
    both = tmp_path / "both.exr"
    write_view_parts(both, camera, {"left": layers, "right": right}, multi_view=("left", "right"))
    exr = exr_io.open_exr(both, "right")
    try:
        assert "ViewLayer.Position.X" in exr.channels and exr.views == ("left", "right")
    finally:
        exr.close()


def test_each_part_of_a_multi_view_exr_keeps_its_own_camera(tmp_path, passes):
    """A part per view, each with its eye's camera in its header: the view is lit with its own."""
    camera, layers = passes
    moved = Camera.from_dict(dict(camera.to_dict(), world_to_camera=(
        np.array(camera.world_to_camera) @ np.array([[1, 0, 0, -0.3], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]))
        .tolist(), world_to_ndc=(np.array(camera.world_to_ndc) @ np.array(
            [[1, 0, 0, -0.3], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])).tolist()))
    source = tmp_path / "parts.exr"
    write_view_parts(source, camera, {"left": layers, "right": layers}, cameras={"right": moved})
    for view, expected in (("left", camera), ("right", moved)):
        assert main(["passes", str(source), "--view", view, "-o", str(tmp_path / f"{view}.exr"), "-q"]) == 0
        np.testing.assert_allclose(read_output(tmp_path / f"{view}.exr")[1].world_to_camera,
                                   expected.world_to_camera, atol=1e-6)


def test_camera_json_overrides_the_header(tmp_path, passes):
    camera, layers = passes
    source = tmp_path / "in.exr"
    exr_io.write_layers(source, {"Position": layers["Position"], "Normal": layers["Normal"]}, letters=LETTERS)
    camera_file = tmp_path / "camera.json"
    camera_file.write_text(json.dumps(camera.to_dict()))
    assert main(["passes", str(source), "-o", str(tmp_path / "out.exr"), "-q"]) == 2   # no camera anywhere
    assert main(["passes", str(source), "-o", str(tmp_path / "out.exr"), "--camera", str(camera_file), "-q"]) == 0


@pytest.mark.parametrize("arguments, message", [
    (["--samples", "0"], "samples"),
    (["--camera", "missing.json"], "camera file missing.json does not exist"),
    (["--world-map", "missing.exr"], "does not exist"),
    (["--position-pass", "Nowhere"], "Nowhere"),
])
def test_user_errors_are_one_line_and_exit_code_2(tmp_path, passes, arguments, message, capsys):
    camera, layers = passes
    source, target = tmp_path / "in.exr", tmp_path / "out.exr"
    write_blender_4x(source, camera, layers)
    assert main(["passes", str(source), "-o", str(target)] + arguments) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("ssdo: error:") and message in error[0]
    assert not target.exists()


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs a folder no file can be made in (/proc)")
def test_an_output_folder_no_file_can_be_made_in_is_refused_before_the_lighting(tmp_path, passes, capsys):
    """/proc takes no new file, though its permission bits let root write: the folder is tried for
    real before any work, so the frame is never lit to be thrown away."""
    camera, layers = passes
    source = tmp_path / "in.exr"
    write_blender_4x(source, camera, layers)
    assert main(["passes", str(source), "-o", "/proc/ssdo_out.exr"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert error == ["ssdo: error: cannot write -o /proc/ssdo_out.exr: folder /proc is not writable"]


def test_missing_position_pass_names_the_pass(tmp_path, passes, capsys):
    camera, layers = passes
    source = tmp_path / "in.exr"
    exr_io.write_layers(source, {"Normal": layers["Normal"]}, camera=camera, letters=LETTERS)
    assert main(["passes", str(source), "-o", str(tmp_path / "out.exr")]) == 2
    assert "no Position pass" in capsys.readouterr().err


def test_refuses_to_overwrite_the_input_or_to_write_where_it_cannot(tmp_path, passes):
    camera, layers = passes
    source = tmp_path / "in.exr"
    write_blender_4x(source, camera, layers)
    before = source.read_bytes()
    assert main(["passes", str(source), "-o", str(source), "-q"]) == 2
    (tmp_path / "a_file").write_text("")
    assert main(["passes", str(source), "-o", str(tmp_path / "a_file" / "out.exr"), "-q"]) == 2
    assert source.read_bytes() == before
    # a missing output folder is made, as a user would expect
    assert main(["passes", str(source), "-o", str(tmp_path / "new" / "out.exr"), "-q"]) == 0


def test_an_interrupted_write_leaves_no_partial_output(tmp_path, passes, monkeypatch):
    camera, layers = passes
    source, target = tmp_path / "in.exr", tmp_path / "out.exr"
    write_blender_4x(source, camera, layers)
    target.write_bytes(b"previous result")

    real_create = oiio.ImageOutput.create

    class Interrupted:
        def __init__(self, path):
            self.inner = real_create(path)

        def open(self, *args):
            return self.inner.open(*args)

        def write_image(self, pixels):
            raise KeyboardInterrupt

        def close(self):
            return self.inner.close()

        def geterror(self):
            return self.inner.geterror()

    monkeypatch.setattr(exr_io.oiio.ImageOutput, "create", staticmethod(lambda path: Interrupted(path)))
    assert main(["passes", str(source), "-o", str(target), "-q"]) == 130
    assert target.read_bytes() == b"previous result"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.exr", "out.exr"]


def test_an_exr_that_cannot_be_written_leaves_no_preview(tmp_path, passes, monkeypatch):
    """The preview is encoded beside the EXR's write: a run whose EXR fails leaves neither (nor
    the preview's staged file), as when the preview was written after it."""
    camera, layers = passes
    source = tmp_path / "in.exr"
    write_blender_4x(source, camera, layers)

    def refused(*args, **kwargs):
        raise SSDOInputError("cannot write out.exr: disk full")
    monkeypatch.setattr(exr_io, "write_layers", refused)
    assert main(["passes", str(source), "-o", str(tmp_path / "out.exr"), "--preview", str(tmp_path / "out.png"),
                 "--samples", "2", "-q"]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.exr"]


def test_a_ctrl_c_while_the_preview_is_encoded_leaves_no_staged_preview(tmp_path, passes, monkeypatch):
    """The EXR is written; the interrupt lands while its preview (staged beside out.png) is still
    being encoded: the staged file goes too, and the EXR, written whole, stays."""
    camera, layers = passes
    source = tmp_path / "in.exr"
    write_blender_4x(source, camera, layers)
    encode = preview.write_preview

    def interrupted(path, *args):
        encode(path, *args)                    # the staged preview is there, whole
        raise KeyboardInterrupt
    monkeypatch.setattr(preview, "write_preview", interrupted)
    assert main(["passes", str(source), "-o", str(tmp_path / "out.exr"), "--preview", str(tmp_path / "out.png"),
                 "--samples", "2", "-q"]) == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.exr", "out.exr"]


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["passes", "--help"])
    text = capsys.readouterr().out
    for option in ("--camera", "--samples", "--radius", "--bounce", "--seed", "--no-denoise", "--world-color",
                   "--world-map", "--preview", "--view-layer", "--view", "--position-pass"):
        assert option in text


def test_camera_json_file_round_trip(tmp_path, passes):
    camera, _ = passes
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(camera.to_dict()))
    loaded = Camera.from_json(path)
    np.testing.assert_array_equal(loaded.world_to_ndc, camera.world_to_ndc)


def test_resolution_and_smoothing_reach_the_kernel_and_are_reported(tmp_path, passes, capsys):
    """--resolution and --smoothing give the layers compute_ssdo gives with those settings, and the
    summary says how the light was traced."""
    from ssdo_addon.files.passes import load_passes
    from ssdo_addon.lighting.recipe import NORMAL_RENDER, light_passes

    camera, layers = passes
    source = tmp_path / "in.exr"
    write_blender_4x(source, camera, layers)
    for name, factor in (("full", 1), ("quarter", 4)):
        target = tmp_path / f"{name}.exr"
        assert main(["passes", str(source), "-o", str(target), "--resolution", name, "--smoothing", "1"]) == 0
        assert f"traced at {name} resolution" in capsys.readouterr().err
        loaded = load_passes(source)
        expected = light_passes(loaded, loaded.camera, SSDOSettings(resolution=factor, smoothing=1), NORMAL_RENDER)
        np.testing.assert_array_equal(read_output(target)[0]["ViewLayer.SSDO Indirect.R"], expected.indirect[..., 0].astype(np.float16).astype(np.float32))   # layers are half floats


def test_the_exr_codec_is_the_one_asked_for_and_a_lossless_one_keeps_every_bit(tmp_path, passes):
    camera, layers = passes
    source = tmp_path / "in.exr"
    write_blender_4x(source, camera, layers)
    written = {}
    for codec in (None, "none", "piz", "dwaa"):
        target = tmp_path / f"{codec}.exr"
        assert main(["passes", str(source), "-o", str(target), "--samples", "4", "-q"]
                    + (["--exr-codec", codec] if codec else [])) == 0
        reader = oiio.ImageInput.open(str(target))
        assert reader.spec().getattribute("compression") == (codec or "zip")   # ZIP, as Blender's default
        reader.close()
        written[codec] = read_output(target)[0]
    for codec in ("none", "piz"):
        assert all(written[codec][name].tobytes() == data.tobytes() for name, data in written[None].items())
    with pytest.raises(ValueError, match="'zip:9' is not one of zip, zips, piz"):   # a script's typo, named
        exr_io.write_layers(tmp_path / "typo.exr", {"SSDO Lit": layers["Diffuse Color"]}, codec="zip:9")
    assert not (tmp_path / "typo.exr").exists()
    lossy = written["dwaa"]["ViewLayer.SSDO Combined.R"]
    assert lossy.tobytes() != written[None]["ViewLayer.SSDO Combined.R"].tobytes()
    # DWAA's quantised DCT: within a few percent of the light on this smooth wall scene
    np.testing.assert_allclose(lossy, written[None]["ViewLayer.SSDO Combined.R"], rtol=0.05, atol=0.02)
