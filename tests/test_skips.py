"""Work a frame does not need is not done, is named in stats["skipped"], and leaves every layer
that is produced bit-identical to the full run's."""

from dataclasses import replace

import numpy as np
import pytest

from ssdo_addon import SSDOSettings, compute_ssdo
from ssdo_addon.estimators import compiled_steps, kernel
from ssdo_addon.lighting import compute as api
from ssdo_addon.lighting import previous_frame, result
from ssdo_addon.lighting.recipe import BLACK_WORLD_RENDER, NORMAL_RENDER, light_passes, skip_note, trace_note
from ssdo_addon.scene.synthetic import room_scene

SKY = (0.5, 0.7, 1.0)


@pytest.fixture(scope="module")
def room():
    camera, scene = room_scene(128, 96)
    passes = scene.as_render_passes()
    # a Diffuse Color, so that the black-world recipe's senders pass on the world light
    return camera, replace(passes, diffuse_color=np.full_like(passes.radiance, 0.6))


def produced(lighting):
    """Every layer but AO, as bytes (-0.0 and 0.0 differ here)."""
    return {name: np.ascontiguousarray(layer).tobytes() for name, layer in lighting.layers().items()
            if name != "SSDO AO"}


@pytest.fixture
def no_tracing(monkeypatch):
    """Fails the test if the estimator runs at all."""
    def refuse(*args, **kwargs):
        raise AssertionError("the estimator ran")
    monkeypatch.setattr(api, "estimate", refuse)
    monkeypatch.setattr(kernel, "estimate", refuse)


@pytest.mark.parametrize("resolution", [1, 2])
@pytest.mark.parametrize("contents", [NORMAL_RENDER, BLACK_WORLD_RENDER], ids=["traced", "screen"])
def test_ao_not_asked_changes_no_other_layer(room, contents, resolution):
    camera, passes = room
    settings = SSDOSettings(resolution=resolution, threads=1)
    full = light_passes(passes, camera, settings, contents, environment=SKY)
    lean = light_passes(passes, camera, settings, contents, environment=SKY, ao=False)
    assert produced(lean) == produced(full)
    assert lean.ao is None and "SSDO AO" not in lean.layers()       # not computed, not written
    assert lean.stats["skipped"] == [result.SKIP_AO] and full.stats["skipped"] == []
    assert skip_note(lean.stats) == "skipped: AO not asked" and skip_note(full.stats) == ""


def test_the_kernel_without_ao_returns_float32_ones_for_it(room):
    camera, passes = room
    args = dict(radiance=passes.radiance, mask=passes.mask, settings=SSDOSettings(resolution=2, threads=1))
    full = compute_ssdo(passes.position, passes.normal, camera, **args)
    lean = compute_ssdo(passes.position, passes.normal, camera, ao=False, **args)
    assert lean.ao.dtype == np.float32 and lean.ao.shape == full.ao.shape and np.all(lean.ao == 1)
    assert lean.direct.tobytes() == full.direct.tobytes() and lean.indirect.tobytes() == full.indirect.tobytes()


def test_bounce_0_on_a_traced_world_without_ao_is_not_traced(room, monkeypatch):
    camera, passes = room
    settings = SSDOSettings(bounce=0.0, threads=1)
    full = light_passes(passes, camera, settings, NORMAL_RENDER)
    monkeypatch.setattr(api, "estimate", lambda *a, **k: pytest.fail("the estimator ran"))
    monkeypatch.setattr(api, "prepare_gbuffer", lambda *a, **k: pytest.fail("the G-buffer was prepared"))
    lean = light_passes(passes, camera, settings, NORMAL_RENDER, ao=False)
    assert produced(lean) == produced(full)    # Direct, Indirect 0; the lit and finished frames the passes'
    assert lean.stats["traced"] is False and trace_note(lean.stats) == "not traced"
    assert lean.stats["skipped"] == [result.SKIP_AO, result.SKIP_NO_LIGHT]


def test_bounce_0_on_a_traced_world_with_ao_traces_for_ao(room):
    camera, passes = room
    lighting = light_passes(passes, camera, SSDOSettings(bounce=0.0, threads=1), NORMAL_RENDER)
    assert lighting.stats["traced"] is True and lighting.ao.min() < 0.9   # the room's corners are occluded


def test_no_world_and_no_lamps_is_not_traced(room, no_tracing):
    camera, passes = room
    dark = replace(passes, radiance=np.zeros_like(passes.radiance))
    lighting = light_passes(dark, camera, SSDOSettings(threads=1), BLACK_WORLD_RENDER, environment=(0, 0, 0),
                            ao=False)
    assert lighting.stats["skipped"] == [result.SKIP_AO, result.SKIP_NO_LIGHT]
    assert not lighting.direct.any() and not lighting.indirect.any() and not lighting.lit.any()


def test_no_world_and_no_lamps_gives_the_traced_runs_layers(room):
    camera, passes = room
    # negative and NaN radiance is no light either: the G-buffer keeps finite positive light only
    radiance = np.where(passes.mask[..., None], np.float32(-1), np.float32(np.nan)) * np.ones(3, np.float32)
    args = dict(radiance=radiance, mask=passes.mask, environment=(0, 0, 0), albedo=passes.diffuse_color,
                settings=SSDOSettings(threads=1))
    full = compute_ssdo(passes.position, passes.normal, camera, **args)
    lean = compute_ssdo(passes.position, passes.normal, camera, ao=False, **args)
    assert full.stats["traced"] and not lean.stats["traced"]
    assert full.direct.tobytes() == lean.direct.tobytes() and full.indirect.tobytes() == lean.indirect.tobytes()


def test_a_frame_of_sky_alone_is_not_traced(room, no_tracing):
    camera, passes = room
    sky = replace(passes, mask=np.zeros_like(passes.mask))
    lighting = light_passes(sky, camera, SSDOSettings(threads=1), NORMAL_RENDER)
    assert lighting.stats["skipped"] == [result.SKIP_NO_GEOMETRY]
    assert np.all(lighting.ao == 1) and not lighting.direct.any() and not lighting.indirect.any()


def test_sky_pixels_are_not_traced(room):
    camera, passes = room
    lighting = light_passes(passes, camera, SSDOSettings(resolution=1, threads=1), NORMAL_RENDER)
    sky = int((~passes.mask).sum())
    assert sky > 1000                                     # the room's frame holds sky above its wall
    assert lighting.stats["traced_pixels"] == lighting.stats["geometry_pixels"] == passes.mask.size - sky


def test_bad_passes_are_refused_even_when_nothing_is_traced(room):
    camera, passes = room
    with pytest.raises(api.SSDOInputError, match="normal"):
        compute_ssdo(passes.position, passes.normal[:10], camera, mask=passes.mask, environment=(0, 0, 0),
                     settings=SSDOSettings(bounce=0.0), ao=False)


class TestStill:
    """A frame whose inputs equal the previous frame's, byte for byte, reuses its layers."""

    @pytest.fixture(autouse=True)
    def fresh(self):
        api.forget_previous_frame()
        yield
        api.forget_previous_frame()

    def light(self, room, passes=None, **settings):
        camera, room_passes = room
        settings = {"threads": 1, **settings}
        return light_passes(passes or room_passes, camera, SSDOSettings(**settings), NORMAL_RENDER, reuse=True)

    def test_a_still_is_lit_twice_then_reused_to_the_bit(self, room):
        first, second, third = (self.light(room) for _ in range(3))
        assert not first.stats.get("reused") and not second.stats.get("reused")
        assert third.stats["reused"] is True and third.stats["skipped"] == [result.SKIP_REUSED]
        assert produced(third) == produced(first) and third.ao.tobytes() == first.ao.tobytes()
        third.direct[:] = -1                        # the kept layers are the cache's own copies
        assert produced(self.light(room)) == produced(first)

    def test_reused_layers_say_no_march_ran_compiled(self, room, monkeypatch):
        pytest.importorskip("numba")
        monkeypatch.setenv(compiled_steps.COMPILED_SWITCH, "1")
        with compiled_steps.using(compiled_steps.CompiledSteps(pays_from=0)):      # this small march compiled
            first, _, third = (self.light(room) for _ in range(3))
        assert first.stats["compiled_march"] is True
        assert third.stats["reused"] is True and third.stats["compiled_march"] is False

    def test_a_changed_pixel_off_the_fingerprint_grid_is_lit_again(self, room):
        camera, passes = room
        self.light(room), self.light(room)
        row, col = 1, 1                            # not on the fingerprint's grid (every 7th row, 13th column)
        assert row % previous_frame.FINGERPRINT_ROWS and col % previous_frame.FINGERPRINT_COLS
        radiance = passes.radiance.copy()
        radiance[row, col] += 0.25
        changed = self.light(room, replace(passes, radiance=radiance))
        assert not changed.stats.get("reused")

    def test_other_settings_are_lit_again_but_not_another_worker_count(self, room):
        self.light(room), self.light(room)
        assert not self.light(room, seed=3).stats.get("reused")
        self.light(room), self.light(room)
        assert self.light(room, threads=2).stats.get("reused")    # workers change no bit

    def test_without_reuse_nothing_is_kept(self, room):
        camera, passes = room
        for _ in range(3):
            lighting = light_passes(passes, camera, SSDOSettings(threads=1), NORMAL_RENDER)
            assert not lighting.stats.get("reused")
        assert previous_frame.PREVIOUS_FRAME.fingerprint is None
