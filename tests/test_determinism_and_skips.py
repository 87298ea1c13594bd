"""Same inputs and seed, same bits; and work the scene does not need is not done."""

import numpy as np
import pytest
from conftest import wall_scene

from ssdo_addon import SSDOSettings, compute_ssdo
from ssdo_addon.scene.synthetic import room_scene


@pytest.fixture(scope="module")
def scene():
    return wall_scene(96, 72, wall_color=(0.9, 0.2, 0.1))


def light(scene, **settings):
    camera, passes = scene
    return compute_ssdo(passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask,
                        environment=(0.5, 0.7, 1.0), settings=SSDOSettings(samples=12, radius=0.7, **settings))


def layer_bytes(result):
    return result.direct.tobytes() + result.indirect.tobytes() + result.ao.tobytes()


@pytest.mark.parametrize("mode", ["classic", "marched", "bitmask"])
def test_same_seed_gives_identical_bits(scene, mode):
    assert layer_bytes(light(scene, seed=7, mode=mode)) == layer_bytes(light(scene, seed=7, mode=mode))


@pytest.mark.parametrize("mode", ["classic", "marched", "bitmask"])
def test_worker_count_does_not_change_a_bit(scene, mode):
    assert layer_bytes(light(scene, threads=1, mode=mode)) == layer_bytes(light(scene, threads=2, mode=mode))


def test_another_seed_gives_another_pattern(scene):
    assert layer_bytes(light(scene, seed=1)) != layer_bytes(light(scene, seed=2))


def test_zero_bounce_skips_the_indirect_term(scene):
    result = light(scene, bounce=0.0)
    assert result.stats["indirect"] is False
    assert np.all(result.indirect == 0)
    np.testing.assert_array_equal(result.ao, light(scene).ao)  # visibility is unaffected


def test_black_world_gives_no_direct_light(scene):
    camera, passes = scene
    result = compute_ssdo(passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask,
                          environment=(0, 0, 0), settings=SSDOSettings(samples=8))
    assert result.stats["environment"] == "black"
    assert np.all(result.direct == 0)
    assert result.indirect.max() > 0


def test_background_pixels_are_left_untouched():
    sky_scene = room_scene(96, 72)
    _, passes = sky_scene
    result = light(sky_scene)
    background = ~passes.mask
    assert background.any()
    assert np.all(result.direct[background] == 0) and np.all(result.indirect[background] == 0)
    assert np.all(result.ao[background] == 1)


def test_denoise_switch_gives_the_raw_estimate(scene):
    # Classic: its point samples leave the interleaved pattern plainly visible in the raw estimate
    raw, smooth = light(scene, denoise=False, mode="classic"), light(scene, mode="classic")
    _, passes = scene
    # The blur keeps the mean but removes the interleaved pattern's pixel-to-pixel variation.
    geometry = passes.mask
    assert abs(raw.ao[geometry].mean() - smooth.ao[geometry].mean()) < 0.01
    roughness = lambda ao: np.abs(np.diff(ao, axis=1))[geometry[:, 1:] & geometry[:, :-1]].mean()
    assert roughness(smooth.ao) < 0.5 * roughness(raw.ao)


@pytest.mark.parametrize("resolution", [2, 4])
def test_worker_count_does_not_change_a_bit_when_traced_coarser(resolution):
    # the upsampler's bands and the thin-surface pixels traced at full resolution, on 1 and 2 workers
    room = room_scene(192, 144)
    one, two = (light(room, threads=threads, resolution=resolution) for threads in (1, 2))
    assert one.stats["resolution"] == resolution
    assert layer_bytes(one) == layer_bytes(two)


def test_worker_count_does_not_change_a_bit_with_more_bounces():
    # the recorded transport (world light passed on and bounces 2-4, transport.py): its claims are
    # read back in tile order whatever process marched each tile
    camera, passes = room_scene(128, 96)
    albedo = np.where(passes.mask[..., None], np.float32(0.7), np.float32(0)) * np.ones(3, np.float32)
    run = lambda threads: compute_ssdo(passes.position, passes.normal, camera, radiance=passes.radiance,
                                       mask=passes.mask, albedo=albedo, environment=(0.5, 0.7, 1.0),
                                       settings=SSDOSettings(diffuse_bounces=4, threads=threads, resolution=1))
    one = run(1)
    assert one.indirect.max() > 0
    for threads in (2, 3):
        assert layer_bytes(run(threads)) == layer_bytes(one)


def test_one_bounce_from_the_recorded_claims_is_the_bounce_gathered_in_the_march():
    # transport.py applies the senders' light to the claims afterwards; bitmask_senders.add_senders
    # gathers it during the march: the same sums in another order
    from ssdo_addon.estimators.gbuffer import prepare_gbuffer
    from ssdo_addon.estimators.hidden_side import lighting_fit
    from ssdo_addon.estimators.kernel import estimate
    from ssdo_addon.estimators.sampling import make_pattern
    from ssdo_addon.estimators.sectors import SECTORS
    from ssdo_addon.scene.environment import UniformEnvironment

    camera, passes = room_scene(96, 72)
    settings = SSDOSettings(samples=3, bounce=1.3, threads=2).validated()
    gbuffer = prepare_gbuffer(passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask)
    world = UniformEnvironment((0.5, 0.7, 1.0)).prepared(1)
    pattern = make_pattern(settings.samples, settings.pattern_size, settings.seed)
    gathered = estimate(gbuffer, camera, pattern, settings, world)
    recorded = estimate(gbuffer, camera, pattern, settings, world, record=True)
    claims = recorded.transport
    assert claims.size > 10 * gbuffer.valid.sum()
    weights = claims.with_hidden_sides(gbuffer, lighting_fit(gbuffer), settings.hidden_side)
    weights *= np.float32(settings.bounce / SECTORS)
    indirect = claims.gathered(weights, gbuffer.radiance_pad, gathered.planes.shape[1])
    np.testing.assert_allclose(indirect, gathered.planes[4:7], rtol=1e-5, atol=1e-6 * gathered.planes[4:7].max())
    assert np.all(recorded.planes[4:7] == 0)
    np.testing.assert_array_equal(np.delete(recorded.planes, [4, 5, 6], 0), np.delete(gathered.planes, [4, 5, 6], 0))


def test_a_frame_too_large_for_its_claims_bounces_by_a_march_each():
    # above settings.claims_limit the claims are not kept: the pre-passes light the
    # bounces instead, at a quarter of the steps, to about the same light
    camera, passes = room_scene(128, 96)
    albedo = np.where(passes.mask[..., None], np.float32(0.7), np.float32(0)) * np.ones(3, np.float32)
    run = lambda limit=SSDOSettings().claims_limit: compute_ssdo(
        passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask, albedo=albedo,
        environment=(0.5, 0.7, 1.0), settings=SSDOSettings(resolution=1, claims_limit=limit))
    from_claims = run()
    marched = run(limit=10)
    lit = passes.mask
    assert marched.indirect[lit].mean() == pytest.approx(from_claims.indirect[lit].mean(), rel=0.05)
    assert marched.indirect.tobytes() != from_claims.indirect.tobytes()


def test_claims_whose_memory_cannot_be_mapped_bounce_by_a_march_each(monkeypatch):
    # a system that commits what it maps (vm.overcommit_memory 2) may refuse the claims' bound:
    # the frame is lit as a frame too large for its claims is, not failed
    from ssdo_addon.estimators import kernel

    camera, passes = room_scene(96, 72)
    albedo = np.where(passes.mask[..., None], np.float32(0.7), np.float32(0)) * np.ones(3, np.float32)
    run = lambda limit=SSDOSettings().claims_limit: compute_ssdo(
        passes.position, passes.normal, camera, radiance=passes.radiance, mask=passes.mask, albedo=albedo,
        environment=(0.5, 0.7, 1.0), settings=SSDOSettings(resolution=1, claims_limit=limit))

    def refused(*_, **__):
        raise OSError(12, "Cannot allocate memory")
    marched = run(limit=10)
    monkeypatch.setattr(kernel, "SenderRecords", refused)
    assert layer_bytes(run()) == layer_bytes(marched)
