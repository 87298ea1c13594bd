"""The finished frame (`SSDO Combined`): the render's whole image with its diffuse bounce SSDO's,
never on top of the render's own; background, alpha and everything not diffuse kept; the world's
light once in either world mode. And its PNG, through the scene's view transform."""

import numpy as np
import pytest

from ssdo_addon import SSDOSettings, UniformEnvironment
from ssdo_addon.files.display import ViewSettings, blender_config, srgb_encode, to_display
from ssdo_addon.files.passes import FrameSource, RenderPasses, sender_radiance
from ssdo_addon.lighting.finished_frame import (BOUNCE_ADDED, BOUNCE_REPLACED, DIFFUSE_ONLY, spread_into_edges,
                                                world_background)
from ssdo_addon.lighting.recipe import BLACK_WORLD_RENDER, NORMAL_RENDER, finish, light_passes
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes

ALBEDO = np.float32([0.6, 0.5, 0.4])
LAMP = np.float32([1.0, 0.9, 0.8])
SKY = np.float32([0.3, 0.4, 0.6])
GLOSSY = np.float32([0.05, 0.1, 0.2])       # light that is not diffuse: kept as it is
SETTINGS = SSDOSettings(samples=2)


def block_on_ground():
    """A red block on a square of ground, seen from above its edge: sky around and behind it."""
    camera = look_at_camera((0.0, -6.0, 2.5), (0.0, 0.0, 0.6), 64, 48, fov_deg=45.0)
    scene = render_boxes(camera, [Box((-2, -2, -1), (2, 2, 0)), Box((-0.6, -0.6, 0), (0.6, 0.6, 1.4), (0.8, 0.2, 0.1))])
    return camera, scene


def wall_frame(render_bounce, world_in_image=True):
    """The block on the ground as a render would give it: the diffuse direct light, a glossy sheen,
    the sky behind, and (render_bounce) a diffuse bounce of the render's own."""
    camera, scene = block_on_ground()
    geometry = scene.mask[..., None]
    albedo = np.where(geometry, ALBEDO, 0).astype(np.float32)
    direct = np.where(geometry, LAMP + (SKY if world_in_image else 0), 0).astype(np.float32)
    passes = RenderPasses(layer="ViewLayer", position=scene.position, normal=scene.normal, mask=scene.mask,
                          diffuse_color=albedo, radiance=sender_radiance(direct, albedo), camera=None, notes=[],
                          diffuse_direct=direct)
    own_bounce = np.where(geometry, np.float32(render_bounce), 0).astype(np.float32) * np.ones(3, np.float32)
    background = SKY if world_in_image else np.zeros(3, np.float32)
    rgb = np.where(geometry, (direct + own_bounce) * albedo + GLOSSY, background).astype(np.float32)
    # the add-on's black-world frame render has a transparent film: its alpha is the coverage
    alpha = np.ones(rgb.shape[:2], np.float32) if world_in_image else scene.mask.astype(np.float32)
    image = np.concatenate([rgb, alpha[..., None]], axis=-1)
    source = FrameSource(image=image, diffuse_color=albedo,
                         diffuse_indirect=own_bounce if render_bounce else None, world_in_image=world_in_image)
    return camera, scene, passes, source


def test_a_render_with_its_own_bounce_gets_it_replaced_not_added():
    camera, scene, passes, source = wall_frame(render_bounce=0.4)
    lighting = light_passes(passes, camera, SETTINGS, NORMAL_RENDER, frame=source)
    assert lighting.frame_note == BOUNCE_REPLACED
    expected = source.image[..., :3] + (lighting.indirect - source.diffuse_indirect) * source.diffuse_color
    inside = scene.mask
    np.testing.assert_allclose(lighting.combined[..., :3][inside], expected[inside], rtol=1e-5, atol=1e-6)
    assert lighting.combined[..., :3][inside].mean() < source.image[..., :3][inside].mean()   # one bounce < 0.4 here


def test_a_render_without_a_bounce_gets_ssdos_added_and_keeps_what_is_not_diffuse():
    camera, scene, passes, source = wall_frame(render_bounce=0.0)
    lighting = light_passes(passes, camera, SETTINGS, NORMAL_RENDER, frame=source)
    assert lighting.frame_note == BOUNCE_ADDED
    inside = scene.mask
    added = (lighting.combined[..., :3] - source.image[..., :3])[inside]
    np.testing.assert_allclose(added, (lighting.indirect * source.diffuse_color)[inside], rtol=1e-5, atol=1e-6)
    assert added.max() > 0.01                                 # the wall's bounce is in it
    # the sky behind is the render's own background, untouched (edges aside)
    far = ~spread_into_edges(scene.mask[..., None].astype(np.float32), scene.mask)[..., 0].astype(bool)
    np.testing.assert_array_equal(lighting.combined[far], source.image[far])


def test_a_black_world_render_gets_the_world_once_and_its_sky_back():
    """Screen-space world light: the render had no world, SSDO Direct brings it (at most the
    sky, once), and the background is the world's own radiance."""
    camera, scene, passes, source = wall_frame(0.0, world_in_image=False)
    screen = light_passes(passes, camera, SETTINGS, BLACK_WORLD_RENDER, UniformEnvironment(SKY), frame=source)
    far = ~spread_into_edges(scene.mask[..., None].astype(np.float32), scene.mask)[..., 0].astype(bool)
    np.testing.assert_allclose(screen.combined[far][:, :3], np.broadcast_to(SKY, (far.sum(), 3)), rtol=1e-6)
    inside = scene.mask
    added = (screen.combined[..., :3] - source.image[..., :3])[inside]
    np.testing.assert_allclose(added, ((screen.direct + screen.indirect) * source.diffuse_color)[inside],
                               rtol=1e-5, atol=1e-6)
    floor = inside & (scene.normal[..., 2] > 0.9)
    assert (screen.direct[floor] <= SKY * 1.001).all()        # the world once, never twice
    assert screen.direct[floor].mean(axis=0)[2] > 0.5 * SKY[2]   # and it is there


def test_film_transparency_is_kept():
    camera, scene, passes, source = wall_frame(0.0, world_in_image=False)
    source.image[..., 3] = scene.mask.astype(np.float32)
    source.film_transparent = True
    lighting = light_passes(passes, camera, SETTINGS, BLACK_WORLD_RENDER, UniformEnvironment(SKY), frame=source)
    np.testing.assert_array_equal(lighting.combined[..., 3], scene.mask.astype(np.float32))


def test_the_scene_has_sky_to_test_with():
    _, scene = block_on_ground()
    assert 0.2 < scene.mask.mean() < 0.8             # the tests above see background as well as geometry


def test_edge_pixels_the_kernel_missed_take_their_neighbours_light():
    geometry = np.zeros((5, 5), bool)
    geometry[:, :2] = True
    light = np.where(geometry[..., None], np.float32([1.0, 2.0, 3.0]), 0).astype(np.float32)
    spread = spread_into_edges(light, geometry)
    np.testing.assert_allclose(spread[:, 2], np.broadcast_to([1.0, 2.0, 3.0], (5, 3)))   # the edge column
    assert not spread[:, 3:].any()                                                       # and no further


def test_without_a_combined_pass_the_finished_frame_is_the_diffuse_image():
    camera, scene, passes, _ = wall_frame(0.0)
    lighting = light_passes(passes, camera, SETTINGS, NORMAL_RENDER)
    assert lighting.frame_note == DIFFUSE_ONLY
    np.testing.assert_array_equal(lighting.combined[..., :3], lighting.lit)
    np.testing.assert_array_equal(lighting.combined[..., 3], scene.mask.astype(np.float32))


def test_the_finished_frame_is_finite_whatever_the_render_holds():
    camera, scene, passes, source = wall_frame(0.4)
    source.image[0, 0, 0], source.image[1, 1, 1], source.diffuse_indirect[2, 2, 2] = np.nan, np.inf, -np.inf
    lighting = light_passes(passes, camera, SETTINGS, NORMAL_RENDER, frame=source)
    assert np.isfinite(lighting.combined).all() and lighting.combined.min() >= 0


def test_world_background_looks_the_map_up_along_each_view_ray():
    from ssdo_addon.scene.environment import EquirectEnvironment
    from ssdo_addon.scene.synthetic import look_at_camera

    camera = look_at_camera((0.0, 0.0, 1.0), (5.0, 0.0, 1.0), 32, 24)      # level: the horizon mid-frame
    sky = np.zeros((16, 32, 3), np.float32)
    sky[:8] = [0.2, 0.4, 0.8]                                  # upper hemisphere blue, lower black
    background = world_background(camera, EquirectEnvironment(sky))
    assert background.shape == (24, 32, 3)
    np.testing.assert_allclose(background[0], np.broadcast_to([0.2, 0.4, 0.8], (32, 3)))   # above
    assert not background[-1].any()                                                      # below
    uniform = world_background(camera, UniformEnvironment(SKY))
    np.testing.assert_array_equal(uniform, np.broadcast_to(SKY, uniform.shape))


def test_finish_after_a_crop_uses_the_frames_own_source():
    camera, scene, passes, source = wall_frame(0.0)
    unfinished = light_passes(passes, camera, SETTINGS, NORMAL_RENDER, frame=None)
    assert unfinished.combined is None
    finished = finish(unfinished, source, scene.mask, camera)
    np.testing.assert_array_equal(finished.combined,
                                  light_passes(passes, camera, SETTINGS, NORMAL_RENDER, frame=source).combined)


# -- the PNG: the scene's view transform --------------------------------------------------------

def test_standard_view_is_plain_srgb_with_exposure_and_gamma():
    linear = np.linspace(0, 2, 30, dtype=np.float32).reshape(5, 2, 3)
    np.testing.assert_allclose(to_display(linear, ViewSettings())[..., :3], srgb_encode(linear), atol=1e-6)
    brighter = to_display(linear, ViewSettings(exposure=1.0, gamma=2.0))[..., :3]
    np.testing.assert_allclose(brighter, np.power(srgb_encode(2 * linear), 0.5), atol=1e-6)


@pytest.mark.parametrize("view", [ViewSettings(), ViewSettings(exposure=1.3, gamma=2.2), ViewSettings(exposure=-2.0)])
def test_plain_srgb_codes_are_the_rounded_display_of_the_half_the_exr_holds(view):
    """The PNG's looked-up codes equal to_display's values, rounded to 8 bits, of the light as its
    half-float EXR layer holds it (alpha too), divided by alpha where it is partial; light beyond
    the largest half is white, not black."""
    from ssdo_addon.files.display import display_codes

    rng = np.random.default_rng(5)
    linear = (rng.random((37, 41, 4)) ** 3 * 4).astype(np.float32)
    linear[..., 3] = np.where(rng.random((37, 41)) < 0.5, rng.random((37, 41)), 1.0)
    linear[1, :4, 3] = [0.0, 1e-9, 0.99999, 1.5]     # 0 and 1 as the half holds them; beyond 1
    linear[0, :3] = [[1e5, 7e4, 2.0, 1.0], [-5.0, 0.5, 1e9, 0.25], [np.inf, 0.1, 0.2, 1.0]]
    held = np.clip(linear, -65504, 65504).astype(np.float16).astype(np.float32)
    partial = (held[..., 3] > 0) & (held[..., 3] < 1)
    straight = held.copy()
    straight[..., :3] = np.where(partial[..., None], held[..., :3] / np.where(partial, held[..., 3], 1)[..., None],
                                 held[..., :3])
    expected = (to_display(straight, view) * np.float32(255) + np.float32(0.5)).astype(np.uint8)
    expected3 = (to_display(held[..., :3], view) * np.float32(255) + np.float32(0.5)).astype(np.uint8)
    codes = display_codes(linear, view)
    np.testing.assert_array_equal(codes, expected)
    np.testing.assert_array_equal(display_codes(linear[..., :3], view), expected3)
    assert codes[0, 0, 0] == codes[0, 1, 2] == codes[0, 2, 0] == 255


def test_an_edge_over_a_transparent_background_shows_its_surface_colour():
    """A pixel half covered by a surface of linear 0.5 holds 0.25 of light beside alpha 0.5: its
    PNG colour is the surface's, sRGB 0.5 (code 188), as Blender saves it, with alpha 128; never
    the darkened 0.25's (137), nor that divided by alpha again in 8 bits (white)."""
    from ssdo_addon.files.display import display_codes

    linear = np.float32([[[0.25, 0.25, 0.25, 0.5], [0.5, 0.5, 0.5, 1.0], [0.2, 0.1, 0.05, 0.0]]])
    codes = display_codes(linear, ViewSettings())
    assert codes[0, 0].tolist() == [188, 188, 188, 128]
    assert codes[0, 1].tolist() == [188, 188, 188, 255]
    assert codes[0, 2, 3] == 0 and codes[0, 2, 0] == 124      # no coverage: the light as it is
    faint = display_codes(np.float32([[[0.5, 0.5, 0.5, 1e-7]]]), ViewSettings())
    assert faint[0, 0, :3].tolist() == [255, 255, 255]        # light over a vanishing alpha: white
    if blender_config() is not None:                          # a view transform mixes channels: the same rule
        agx = ViewSettings(view_transform="AgX")
        edge, whole = display_codes(linear[:, :2], agx)[0]
        assert edge[:3].tolist() == whole[:3].tolist() and edge[3] == 128
        # straight colour beyond float32 (a denormal alpha) is the largest float, not an inf shown black
        vanishing, bright = display_codes(np.float32([[[0.5, 0.5, 0.5, 1e-40], [1e30, 1e30, 1e30, 1.0]]]), agx)[0]
        assert vanishing[:3].tolist() == bright[:3].tolist() and vanishing[0] > 200
        # light that is inf already shows alike at any alpha
        partial, opaque = display_codes(np.float32([[[np.inf, 0, 0, 0.5], [np.inf, 0, 0, 1.0]]]), agx)[0]
        assert partial[:3].tolist() == opaque[:3].tolist()


@pytest.mark.parametrize("channels", [3, 4])
def test_the_preview_file_holds_exactly_the_codes(tmp_path, channels):
    """What the PNG decodes to is display_codes' image, whatever the encoder's row filter: noise,
    flat runs, a ramp, and alpha kept where it is not all opaque."""
    import OpenImageIO as oiio

    from ssdo_addon.files.display import display_codes
    from ssdo_addon.files.preview import write_preview

    rng = np.random.default_rng(11)
    linear = (rng.random((45, 67, 4)) ** 2 * 1.5).astype(np.float32)
    linear[:10] = 0.25                                           # a flat band
    linear[10:20] = np.linspace(0, 1, 67, dtype=np.float32)[None, :, None]
    linear[..., 3] = np.where(rng.random((45, 67)) < 0.3, 0.0, 1.0)
    linear[30:, :, 3] = rng.random((15, 67))                 # partly covered: straight colour
    linear[30:, :, :3] *= linear[30:, :, 3:]
    linear = linear[..., :channels]
    write_preview(tmp_path / "frame.png", linear)
    stored = oiio.ImageSpec()
    stored.attribute("oiio:UnassociatedAlpha", 1)             # the codes as the file holds them
    image = oiio.ImageInput.open(str(tmp_path / "frame.png"), stored)
    decoded = image.read_image(0, 0, 0, channels, "uint8")
    image.close()
    np.testing.assert_array_equal(decoded, display_codes(linear, ViewSettings()))


def test_a_jpeg_preview_holds_the_light_over_black(tmp_path):
    """No alpha in a JPEG: Blender saves a premultiplied edge's light as it is (sRGB 0.25, code
    137, measured with bpy 4.5's save_render), not its straight colour (188)."""
    import OpenImageIO as oiio

    from ssdo_addon.files.preview import write_preview

    linear = np.zeros((16, 16, 4), np.float32)
    linear[...] = [0.25, 0.25, 0.25, 0.5]
    write_preview(tmp_path / "frame.jpg", linear)
    image = oiio.ImageInput.open(str(tmp_path / "frame.jpg"))
    assert image.spec().nchannels == 3
    assert np.abs(image.read_image(0, 0, 0, 3, "uint8").astype(int) - 137).max() <= 1
    image.close()


def test_view_settings_travel_in_the_header():
    view = ViewSettings("sRGB", "AgX", "AgX - Punchy", 0.5, 1.1)
    assert ViewSettings.from_attributes(view.attributes()) == view
    assert ViewSettings.from_attributes({}) is None


@pytest.mark.skipif(blender_config() is None, reason="no Blender colour configuration (pip install bpy)")
def test_agx_is_not_plain_srgb():
    """AgX compresses highlights: a linear 4.0 is below white and mid grey lands near 0.46
    (Blender's own value for 0.18 through AgX on sRGB)."""
    linear = np.float32([[[0.18, 0.18, 0.18], [4.0, 4.0, 4.0]]])
    shown = to_display(linear, ViewSettings(view_transform="AgX"))
    assert abs(shown[0, 0, 0] - 0.461) < 0.01
    assert shown[0, 1, 0] < 0.99


def test_a_render_whose_own_light_cannot_be_taken_apart_is_kept_as_rendered():
    """Eevee with Apply on Render: no Diffuse Indirect to swap, its world probe's light in Diffuse
    Light; SSDO's bounce on top measured worse than Eevee's own frame, so the frame stays Eevee's."""
    from ssdo_addon.lighting.finished_frame import RENDER_KEPT

    camera, scene, passes, source = wall_frame(render_bounce=0.0)
    source.own_light_inseparable = True
    lighting = light_passes(passes, camera, SETTINGS, NORMAL_RENDER, frame=source)
    assert lighting.frame_note == RENDER_KEPT
    np.testing.assert_array_equal(lighting.combined, source.image)
    assert lighting.indirect.max() > 0                     # the layers are still there to composite


def test_the_layers_are_stored_in_half_floats_within_a_thousandth(tmp_path):
    """Half the file to write; the finished frame moves by under 1e-3 of itself, positions keep float."""
    from ssdo_addon.files import exr_io

    rng = np.random.default_rng(3)
    combined = (rng.random((24, 32, 4)) * 50).astype(np.float32)
    position = (rng.random((24, 32, 3)) * 1000).astype(np.float32)
    exr_io.write_layers(tmp_path / "f.exr", {"SSDO Combined": combined, "Position": position},
                        letters={"Position": "XYZ"})
    exr = exr_io.open_exr(tmp_path / "f.exr")
    try:
        stored = exr_io.read_pass(exr, [f"ViewLayer.SSDO Combined.{c}" for c in "RGBA"])
        kept = exr_io.read_pass(exr, [f"ViewLayer.Position.{c}" for c in "XYZ"])
    finally:
        exr.close()
    np.testing.assert_allclose(stored, combined, rtol=1e-3)
    assert not np.array_equal(stored, combined)                 # half, not float
    np.testing.assert_array_equal(kept, position)              # float32, bit for bit


def test_a_runs_report_opens_with_what_where_and_how_long():
    """The Last Run panel's three lines (the rest of the report behind Details)."""
    from ssdo_addon.lighting.frame_path import report_lines

    notes = ["world: traced by the engine", "traced at quarter resolution", "finished frame: SSDO's bounce added"]
    assert report_lines({"render": 2.5, "kernel": 0.5, "write": 0.25}, notes, "/out/ssdo_0001.exr and ssdo_0001.png") \
        == ["Finished frame: SSDO's bounce added", "Wrote /out/ssdo_0001.exr and ssdo_0001.png",
            "3.2 s (render 2.5 s, kernel 0.5 s)"]
    assert report_lines({}, [], None) == ["Lit", "Into SSDO's images and the compositor group", "0.0 s"]
