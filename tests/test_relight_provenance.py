"""A frame lit with a screen-space world says in its header what it was lit with (provenance.py), so
`passes` lights it again to the same bits without being told; where nothing says, an error, not a
white sky."""

import json

import numpy as np
import pytest
from test_cli import LETTERS, passes, read_output, write_blender_4x  # noqa: F401 (passes: a fixture)

from ssdo_addon import SSDOSettings
from ssdo_addon.commands.cli import main
from ssdo_addon.files import exr_io, provenance
from ssdo_addon.scene.environment import EquirectEnvironment, UniformEnvironment

SSDO_LAYERS = ("SSDO Direct", "SSDO Indirect", "SSDO Lit")       # AO is not asked for
# Not the defaults, so that a re-light that fell back to them would differ.
SETTINGS = ["--mode", "marched", "--samples", "8", "--radius", "0.7", "--steps", "12", "--seed", "3"]


def header(path) -> dict:
    exr = exr_io.open_exr(path)
    try:
        return dict(exr.attributes)
    finally:
        exr.close()


def ssdo_layers(path) -> dict:
    channels, _ = read_output(path)
    return {name: data for name, data in channels.items() if any(f".{layer}." in name for layer in SSDO_LAYERS)}


def as_the_addon_writes_it(target, camera, layers, lit):
    """The passes, the SSDO layers of `lit` and every ssdo* statement of its header in one EXR, as
    the add-on's writer (writeback.write_exr) writes a frame: a file `passes` can light again."""
    stated = {k: v for k, v in header(lit).items() if k.startswith("ssdo") and k != exr_io.CONTENTS_ATTRIBUTE}
    channels, _ = read_output(lit)
    out = dict(layers)
    for layer in SSDO_LAYERS:
        letters = "X" if layer == "SSDO AO" else "RGB"
        out[layer] = np.stack([channels[f"ViewLayer.{layer}.{c}"] for c in letters], axis=-1)
    exr_io.write_layers(target, out, camera=camera, letters=LETTERS,
                        direct_has_world=bool(header(lit)[exr_io.CONTENTS_ATTRIBUTE]), attributes=stated)


def test_a_screen_space_exr_is_lit_again_with_its_own_world_and_settings(tmp_path, passes):
    camera, layers = passes
    source, lit, again = tmp_path / "in.exr", tmp_path / "lit.exr", tmp_path / "again.exr"
    write_blender_4x(source, camera, layers)
    assert main(["passes", str(source), "-o", str(lit), "-q", "--direct-without-world",
                 "--world-color", "0.3,0.5,0.9"] + SETTINGS) == 0
    stated = header(lit)
    assert stated[exr_io.CONTENTS_ATTRIBUTE] == 0
    assert [np.float32(v) for v in stated[provenance.WORLD_COLOR_ATTRIBUTE].split(",")] == \
        [np.float32(v) for v in (0.3, 0.5, 0.9)]
    assert json.loads(stated[provenance.SETTINGS_ATTRIBUTE])["mode"] == "marched"
    frame = tmp_path / "frame.exr"
    as_the_addon_writes_it(frame, camera, layers, lit)
    assert main(["passes", str(frame), "-o", str(again), "-q"]) == 0        # no world, no settings given
    first, second = ssdo_layers(lit), ssdo_layers(again)
    assert first.keys() == second.keys() and len(first) == 9    # Direct, Indirect, Lit: RGB each
    for name in first:
        np.testing.assert_array_equal(first[name], second[name], err_msg=name)


def test_options_given_still_win_over_the_header(tmp_path, passes, capfd):
    camera, layers = passes
    source, lit, frame = tmp_path / "in.exr", tmp_path / "lit.exr", tmp_path / "frame.exr"
    write_blender_4x(source, camera, layers)
    assert main(["passes", str(source), "-o", str(lit), "-q", "--direct-without-world",
                 "--world-color", "0.3,0.5,0.9"] + SETTINGS) == 0
    as_the_addon_writes_it(frame, camera, layers, lit)
    capfd.readouterr()
    assert main(["passes", str(frame), "-o", str(tmp_path / "again.exr"), "--samples", "4",
                 "--world-color", "1,0,0"]) == 0
    err = capfd.readouterr().err
    assert "header states them" in err and "marched, 4 samples" in err
    again = header(tmp_path / "again.exr")
    assert json.loads(again[provenance.SETTINGS_ATTRIBUTE])["samples"] == 4
    assert again[provenance.WORLD_COLOR_ATTRIBUTE] == "1.0,0.0,0.0"


def _sky(path, scale=1.0):
    rows = np.linspace(2.0, 0.1, 16, dtype=np.float32)[:, None, None]
    sky = np.broadcast_to(rows * np.float32([0.4, 0.6, 1.0]) * scale, (16, 32, 3)).astype(np.float32)
    exr_io.write_layers(path, {"Sky": sky}, layer_prefix="")


def test_a_world_map_file_is_named_with_its_hash_and_refused_once_changed_or_gone(tmp_path, passes, capfd):
    camera, layers = passes
    source, lit, frame, sky = tmp_path / "in.exr", tmp_path / "lit.exr", tmp_path / "frame.exr", tmp_path / "sky.exr"
    write_blender_4x(source, camera, layers)
    _sky(sky)
    assert main(["passes", str(source), "-o", str(lit), "-q", "--direct-without-world", "--world-map", str(sky)]
                + SETTINGS) == 0
    stated = json.loads(header(lit)[provenance.WORLD_MAP_ATTRIBUTE])
    assert stated == {"path": str(sky.resolve()), "sha256": provenance.file_digest(sky)}
    as_the_addon_writes_it(frame, camera, layers, lit)
    assert main(["passes", str(frame), "-o", str(tmp_path / "again.exr"), "-q"]) == 0
    first, second = ssdo_layers(lit), ssdo_layers(tmp_path / "again.exr")
    assert all(np.array_equal(first[name], second[name]) for name in first)
    capfd.readouterr()
    for change, message in ((lambda: _sky(sky, 2.0), "which has changed since"), (sky.unlink, "which is gone")):
        change()
        assert main(["passes", str(frame), "-o", str(tmp_path / "refused.exr")]) == 2
        lines = capfd.readouterr().err.strip().splitlines()
        assert lines[-1].startswith("ssdo: error:") and message in lines[-1] and str(sky.resolve()) in lines[-1]
        assert sum(line.startswith("ssdo: error:") for line in lines) == 1
        assert not (tmp_path / "refused.exr").exists()


def test_a_baked_map_with_no_file_travels_in_the_header():
    texels = np.random.default_rng(1).random((64, 128, 3), dtype=np.float32) * 4
    stated = provenance.header(EquirectEnvironment(texels), SSDOSettings(samples=5))
    back = provenance.read("frame.exr", stated)
    np.testing.assert_array_equal(back.environment().image, texels)
    assert back.base_settings(SSDOSettings()).samples == 5
    uniform = provenance.read("frame.exr", provenance.header(UniformEnvironment((0.1, 0.2, 0.3))))
    np.testing.assert_array_equal(uniform.environment().color, np.float32([0.1, 0.2, 0.3]))


def test_no_world_anywhere_is_an_error_that_names_the_white_sky(tmp_path, passes, capfd):
    camera, layers = passes
    source = tmp_path / "in.exr"
    write_blender_4x(source, camera, layers)                 # a foreign EXR: no ssdo header at all
    assert main(["passes", str(source), "-o", str(tmp_path / "out.exr"), "--direct-without-world"]) == 2
    lines = capfd.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ssdo: error:") and "--world-color 1,1,1" in lines[0], lines
    assert not (tmp_path / "out.exr").exists()


def test_a_frame_lit_with_a_context_view_says_that_passes_cannot_repeat_it(tmp_path, passes, capfd):
    camera, layers = passes
    source, lit = tmp_path / "in.exr", tmp_path / "lit.exr"
    exr_io.write_layers(source, layers, camera=camera, letters=LETTERS, direct_has_world=True,
                        attributes={provenance.CONTEXT_VIEW_ATTRIBUTE: 25.0})
    capfd.readouterr()
    assert main(["passes", str(source), "-o", str(lit)]) == 0
    lines = [line for line in capfd.readouterr().err.splitlines() if "context view" in line]
    assert len(lines) == 1 and "25.0 % context view" in lines[0] and "left out" in lines[0], lines


def test_an_output_without_its_passes_is_refused_with_the_option_that_keeps_them(tmp_path, passes, capfd):
    """The default output holds SSDO's layers only: lighting it again names --exr-passes, which keeps
    the passes, and lights once they are there."""
    camera, layers = passes
    source, lit, relit, again = (tmp_path / name for name in ("in.exr", "lit.exr", "relit.exr", "again.exr"))
    write_blender_4x(source, camera, layers)
    assert main(["passes", str(source), "-o", str(lit), "-q"]) == 0
    capfd.readouterr()
    assert main(["passes", str(lit), "-o", str(again), "-q"]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds SSDO's layers but not the passes" in err[0] and "--exr-passes" in err[0], err
    assert not again.exists()
    assert main(["passes", str(source), "-o", str(relit), "-q", "--exr-passes"]) == 0
    assert main(["passes", str(relit), "-o", str(again), "-q"]) == 0


def test_a_frame_whose_world_was_traced_apart_is_lit_again_with_that_world_light(tmp_path, passes):
    """Eevee's lamps in the image, the world's light traced by Cycles apart (FrameSource.world_light):
    the EXR keeps that light as its Frame World Light layer, so `passes` finishes the same frame
    again; without it the re-lit frame lacked the world's light on every surface."""
    from dataclasses import replace

    from ssdo_addon.files.frame_exr import write_frame_exr
    from ssdo_addon.files.passes import load_passes, with_world_direct
    from ssdo_addon.lighting.frame_path import light_frame
    from ssdo_addon.lighting.recipe import PassContents

    camera, layers = passes
    source, lit_path = tmp_path / "in.exr", tmp_path / "lit.exr"
    image = np.concatenate([layers["Diffuse Color"] * 0.5, np.ones(layers["Depth"].shape, np.float32)], axis=-1)
    exr_io.write_layers(source, dict(layers, Combined=image), camera=camera, letters=dict(LETTERS, Combined="RGBA"))
    rendered = load_passes(str(source))
    world = np.full(rendered.position.shape, 0.4, np.float32)
    apart = with_world_direct(rendered, world)
    frame = replace(apart.frame_source(world_in_image=True), background_in_image=True)
    contents = PassContents(direct_has_world=True)
    settings = SSDOSettings(samples=4, seed=1)
    first = light_frame(apart, camera, settings, contents, frame=frame)
    write_frame_exr(str(lit_path), first.passes, first.lighting, contents, camera, frame=first.frame)
    read = load_passes(str(lit_path))
    assert read.world_direct is not None and np.array_equal(read.world_direct, apart.world_direct)
    again = light_frame(read, camera, settings, contents)
    assert again.frame.world_light is not None and again.frame.shows_world
    np.testing.assert_allclose(again.lighting.combined, first.lighting.combined, atol=1e-6)
    lacking = light_frame(replace(read, world_direct=None), camera, settings, contents)
    mask = rendered.mask
    assert (first.lighting.combined[mask, :3].mean() - lacking.lighting.combined[mask, :3].mean()) > 0.05
