"""The compiled march (ssdo_addon/estimators/compiled_march.py) against the NumPy steps it stands in for:
the same layers to the bit on every branch of the march. The NumPy steps are the reference."""

import threading
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("numba")

from ssdo_addon import SSDOSettings, compute_ssdo
from ssdo_addon.estimators import compiled_march, compiled_steps  # noqa: E402
from ssdo_addon.lighting.compute import trace_camera  # noqa: E402
from ssdo_addon.lighting.recipe import NORMAL_RENDER, PassContents, light_passes  # noqa: E402
from ssdo_addon.scene.context import ContextView, widened_camera  # noqa: E402
from ssdo_addon.scene.environment import UniformEnvironment  # noqa: E402
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes, room_scene  # noqa: E402

SCREEN_WORLD = PassContents(direct_has_world=False)


def _room(width=160, height=120):
    camera, scene = room_scene(width, height)
    albedo = np.where(scene.mask[..., None], np.float32(0.7), np.float32(0)) * np.ones(3, np.float32)
    return camera, replace(scene.as_render_passes(), diffuse_color=albedo)


def _boxes_from_above(orthographic: bool):
    """A floor with two blocks, lit from above: an orthographic or a perspective camera."""
    camera = look_at_camera((4.0, -6.0, 5.0), (0.0, 0.0, 0.5), 120, 90,
                            **({"orthographic_scale": 8.0} if orthographic else {"fov_deg": 55}))
    scene = render_boxes(camera, [Box((-4, -4, -0.5), (4, 4, 0.0)), Box((-1, -1, 0), (1, 1, 1.5)),
                                  Box((1.5, -2, 0), (2, 2, 3))])
    albedo = np.where(scene.mask[..., None], np.float32(0.6), np.float32(0)) * np.ones(3, np.float32)
    lit = np.where(scene.mask[..., None] & (scene.normal[..., 2:3] > 0.5), np.float32(2.0), np.float32(0.1))
    radiance = (lit * scene.mask[..., None] * albedo).astype(np.float32)
    return camera, replace(scene.as_render_passes(), diffuse_color=albedo, radiance=radiance)


def _layers(monkeypatch, compiled: bool, light, steps=None):
    """light()'s layers with the compiled steps on or off (every march compiled that can be: these
    are short), how many marches ran compiled, and the marches' choices."""
    monkeypatch.setenv(compiled_steps.COMPILED_SWITCH, "1" if compiled else "0")
    with compiled_steps.using(steps or compiled_steps.CompiledSteps(pays_from=0)) as used:
        layers = light()
    return layers, used.compiled_marches, [decision.compiled for decision in used.decisions]


def _assert_same_bits(monkeypatch, light):
    reference, numpy_calls, _ = _layers(monkeypatch, False, light)
    compiled, compiled_calls, choices = _layers(monkeypatch, True, light)
    assert numpy_calls == 0
    assert compiled_calls >= 1 and True in choices     # tiles marched compiled, in this process
    assert len(march_signatures()) == 1   # one signature, whatever the branch (compiled_march._arguments)
    assert reference.keys() == compiled.keys()
    for name in reference:
        assert reference[name].tobytes() == compiled[name].tobytes(), name


def march_signatures():
    return compiled_march._march.signatures


def _lit(camera, passes, settings, contents=NORMAL_RENDER, environment=None):
    return lambda: light_passes(passes, camera, settings, contents, environment=environment, ao=True).layers()


@pytest.mark.parametrize("settings", [
    SSDOSettings(threads=1),                                    # the default: claims recorded, 4 bounces
    SSDOSettings(threads=1, resolution=1, connect_surfaces=False),
    SSDOSettings(threads=1, resolution=1, thickness=0.0),       # infinitely thick: no back sector
    SSDOSettings(threads=1, resolution=2, radius=1.5, diffuse_bounces=1),
], ids=["default", "not-connected", "infinitely-thick", "radius-one-bounce"])
def test_the_compiled_steps_give_the_numpy_steps_bits_on_the_room(monkeypatch, settings):
    _assert_same_bits(monkeypatch, _lit(*_room(), settings))


def test_the_compiled_steps_give_the_same_bits_with_a_screen_space_world(monkeypatch):
    camera, passes = _room()
    _assert_same_bits(monkeypatch, _lit(camera, passes, SSDOSettings(threads=1, resolution=2, diffuse_bounces=2),
                                        SCREEN_WORLD, UniformEnvironment((0.3, 0.4, 0.5))))


@pytest.mark.parametrize("orthographic", [True, False], ids=["orthographic", "perspective"])
def test_the_compiled_steps_give_the_same_bits_for_either_camera(monkeypatch, orthographic):
    _assert_same_bits(monkeypatch, _lit(*_boxes_from_above(orthographic), SSDOSettings(threads=1, resolution=1)))


def test_the_compiled_steps_gather_the_light_as_numpy_does_where_claims_are_not_kept(monkeypatch):
    """Where a grid is too large for its claims, each bounce is a march that gathers its senders'
    light itself (hidden sides included): forced here on a small grid."""
    camera, passes = _boxes_from_above(False)
    _assert_same_bits(monkeypatch, _lit(camera, passes, SSDOSettings(threads=1, resolution=1, diffuse_bounces=2,
                                                                     claims_limit=0)))


def test_the_compiled_steps_give_the_same_bits_through_a_context_view(monkeypatch):
    """The steps past the frame's edge into a context view around it (context.py)."""
    settings = SSDOSettings(threads=1, samples=4, steps=16, resolution=1, smoothing=0)
    camera = look_at_camera((0, 0, 3), (0, 0, 0), 96, 72, fov_deg=50, up=(0, 1, 0))
    boxes = [Box((-50, -50, -1), (50, 50, 0)), Box((-2.2, -1.5, 0.0), (-2.0, 1.5, 1.2), (1.0, 1.0, 1.0))]
    frame = render_boxes(camera, boxes)
    wide = widened_camera(trace_camera(camera, settings), 96, 72)
    around = render_boxes(wide, boxes)
    context = ContextView(position=around.position, normal=around.normal, radiance=around.radiance,
                          mask=around.mask, camera=wide)

    def light():
        lit = compute_ssdo(frame.position, frame.normal, camera, radiance=frame.radiance, mask=frame.mask,
                           settings=settings, context=context)
        return {"direct": lit.direct, "indirect": lit.indirect, "ao": lit.ao}

    _assert_same_bits(monkeypatch, light)


def test_the_compiled_steps_give_the_same_bits_on_two_workers(monkeypatch):
    """Forked workers run the code the parent compiled; the layers are those of one NumPy worker."""
    camera, passes = _room(192, 144)
    reference, _, _ = _layers(monkeypatch, False, _lit(camera, passes, SSDOSettings(threads=1)))
    compiled, _, choices = _layers(monkeypatch, True, _lit(camera, passes, SSDOSettings(threads=2)))
    assert True in choices           # the workers' march was the compiled one
    for name in reference:
        assert reference[name].tobytes() == compiled[name].tobytes(), name


def test_without_numba_or_when_switched_off_the_numpy_steps_run(monkeypatch):
    camera, passes = _room(64, 48)
    _, calls, _ = _layers(monkeypatch, False, _lit(camera, passes, SSDOSettings(threads=1)))
    assert calls == 0
    not_installed = compiled_steps.CompiledSteps(pays_from=0, set_up=lambda: "")
    _, calls, choices = _layers(monkeypatch, True, _lit(camera, passes, SSDOSettings(threads=1)), not_installed)
    assert calls == 0 and choices and True not in choices
    assert not_installed.failure is None            # not installed: nothing to say


def test_a_broken_numba_leaves_the_march_in_numpy_and_says_why(monkeypatch):
    """llvmlite's library not loading (an OSError), a compile failing: the frame is lit by the
    NumPy steps, to their bits, and numba_failure says what happened (the CLI and the panel say it)."""
    camera, passes = _room(64, 48)
    reference, _, _ = _layers(monkeypatch, False, _lit(camera, passes, SSDOSettings(threads=1)))

    def broken():
        raise OSError("could not load libllvmlite.so")
    steps = compiled_steps.CompiledSteps(pays_from=0, set_up=broken)
    lit, calls, choices = _layers(monkeypatch, True, _lit(camera, passes, SSDOSettings(threads=1)), steps)
    assert calls == 0 and True not in choices
    assert steps.failure == "OSError: could not load libllvmlite.so"
    for name in reference:
        assert reference[name].tobytes() == lit[name].tobytes(), name


def test_a_short_march_in_a_process_without_numba_set_up_stays_in_numpy_until_it_is(monkeypatch):
    """Setting numba up costs about 0.5 s: a march shorter than COMPILED_PAYS_FROM half-slice steps
    does not pay for it, unless numba was set up beforehand (the add-on's job start)."""
    camera, passes = _room(64, 48)
    monkeypatch.setenv(compiled_steps.COMPILED_SWITCH, "1")
    light = _lit(camera, passes, SSDOSettings(threads=1))
    with compiled_steps.using(compiled_steps.CompiledSteps()) as steps:
        reference = light()
        assert steps.compiled_marches == 0 and steps.decisions
        compiled_steps.load_compiled_steps_early(wait=True)
        assert steps.early_load is not None and not steps.early_load.is_alive()
        compiled = light()
    assert steps.compiled_marches >= 1
    for name in reference:
        assert reference[name].tobytes() == compiled[name].tobytes(), name


def test_the_set_up_starts_once_and_a_missing_numba_is_looked_for_once(monkeypatch):
    """The panel asks at every redraw: one thread in all, and no search of sys.path each time
    where numba is not installed (the plain zip's Blender)."""
    monkeypatch.setenv(compiled_steps.COMPILED_SWITCH, "1")
    set_ups = []
    steps = compiled_steps.CompiledSteps(set_up=lambda: set_ups.append(1))
    for _ in range(3):
        steps.load_early()
    steps.early_load.join(30)
    assert set_ups == [1]
    looked = []
    missing = compiled_steps.CompiledSteps(find_spec=lambda name: looked.append(name))   # not installed
    for _ in range(3):
        missing.load_early()
    assert looked == ["numba"] and missing.early_load is None


def test_a_march_waits_for_numbas_set_up_no_longer_than_compiling_saves_it(monkeypatch):
    """numba's first compile on a machine takes about 8 s: the first frame after an install takes
    the NumPy steps (the same bits) instead of waiting, and the march after the set-up is compiled."""
    camera, passes = _room(160, 120)
    monkeypatch.setenv(compiled_steps.COMPILED_SWITCH, "1")
    release = threading.Event()
    first_compile = lambda: compiled_steps.set_up_compiled_march() if release.wait(30) else "timed out"
    light = lambda: light_passes(passes, camera, SSDOSettings(threads=1), NORMAL_RENDER, ao=True)
    with compiled_steps.using(compiled_steps.CompiledSteps(set_up=first_compile)) as steps:
        compiled_steps.load_compiled_steps_early()
        try:
            first = light()
            assert steps.compiled_marches == 0 and steps.early_load.is_alive()
        finally:
            release.set()
            steps.early_load.join(30)
        assert first.stats["compiled_march"] is False          # what the summary line and the report say
        # each march waited at most what its half-slice steps save compiled: at most 160x120 pixels,
        # 3 slices, 36 steps, 15 ns each
        waits = [decision.waited for decision in steps.decisions]
        assert waits and all(wait is not None and wait <= 160 * 120 * 2 * 3 * 36 * 15e-9 for wait in waits), waits
        assert steps.set_up_done
        second = light()
    assert steps.compiled_marches >= 1 and second.stats["compiled_march"] is True
    first, second = first.layers(), second.layers()
    for name in first:
        assert first[name].tobytes() == second[name].tobytes(), name


def test_the_thin_surfaces_marched_again_at_full_resolution_count_as_the_few_pixels_they_are(monkeypatch):
    """A frame traced at quarter resolution marches its thin surfaces again at full resolution:
    a few pixels. Counted as the frame's every pixel, they set numba up for a one-off 1080p
    command (0.3 s slower than the NumPy steps)."""
    camera, passes = _room(320, 240)
    monkeypatch.setenv(compiled_steps.COMPILED_SWITCH, "1")
    # above the coarse march (17521 receivers, 3 slices, 36 steps: 3.8 M half-slice steps) and
    # below the full-resolution march of the frame's 70234 pixels (16 slices: 81 M)
    with compiled_steps.using(compiled_steps.CompiledSteps(pays_from=10_000_000)) as steps:
        lit = light_passes(passes, camera, SSDOSettings(threads=1), NORMAL_RENDER)
    marched = [(decision.receivers, decision.slices) for decision in steps.decisions]
    assert lit.stats["geometry_pixels"] == 70234
    assert len(marched) == 2 and marched[0] == (17521, 3)
    assert 0 < marched[1][0] < 100 and marched[1][1] == 16      # the thin surfaces, more slices
    assert not steps.set_up_done


def test_a_ctrl_c_inside_numbas_own_python_is_raised_as_the_interrupt_it_is():
    """numba turns a KeyboardInterrupt raised in its lazy unpickling into a SystemError caused by
    it; the CLI must see the interrupt (one line, exit code 130), as it did under a real Ctrl-C."""
    def numba_call():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as interrupt:
            raise SystemError("CPUDispatcher(_march) returned a result with an exception set") from interrupt

    with pytest.raises(KeyboardInterrupt):
        with compiled_march._interrupts_kept():
            numba_call()
    with pytest.raises(SystemError):                 # any other SystemError stays what it is
        with compiled_march._interrupts_kept():
            raise SystemError("not an interrupt")


def test_the_summary_line_says_when_the_march_ran_compiled(monkeypatch, tmp_path, capsys):
    """A one-off 1080p command sets no numba up (it would not repay it); a 64x48 one that is made to
    pay for it does, and says so."""
    from conftest import wall_scene
    from test_cli import write_blender_4x

    from ssdo_addon.commands.cli import main

    camera, scene = wall_scene(64, 48, wall_color=(0.8, 0.2, 0.1))
    lit = np.repeat(scene.mask[..., None].astype(np.float32), 3, axis=-1)
    write_blender_4x(tmp_path / "in.exr", camera, {"Position": scene.position, "Normal": scene.normal,
                                                   "Diffuse Color": lit * 0.5, "Diffuse Direct": lit})
    monkeypatch.setenv(compiled_steps.COMPILED_SWITCH, "1")
    with compiled_steps.using(compiled_steps.CompiledSteps()):
        assert main(["passes", str(tmp_path / "in.exr"), "-o", str(tmp_path / "numpy.exr")]) == 0
    assert "compiled march" not in capsys.readouterr().err
    with compiled_steps.using(compiled_steps.CompiledSteps(pays_from=0)):
        assert main(["passes", str(tmp_path / "in.exr"), "-o", str(tmp_path / "compiled.exr")]) == 0
    assert "3 slices, compiled march, world light traced" in capsys.readouterr().err
