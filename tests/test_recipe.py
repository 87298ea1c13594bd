"""The one lighting recipe: what the passes hold decides how the world's light enters, exactly once."""

import numpy as np
import pytest
from conftest import plane_scene, wall_scene

from ssdo_addon import SSDOInputError, SSDOSettings, UniformEnvironment
from ssdo_addon.files.passes import RenderPasses, sender_radiance
from ssdo_addon.lighting.recipe import BLACK_WORLD_RENDER, NORMAL_RENDER, PassContents, light_passes

SKY = np.float32([0.3, 0.4, 0.6])
LAMP = np.float32([1.0, 0.9, 0.8])
SETTINGS = SSDOSettings(samples=2, radius=1.5)


def make_passes(scene, diffuse_direct):
    albedo = np.where(scene.mask[..., None], np.float32([0.6, 0.5, 0.4]), 0).astype(np.float32)
    return RenderPasses(layer="ViewLayer", position=scene.position, normal=scene.normal, mask=scene.mask,
                        diffuse_color=albedo, radiance=sender_radiance(diffuse_direct, albedo), camera=None, notes=[],
                        diffuse_direct=diffuse_direct)


def test_an_open_plane_gets_the_same_lit_image_from_either_statement():
    """Open plane under a uniform sky: a normal render's Diffuse Direct is lamp + sky (nothing
    shadows it), the black-world render's is the lamp alone; told which, both light it alike."""
    camera, scene = plane_scene()
    geometry = scene.mask[..., None]
    normal_render = make_passes(scene, np.where(geometry, LAMP + SKY, 0).astype(np.float32))
    black_world = make_passes(scene, np.where(geometry, LAMP, 0).astype(np.float32))
    traced = light_passes(normal_render, camera, SETTINGS, NORMAL_RENDER, UniformEnvironment(SKY))
    screen = light_passes(black_world, camera, SETTINGS, BLACK_WORLD_RENDER, UniformEnvironment(SKY))
    assert traced.world_light == "traced" and screen.world_light == "screen"
    assert traced.direct.max() == 0.0                      # the world is in Diffuse Direct already
    np.testing.assert_allclose(screen.direct[scene.mask], np.broadcast_to(SKY, screen.direct[scene.mask].shape),
                               rtol=1e-5)
    # Same finished image: lamp + sky, once, times albedo (a plane bounces nothing onto itself).
    np.testing.assert_allclose(traced.lit[scene.mask], screen.lit[scene.mask], rtol=1e-5, atol=1e-6)
    # Told the wrong thing, the sky would be counted twice: the statement matters.
    twice = light_passes(normal_render, camera, SETTINGS, BLACK_WORLD_RENDER, UniformEnvironment(SKY))
    assert twice.lit[scene.mask].mean() > traced.lit[scene.mask].mean() * 1.2


def test_traced_world_light_still_bounces_and_occludes():
    camera, scene = wall_scene(80, 60, wall_color=(0.8, 0.2, 0.1))
    direct = np.where(scene.mask[..., None], LAMP + SKY, 0).astype(np.float32)
    lighting = light_passes(make_passes(scene, direct), camera, SETTINGS, NORMAL_RENDER)
    assert lighting.ao[scene.mask].min() < 0.9              # the wall still occludes the floor
    assert lighting.indirect.max() > 0                      # and its light (sky included) bounces
    assert set(lighting.layers()) == {"SSDO Direct", "SSDO Indirect", "SSDO AO", "SSDO Lit", "SSDO Combined"}
    for layer in lighting.layers().values():
        assert layer.dtype == np.float32 and np.isfinite(layer).all()


def test_passes_without_world_light_need_the_world():
    camera, scene = plane_scene()
    passes = make_passes(scene, np.where(scene.mask[..., None], LAMP, 0).astype(np.float32))
    with pytest.raises(SSDOInputError, match="world"):
        light_passes(passes, camera, SETTINGS, BLACK_WORLD_RENDER, None)


def test_world_light_choice_names_the_pass_render():
    assert PassContents.for_world_light("traced") == NORMAL_RENDER
    assert PassContents.for_world_light("screen") == BLACK_WORLD_RENDER
    with pytest.raises(SSDOInputError, match="world light must be one of"):
        PassContents.for_world_light("sky")


def test_auto_world_light_is_traced_with_either_engine_and_screen_space_is_a_choice():
    """The world's light with exact shadows: Cycles traces it in its own passes, and beside
    Eevee's (whose Diffuse Light holds its world probe's light without sky shadows, which let the
    sky into a window-lit room); screen space stays a stated choice."""
    from ssdo_addon.lighting.recipe import DEFAULT_WORLD_LIGHT

    assert DEFAULT_WORLD_LIGHT == "auto"
    assert PassContents.for_world_light("auto", "CYCLES") == NORMAL_RENDER
    assert PassContents.for_world_light("auto", "EEVEE") == NORMAL_RENDER
    assert PassContents.for_world_light("screen", "EEVEE") == BLACK_WORLD_RENDER     # a stated choice is kept
    with pytest.raises(SSDOInputError, match="pass engine"):
        PassContents.for_world_light("auto", "WORKBENCH")


def test_denoised_pass_light_divides_the_albedo_back_out_where_it_can():
    from ssdo_addon.files.passes import MIN_DENOISE_ALBEDO, with_denoised_direct

    camera, scene = plane_scene(16, 12)
    raw = np.where(scene.mask[..., None], np.float32([2.0, 2.0, 2.0]), 0).astype(np.float32)
    passes = make_passes(scene, raw)
    passes.diffuse_color[:2] = 0.0                          # a black strip: nothing to divide by
    denoised = passes.diffuse_color * np.float32(1.5)       # the denoiser's Diffuse Direct x Diffuse Color
    out = with_denoised_direct(passes, denoised)
    lit_albedo = scene.mask & (passes.diffuse_color[..., 0] > MIN_DENOISE_ALBEDO)
    np.testing.assert_allclose(out.diffuse_direct[lit_albedo], 1.5, rtol=1e-6)
    np.testing.assert_array_equal(out.diffuse_direct[:2], raw[:2])          # the raw pass stays there
    np.testing.assert_allclose(out.radiance, out.diffuse_direct * passes.diffuse_color, rtol=1e-6)


def test_calibrate_finds_the_whole_frame_and_the_bounce_a_reference_was_lit_with():
    """Calibrate's search (core, no Blender) from a short radius, against an image lit over the
    whole frame with bounce 2: the whole frame (radius 0) is among the radii tried, and found."""
    from ssdo_addon.lighting.calibration import fit

    camera, scene = wall_scene(48, 36, wall_color=(0.8, 0.4, 0.2))
    passes = make_passes(scene, np.where(scene.mask[..., None], LAMP, 0).astype(np.float32))
    start = SSDOSettings(samples=2, steps=12, radius=0.3)
    reference = light_passes(passes, camera, start.with_(radius=0.0, bounce=2.0), NORMAL_RENDER).lit
    fitted = fit(passes, camera, start, NORMAL_RENDER, reference)
    assert (fitted.radius, fitted.bounce) == (0.0, 2.0)
    assert fitted.after < 0.1 * fitted.before


def test_senders_glossy_side_bounces_and_the_lit_image_keeps_its_diffuse_light():
    """A sender's glossy lobe lights its neighbours too (in Cycles' Diffuse Indirect of theirs:
    17 % beside the diffuse light in the window-lit room, 10 % in the street): with a Glossy
    Color pass the bounce from the wall grows by the glossy share of what the wall reflects,
    while the lit image's own light stays Diffuse Direct x Diffuse Color."""
    from dataclasses import replace

    camera, scene = wall_scene(80, 60, wall_color=(0.8, 0.2, 0.1))
    direct = np.where(scene.mask[..., None], LAMP, 0).astype(np.float32)
    plain = make_passes(scene, direct)
    glossy_color = np.where(scene.mask[..., None], np.float32(0.1), 0).astype(np.float32)
    glossy = replace(plain, glossy_color=glossy_color)
    one_bounce = SETTINGS.with_(diffuse_bounces=1)
    without = light_passes(plain, camera, one_bounce, NORMAL_RENDER)
    with_glossy = light_passes(glossy, camera, one_bounce, NORMAL_RENDER)
    bounced = without.indirect[scene.mask].sum(axis=-1) > 1e-3
    # what the senders send grows from albedo x light to (albedo + 0.1) x light, per channel
    albedo = np.float32([0.6, 0.5, 0.4])
    expected = (albedo + 0.1) / albedo
    ratio = with_glossy.indirect[scene.mask][bounced].sum(axis=0) / without.indirect[scene.mask][bounced].sum(axis=0)
    np.testing.assert_allclose(ratio, expected, rtol=0.02)
    direct_part = lambda lighting: lighting.lit - lighting.indirect * plain.diffuse_color
    np.testing.assert_allclose(direct_part(with_glossy), direct_part(without), rtol=1e-5, atol=1e-6)
