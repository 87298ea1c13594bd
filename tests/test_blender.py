"""End to end in real Blender (PyPI bpy): the built extension zip, installed as a user installs it.

Each scenario runs in a fresh Python (bpy cannot be reset in-process) for every Blender Python
listed in SSDO_BLENDER_PYTHONS (colon-separated; .ci/run sets bpy 4.5 and 5.x), or this Python if
it has bpy. Skipped when no bpy is available.
"""

import importlib.util
import json
import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "tests" / "blender_scenarios.py"


def blender_pythons():
    listed = [p for p in os.environ.get("SSDO_BLENDER_PYTHONS", "").split(os.pathsep) if p]
    if listed:
        return listed
    return [sys.executable] if importlib.util.find_spec("bpy") else []


PYTHONS = blender_pythons()
pytestmark = pytest.mark.skipif(not PYTHONS, reason="no Python with bpy (pip install bpy)")


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    """Built and validated with Blender's own extension tool, from the first Blender Python."""
    out = tmp_path_factory.mktemp("dist")
    completed = subprocess.run([PYTHONS[0], "-m", "ssdo_addon.commands.packaging", "--output-dir", str(out)],
                               cwd=ROOT, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return Path(completed.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="session")
def extension_zip_with_numba(tmp_path_factory):
    """The Linux build that carries numba's wheels (packaging --with-numba), from the first Blender
    Python, which has numba (the `fast` extra) and so names the version to bundle."""
    has_numba = subprocess.run([PYTHONS[0], "-c", "import numba"], capture_output=True).returncode == 0
    if not has_numba:
        pytest.skip(f"{PYTHONS[0]} has no numba to bundle (pip install -e \".[fast]\")")
    out = tmp_path_factory.mktemp("dist_numba")
    completed = subprocess.run([PYTHONS[0], "-m", "ssdo_addon.commands.packaging", "--with-numba", "--platforms",
                                "linux-x64", "--output-dir", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return Path(completed.stdout.strip().splitlines()[-1])


def run_scenario(python, name, zip_path, workdir, timeout=600, compiled=False):
    """compiled=False: the NumPy steps, as the plain zip runs them in a Blender without numba (the
    test environment may have numba: SSDO_COMPILED=0 keeps it out, and its 8 s compile per fresh
    install)."""
    env = dict(os.environ)
    if not compiled:
        env["SSDO_COMPILED"] = "0"
    completed = subprocess.run([python, str(SCENARIOS), name, str(zip_path), str(workdir)],
                               cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env)
    lines = [l for l in completed.stdout.splitlines() if l.startswith("RESULT ")]
    assert lines, f"scenario {name} printed no result:\n{completed.stdout[-4000:]}\n{completed.stderr[-4000:]}"
    return json.loads(lines[-1][len("RESULT "):])


@pytest.fixture(params=PYTHONS or [None], ids=lambda p: Path(p).parent.parent.name if p else "none")
def python(request):
    return request.param


def test_the_build_with_numbas_wheels_installs_them_and_compiles_the_march(python, extension_zip_with_numba,
                                                                         tmp_path):
    result = run_scenario(python, "compiled_march", extension_zip_with_numba, tmp_path, compiled=True)
    assert result["render"] == result["compiled_update"] == result["update"] == "ok", result
    assert result["first_compiled"] is False       # a fresh install's compile: not waited for
    assert result["set_up"] is True and result["compiled_report"] is True, result
    assert result["same_bits"] is True and result["reused"] is False, result
    own_numba = subprocess.run([python, "-c", "import numba"], capture_output=True).returncode == 0
    if not own_numba:                # Blender's Python lacks numba: the extension's wheels brought it
        assert Path(result["numba"]).is_relative_to(tmp_path), result["numba"]


def test_extension_zip_passes_blenders_validator_and_installs(python, extension_zip, tmp_path):
    result = run_scenario(python, "errors", extension_zip, tmp_path)
    assert result["enabled"] is True


def test_the_engine_is_installed_once_from_the_extensions_wheel(python, extension_zip, tmp_path):
    """The zip carries the engine as a wheel and no copy inside the add-on: Blender installs it in
    the extension's site-packages (under this test's profile), and it is the one `ssdo_addon`."""
    with zipfile.ZipFile(extension_zip) as archive:
        names = archive.namelist()
    assert not [name for name in names if name.startswith("ssdo_addon/")]
    assert [name for name in names if name.startswith("wheels/ssdo_addon-")]
    result = run_scenario(python, "errors", extension_zip, tmp_path)
    assert result["engine_names"] == ["ssdo_addon"], result
    assert Path(result["engine_file"]).is_relative_to(tmp_path), result["engine_file"]


def test_render_on_every_sample_scene(python, extension_zip, tmp_path):
    result = run_scenario(python, "render", extension_zip, tmp_path)
    for name, scene in result["scenes"].items():
        assert scene["run"] == "ok", (name, scene["run"])
        assert scene["restored"] and scene["restored_after_reruns"], name
        assert scene["renders"] == 1, name
        for layer, stats in scene["images"].items():
            assert stats is not None and stats["size"] == [64, 48] and stats["finite"], (name, layer)
        assert scene["images"]["SSDO AO"]["min"] < 0.9, name         # something occludes in every scene
        assert scene["compositor"]["group"] and scene["compositor"]["wired"], name
        # Kernel-only changes and a second Render SSDO reuse the cached passes...
        assert scene["update"] == "ok" and scene["render_again"] == "ok", name
        assert scene["renders_after_reruns"] == 1, name
        # ...and running again does not duplicate nodes.
        assert scene["compositor_again"] == scene["compositor"], name
    # Auto Context: the Cornell box is held whole by the frame (no context), the ground runs past it
    assert "no context view" in result["scenes"]["cornell_box"]["report"], result["scenes"]["cornell_box"]["report"]
    assert "context render" in result["scenes"]["object_on_ground"]["report"]
    cornell = result["scenes"]["cornell_box"]["images"]
    assert cornell["SSDO Direct"]["max"] == 0.0                          # black world: no world light
    indirect_mean = cornell["SSDO Indirect"]["mean"]
    assert indirect_mean[0] > indirect_mean[1]                           # the red wall outweighs the green
    outdoor = result["scenes"]["outdoor_sky"]
    assert "world: traced by the engine" in outdoor["report"]
    assert outdoor["images"]["SSDO Direct"]["max"] == 0.0                # traced: the sky is in the render...
    lit = outdoor["images"]["SSDO Lit"]["mean"]
    assert lit[2] > lit[0] > 0                                           # ...and in the lit image, blue-white
    assert outdoor["screen"] == "ok" and "world: screen space, uniform" in outdoor["screen_report"]
    sky = outdoor["screen_direct"]["mean"]
    assert sky[2] > sky[0] > 0                                           # screen space: SSDO Direct holds it


def test_scene_edits_invalidate_the_cache_and_kernel_changes_do_not(python, extension_zip, tmp_path):
    result = run_scenario(python, "cache", extension_zip, tmp_path)
    assert result["first"] == "ok" and result["kernel_change"] == "ok"
    assert "changed since the last SSDO render" in result["update_after_edit"]
    assert result["render_after_edit"] == "ok" and result["renders"] == 1
    assert "changed since the last SSDO render" in result["update_after_frame_change"]
    for name, outcome in result["edits"].items():                   # hide, re-material, re-light
        assert "changed since the last SSDO render" in outcome, (name, outcome)


def test_world_edits_reach_the_cached_renders_only_when_they_change_its_light(python, extension_zip, tmp_path):
    """The world's edits are judged by its key (world_fingerprint), not by the depsgraph's update
    of its node tree, which came with every one of them: before, a moved node re-rendered too."""
    result = run_scenario(python, "world_edits", extension_zip, tmp_path)
    assert result["first"] == "ok", result
    assert result["edits"]["moved node"] == "ok", result
    for name in ("camera visibility", "strength"):
        assert "changed since the last SSDO render" in result["edits"][name], (name, result)


def test_an_edit_between_the_modal_runs_stages_makes_the_cache_stale(python, extension_zip, tmp_path):
    result = run_scenario(python, "edit_between_stages", extension_zip, tmp_path)
    assert not result["dirty_after_plain_run"] and result["update_after_plain_run"] == "ok"   # ours: no edit
    assert result["dirty_after_edit"], result
    assert "changed since the last SSDO render" in result["update_after_edit"]
    assert result["render_after_edit"] == "ok" and result["renders"] == 1
    assert result["lit_changed"] > 0.01, result                 # the Tall Block is gone from the lighting
    assert result["cancelled_at"] == "Lighting" and result["restored_after_cancel"]
    assert not result["dirty_after_cancel"]
    # the UI's run: the kernel on a worker thread, the timer's steps come back while it runs
    assert result["thread_lighting_steps"] >= 2 and result["thread_same_bits"], result
    assert result["thread_cancelled"] and result["thread_restored"] and result["thread_cancel_seconds"] < 5, result


def test_a_failure_mid_run_restores_every_setting(python, extension_zip, tmp_path):
    result = run_scenario(python, "failure", extension_zip, tmp_path)
    assert result["run"] != "ok"
    assert result["before"] == result["after"]
    assert result["images_failed_run"] != "ok" and result["after_images_failed"] == [], result
    assert result["published_run"] == "ok", result
    assert [Path(name).suffix for name in result["published"]] == [".exr", ".png"], result   # nothing staged left


def test_clear_errors_for_scenes_ssdo_cannot_light(python, extension_zip, tmp_path):
    result = run_scenario(python, "errors", extension_zip, tmp_path)
    assert "has no active camera" in result["no_camera"]
    assert "panoramic" in result["panoramic"]
    assert "nothing is visible" in result["nothing_visible"]
    assert "cannot create output folder" in result["unwritable"] and result["unwritable_restored"]
    assert result["unwritable_renders"] == 0                         # refused before any render
    assert "Traceback" not in result["unwritable"]
    assert "Output path is empty" in result["empty_output"] and result["empty_output_renders"] == 0
    assert "which is not saved yet" in result["unsaved_output"], result["unsaved_output"]


def test_a_non_uniform_world_is_baked_once(python, extension_zip, tmp_path):
    result = run_scenario(python, "world_bake", extension_zip, tmp_path)
    assert result["first"] == "ok" and "world: screen space, baked map" in result["first_report"]
    assert result["second"] == "ok" and "world: screen space, cached map" in result["second_report"]
    assert result["direct"]["finite"] and result["direct"]["max"] > 0


def test_the_world_map_is_baked_again_after_any_edit_of_its_light_and_only_then(python, extension_zip, tmp_path):
    result = run_scenario(python, "world_fingerprint", extension_zip, tmp_path)
    assert not any(result["layout_changes_key"].values()), result["layout_changes_key"]
    unseen = [name for name, changed in result["light_changes_key"].items() if not changed]
    assert not unseen, unseen
    assert "world: screen space, baked map" in result["first_report"]
    assert "world: screen space, cached map" in result["moved_report"]          # a node moved: no bake
    assert "world: screen space, baked map" in result["brighter_report"]
    # stops 20x brighter: the world's share of SSDO Lit grows (0.40 -> 1.24 with bpy 4.5 and 5.3)
    assert result["brighter_lit_mean"] > 2 * result["lit_mean"], result


def test_apply_on_render_writes_every_animation_frame(python, extension_zip, tmp_path):
    result = run_scenario(python, "animation", extension_zip, tmp_path)
    assert result["frames"] == ["ssdo_0001.exr", "ssdo_0001.png", "ssdo_0002.exr", "ssdo_0002.png"]
    assert result["restored"] and result["leftover_capture_nodes"] == []
    assert {"ViewLayer.SSDO Direct.R", "ViewLayer.SSDO Indirect.R", "ViewLayer.SSDO AO.X",
            "ViewLayer.SSDO Lit.R", "ViewLayer.SSDO Combined.A"} <= set(result["channels"])
    assert not any(".Position." in n for n in result["channels"])     # passes only when asked
    assert result["has_camera"]
    assert result["compression"] == "piz"                               # the panel's EXR Codec
    assert 0 <= result["ao_range"][0] < result["ao_range"][1] <= 1


def test_apply_on_render_over_an_animation_finishes_frames_with_their_shot_and_a_moving_crate_alone(
        python, extension_zip, tmp_path):
    result = run_scenario(python, "animation_shot", extension_zip, tmp_path)
    frames = [f"ssdo_000{f}.{ext}" for f in (1, 2, 3) for ext in ("exr", "png")]
    assert result["files_3"] == result["files_0"] == frames and result["restored_3"] and result["restored_0"]
    # the crate slides on its own (the Vector pass says so): its light is its own frame's, to the bit
    assert result["crate_pixels"] > 10 and result["crate_difference"] == 0.0, result
    # the still room took its neighbours' light (measured 1-3 % on the mean)
    assert result["room_difference"] > 1e-3, result


def test_the_pass_renders_black_world_is_black_and_its_light_denoised(python, extension_zip, tmp_path):
    result = run_scenario(python, "black_world", extension_zip, tmp_path)
    assert result["swapped_vs_lamps_only"] < 1e-6        # the world swapped out = a world that gives nothing
    assert result["world_share"] > 0.05                  # and the world does light this scene when kept
    # the pass light denoised: nearer a converged (512-sample) pass than the raw one at 4 samples
    assert result["error_denoised"] < 0.7 * result["error_raw"], result
    assert not result["user_output_written"] and result["nodes_restored"] and result["left_in_folder"] == []


def test_apply_on_render_lights_each_frame_once_with_its_own_layers(python, extension_zip, tmp_path):
    result = run_scenario(python, "apply_on_render", extension_zip, tmp_path)
    assert max(result["errors"]) < 1e-3, result["errors"]       # frame N's files hold frame N
    assert min(result["lagged"]) > 1e-2, result["lagged"]       # (a one-frame lag would show)
    assert result["pngs"] == ["ssdo_0001.png", "ssdo_0002.png", "ssdo_0003.png"]
    # as the one-shot's; Blender 5 in -b renders none inside the job (handlers/frame_context.py)
    assert result["context_attributes"] == [None if result["blender_5"] else 25.0] * 3, result["context_attributes"]
    assert result["group_before"]["wired"] and result["group_after"] == result["group_before"]
    assert 0.95 < result["world_ratio"] < 1.5, result["world_ratio"]   # twice would be about 2


def test_passes_told_what_it_got_lights_both_pass_renders_alike(python, extension_zip, tmp_path):
    result = run_scenario(python, "lighting_statement", extension_zip, tmp_path)
    assert result["TRACED_code"] == result["SCREEN_code"] == 0
    assert result["TRACED_bit_identical"] and result["SCREEN_bit_identical"]   # Render SSDO == passes
    # and the finished frame, background and all, from what the file carries
    assert result["TRACED_combined_max_difference"] == 0.0 and result["SCREEN_combined_max_difference"] == 0.0, result
    assert result["traced_vs_screen"] < 0.1, result                   # the same image, two world lights
    assert result["told_wrong_vs_traced"] > 2 * result["traced_vs_screen"], result   # the world twice


def test_guard_band_renders_wider_and_crops_back_to_the_frame(python, extension_zip, tmp_path):
    result = run_scenario(python, "guard_band", extension_zip, tmp_path)
    assert result["run"] == "ok" and result["restored"]
    assert result["guarded"]["size"] == result["plain"]["size"] == [64, 48]
    assert result["guarded"]["finite"]
    # Same frame, same scene: the mean visibility moves a little (edges), not a lot.
    assert abs(result["guarded"]["mean"][0] - result["plain"]["mean"][0]) < 0.05
    assert result["guarded"]["mean"] != result["plain"]["mean"]
    assert result["albedo_difference"] < 1e-3          # cropped back onto exactly the same pixels


def test_apply_on_render_subtracts_the_renders_bounce_denoised_as_its_image(python, extension_zip, tmp_path):
    rough = run_scenario(python, "denoised_indirect", extension_zip, tmp_path)["roughness"]
    assert rough["denoised SSDO Combined"] < 0.7 * rough["raw SSDO Combined"], rough
    assert rough["denoised SSDO Combined"] < 1.5 * rough["denoised Combined"], rough


def test_an_eevee_render_passes_the_ssdo_group_unchanged(python, extension_zip, tmp_path):
    result = run_scenario(python, "eevee_composite", extension_zip, tmp_path)
    assert result["cycles_muted"] is False and result["cycles_again_muted"] is False, result
    assert result["eevee_muted"] is True and result["eevee_muted_after_render_ssdo"] is True, result
    assert result["users_mute_kept"] is True


def test_the_group_takes_every_input_from_the_view_layer_lit_last(python, extension_zip, tmp_path):
    """Render SSDO from a second view layer rewired only the bounce inputs: F12 composited the
    first layer's image and albedo with the second's bounce."""
    result = run_scenario(python, "compositor_view_layers", extension_zip, tmp_path)
    assert result["first"] == result["second"] == result["again"] == "ok", result
    for key, layer in (("sources_first", "ViewLayer"), ("sources_second", "Second"), ("sources_again", "ViewLayer")):
        sources = result[key]
        for name in ("Image", "Diffuse Color", "Diffuse Indirect"):
            assert sources[name]["layers"] == [layer], (key, name, sources)
        assert sources["SSDO Indirect"] == {"layers": [], "from": "SSDO SSDO Indirect"}, (key, sources)
    assert result["nodes_added"] == 1 and result["wired"], result        # the second layer's Render Layers


def test_the_group_goes_right_after_the_render_before_the_users_grading(python, extension_zip, tmp_path):
    """An Invert the user wires after Render SSDO (or before the group, as an earlier version
    left it) keeps working: Render Layers -> SSDO -> Invert -> output, and the composite is
    exactly 1 - the composite with the Invert muted, which holds SSDO's bounce."""
    result = run_scenario(python, "compositor_user_nodes", extension_zip, tmp_path)
    assert result["first"] == result["second"] == result["third"] == result["old_layout"] == "ok", result
    for key in ("chain_after_user_invert", "chain_after_old_layout"):
        assert result[key] == ["User Invert", "SSDO Group", "Render Layers"], result
    assert result["links_added_by_rerun"] == 0, result
    assert result["ssdo_in_plain"] > 1e-3 and 0.05 < result["plain_mean"] < 0.95, result
    assert result["inverted_vs_one_minus_plain"] < 1e-5, result


def test_apply_on_render_keeps_a_compositor_the_user_switched_off_inert(python, extension_zip, tmp_path):
    """The capture turns compositing on for its File Output node; the user's own nodes stay muted
    meanwhile. Before: they ran with it (their File Output wrote its file; 4.x with use_nodes off
    wrote the Invert's frame, 0.72 off) and 4.x's use_nodes stayed on after the job."""
    result = run_scenario(python, "apply_compositing_off", extension_zip, tmp_path)
    for switch in result["switches"]:
        assert result[f"{switch} user_files"] == [], (switch, result)
        assert result[f"{switch} ssdo_files"] == ["ssdo_0001.exr", "ssdo_0001.png"], (switch, result)
        assert result[f"{switch} frame_difference"] == 0.0, (switch, result)
        assert result[f"{switch} frame_mean"] > 0.5, (switch, result)          # the render, not inverted
        assert result[f"{switch} restored False"] and result[f"{switch} restored True"], (switch, result)
        assert result[f"{switch} use_nodes_back"], (switch, result)


def test_the_context_view_lines_up_with_the_frame_and_lights_it_from_beyond(python, extension_zip, tmp_path):
    result = run_scenario(python, "context_view", extension_zip, tmp_path)
    assert result["plain"] == result["context"] == result["update"] == result["half"] == "ok", result
    assert result["auto"] == "ok" and "Auto Context: " in result["auto_report"], result["auto_report"]
    assert "a 25 % context view" in result["auto_report"] and "context render" in result["auto_report"]
    assert result["restored"]
    assert "context view: 129x97" in result["context_report"], result["context_report"]  # 65x49 + 32, 24 a side
    assert "context render" in result["context_report"]
    assert result["context_attribute"] == 50.0          # the EXR says it was lit with a context view
    assert result["relit"] == 0 and result["relit_identical"] == {"SSDO Indirect": True, "SSDO Combined": True}
    assert result["pass_renders_for_the_context"] == 0          # the frame's passes were kept
    assert "context render" not in result["update_report"]     # and the context view too
    assert "context view: 65x49" in result["half_report"], result["half_report"]       # 33x25 + 16, 12
    assert result["half_indirect"]["finite"]
    # the street and the facades' feet get light from the upper floors the frame does not show
    assert result["context_indirect"][0] > 1.05 * result["plain_indirect"][0], result


def test_calibrate_fits_radius_bounce_and_thickness_and_lowers_the_error(python, extension_zip, tmp_path):
    result = run_scenario(python, "calibrate", extension_zip, tmp_path)
    assert result["run"] == "ok" and result["restored"]
    assert (result["radius"], result["bounce"]) != (0.1, 0.5)
    assert f"thickness {result['start_thickness']:.3g} -> {result['thickness']:.3g}" in result["report"]
    before, after = (float(x) for x in result["report"].split("error ")[1].split(" (")[0].split(" -> "))
    assert after < before


def test_calibrate_at_the_users_bounces_does_better_on_a_view_it_was_not_fitted_on(python, extension_zip,
                                                                                   tmp_path):
    """The fit's reference has the settings' own four bounces (it had one, and kept the default or
    fitted it darker); on a view it never saw, against a render with those bounces, it is better."""
    result = run_scenario(python, "calibrate_held_out", extension_zip, tmp_path)
    assert result["run"] == "ok"
    assert result["calibrated_error"] < result["default_error"], result    # the one-bounce fit: no change


def test_calibrate_fits_the_whole_frame_whatever_the_render_border(python, extension_zip, tmp_path):
    result = run_scenario(python, "calibrate_border", extension_zip, tmp_path)
    assert result["runs"] == {"none": "ok", "cropped": "ok", "uncropped": "ok"}, result["runs"]
    assert all(result["restored"].values()), result["restored"]
    # the same reference and passes: the same fit (before, cropped failed on shapes and uncropped
    # fitted the border's pixels alone: radius 0.125, bounce 0.5 instead of 4, 1)
    assert result["fits"]["cropped"] == result["fits"]["none"] == result["fits"]["uncropped"], result["fits"]


def test_render_ssdo_under_stereo_3d_lights_the_cameras_own_view(python, extension_zip, tmp_path):
    result = run_scenario(python, "stereo", extension_zip, tmp_path)
    assert result["stereo"] == "ok" and result["mono"] == "ok", result      # before: the pass file's name
    assert result["restored"]                                               # Stereo 3D back on
    assert "Stereo 3D: lit the camera's own view" in result["stereo_report"]
    assert "Stereo 3D" not in result["mono_report"]
    assert result["lit_mean"] > 0 and result["lit_stereo_vs_mono"] == 0.0  # the same view, the same bits


def test_the_addons_own_renders_leave_the_indirect_denoise_unmuted(python, extension_zip, tmp_path):
    result = run_scenario(python, "own_renders_keep_the_mutes", extension_zip, tmp_path)
    assert (result["render"], result["calibrate"], result["render_without_compositor"]) == ("ok",) * 3, result
    # Cycles' denoiser on: the Indirect Denoise runs (before, Calibrate's undenoised reference muted it)
    assert not any(result["muted"].values()), result["muted"]


def test_a_static_camera_gives_identical_frames(python, extension_zip, tmp_path):
    result = run_scenario(python, "static_frames", extension_zip, tmp_path)
    assert result["frames"] == ["Object_on_Ground_0001.exr", "Object_on_Ground_0002.exr"]
    assert result["identical"] and result["context_channels"] > 0


@pytest.mark.skipif(os.environ.get("SSDO_EEVEE_TESTS", "1") == "0", reason="SSDO_EEVEE_TESTS=0")
def test_an_eevee_animation_in_background_mode_lights_every_frame(python, extension_zip, tmp_path):
    """`blender -b -a` of an Eevee scene with Apply on Render: Blender 5.3 segfaulted on frame 2
    once a handler had rendered the world traced apart inside the job; the frames' renders now
    wait for the job's end there (handlers/main_thread.py)."""
    result = run_scenario(python, "eevee_animation", extension_zip, tmp_path)
    assert result["files"] == ["ssdo_0001.exr", "ssdo_0001.png", "ssdo_0002.exr", "ssdo_0002.png"], result
    assert result["context_attributes"] == [None if result["blender_5"] else 25.0] * 2, result


def test_the_interfaces_timer_runs_handed_over_steps_in_order_one_per_tick(python, extension_zip, tmp_path):
    """Render handlers hand every change of Blender data to the main thread; the timer that runs
    them must keep their order, survive a failing step and stop when the queue is empty."""
    result = run_scenario(python, "main_thread_queue", extension_zip, tmp_path)
    assert result["ran"] == ["first", "failing", "renders", "last"], result
    assert result["ticks"] == [0.0, 0.0, 0.0, None] and result["pending"] == 0, result


def test_the_pass_file_is_uncompressed_and_holds_only_what_is_read(python, extension_zip, tmp_path):
    result = run_scenario(python, "pass_file", extension_zip, tmp_path)
    assert set(result["compression"]) == {"none"}
    written = " ".join(result["channels"])
    # Combined is there whatever the view layer says (Blender always writes it); nothing else unread
    assert "Combined" in written
    assert not any(word in written for word in ("Mist", "DiffInd", "Diffuse Indirect")), written
    assert "Position" in written and "Norm" in written
    assert "GlossCol" in written or "Glossy Color" in written, written
    assert 0.01 < result["glossy_share"] < 0.3, result       # Principled's specular layer: a few per cent
    assert result["glossy_share_without_caustics"] == 0.0, result      # Reflective Caustics off: as Cycles
    assert result["mask_pixels"] > 0
    assert result["user_passes_back"] is True


def test_eevee_renders_the_passes_and_cycles_the_worlds_light_beside_them(python, extension_zip, tmp_path):
    """One tiny Eevee run per Blender: software GL takes ~20 s even at 32x24 here. The default world
    light (auto) takes the world out of Eevee's passes and has Cycles trace it alone beside them,
    so the window-lit room is as bright as with Cycles' passes (in screen space the sky came in
    through every wall out of view: 1.7x the truth's mean at 160x120)."""
    result = run_scenario(python, "eevee", extension_zip, tmp_path, timeout=900)
    assert result["run"] == "ok" and result["restored"]
    assert result["pass_engine"] == "SCENE" and "passes: Eevee" in result["report"], result["report"]
    assert result["cycles_run"] == "ok" and "passes: Cycles" in result["cycles_report"]    # not the cache
    assert result["ao"]["finite"] and result["ao"]["min"] < 1.0
    assert result["world_light"] == "AUTO" and "world: traced by Cycles beside Eevee's lamps" in result["report"]
    assert 0.8 < result["eevee_mean"] / result["cycles_mean"] < 1.25, result
    # F12 with Apply on Render: the same frame as Render SSDO's (the world hidden from Eevee's
    # surfaces and traced by Cycles after the frame), where Eevee's own frame is several times too
    # bright (5.7x on 5.3: Apply on Render that left it unchanged fails the ratio below)
    assert result["apply_restored"] and result["apply_pngs"] == ["ssdo_0001.exr", "ssdo_0001.png"], result
    # after the frame: Cycles traces the world apart and renders Auto Context's view around it
    if result["apply_blender_5"]:      # in -b: the world's trace once the job has ended, no context view
        assert result["apply_rendered"][1:] == ["SSDO World Light"] and result["apply_context"] is None, result
    else:
        assert result["apply_rendered"][1:] == ["SSDO World Light", "SSDO Context View"], result
        assert result["apply_context"] == 25.0, result
    assert all(name.startswith("Render Result") for name in result["apply_new_images"]), result
    assert 0.9 < result["apply_mean"] / result["eevee_mean"] < 1.1, result
    # Auto Context: the ground runs on past the frame's border, seen by the object's sides
    assert result["context_view"] == 0.0 and "Auto Context: " in result["report"], result["report"]
    assert "a 25 % context view" in result["report"] and "context render" in result["report"]


def test_command_line_render_writes_frames_and_previews(python, tmp_path):
    """`python -m ssdo_blender render` from the source tree, as the README runs it; it leaves
    nothing behind in the temp directory (its passes, Blender's session folder)."""
    out, temp = tmp_path / "out", tmp_path / "temp"
    temp.mkdir()
    completed = subprocess.run([python, "-m", "ssdo_blender", "render", "sample_blends/cornell_box.blend",
                                "--out", str(out), "--frames", "1", "--samples", "4"],
                               cwd=ROOT, capture_output=True, text=True, timeout=600,
                               env=dict(os.environ, TMPDIR=str(temp)))
    assert completed.returncode == 0, completed.stderr[-3000:]
    assert sorted(p.name for p in out.iterdir()) == ["Cornell_Box_0001.exr", "Cornell_Box_0001.png"]
    assert list(temp.iterdir()) == []
    missing = subprocess.run([python, "-m", "ssdo_blender", "render", "nowhere.blend", "--out", str(tmp_path)],
                             cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    assert "Fra:" not in completed.stdout + completed.stderr             # Blender's own lines need --verbose


def test_an_eevee_pass_render_from_the_command_line_prints_only_the_add_ons_lines(python, tmp_path):
    """Without --verbose the render command shows its own lines alone: Eevee's GPU set-up printed
    three harmless `EGL Error` lines to stderr on these machines."""
    completed = subprocess.run([python, "-m", "ssdo_blender", "render", "sample_blends/cornell_box.blend",
                                "--out", str(tmp_path / "out"), "--pass-engine", "eevee", "--pass-samples", "1",
                                "--no-filtered-frame"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stderr[-3000:]
    assert [line for line in completed.stderr.splitlines() if not line.startswith("ssdo: ")] == [], completed.stderr
    assert "EGL" not in completed.stdout


def test_a_frame_too_large_for_this_machine_is_refused_before_any_render(python, tmp_path):
    """10000 % of 1920x1080 typed for 100 %: one line with the size and the memory it needs, exit
    code 2, nothing rendered or written (it used to render for minutes, filling the temp folder)."""
    huge = tmp_path / "huge.blend"
    made = subprocess.run([python, "-c", "import bpy, sys; bpy.ops.wm.open_mainfile(filepath=sys.argv[1]); "
                                         "bpy.context.scene.render.resolution_percentage = 10000; "
                                         "bpy.ops.wm.save_as_mainfile(filepath=sys.argv[2])",
                           str(ROOT / "sample_blends" / "cornell_box.blend"), str(huge)],
                          capture_output=True, text=True, timeout=300)
    assert made.returncode == 0, made.stderr[-2000:]
    out, temp = tmp_path / "out", tmp_path / "temp"
    temp.mkdir()
    start = time.monotonic()
    completed = subprocess.run([python, "-m", "ssdo_blender", "render", str(huge), "--out", str(out)], cwd=ROOT,
                               capture_output=True, text=True, timeout=300, env=dict(os.environ, TMPDIR=str(temp)))
    assert completed.returncode == 2, completed.stderr[-3000:]
    errors = [line for line in completed.stderr.splitlines() if line.startswith("ssdo: error")]
    assert len(errors) == 1 and "of memory" in errors[0] and "x" in errors[0], completed.stderr[-2000:]
    assert time.monotonic() - start < 120          # Blender's start and the scene's opening, no render
    assert not out.exists() or list(out.iterdir()) == []
    assert list(temp.iterdir()) == []


def test_the_composite_swaps_the_renders_bounce_for_ssdos(python, extension_zip, tmp_path):
    """F12 after Render SSDO on a 4-bounce room: never brighter than the render (the old group
    added SSDO's bounce on top: 1.18x), SSDO's bounce is in it, and it is nearer the render than
    the 0-bounce render is; with 0 bounces, the composite is the render plus SSDO's bounce."""
    result = run_scenario(python, "compositor_replaces", extension_zip, tmp_path)
    assert result["run"] == "ok" and "switched on the diffuse color, diffuse indirect and normal" in result["report"]
    assert result["brightness"] <= 1.03, result
    assert result["changed"] > 1e-3, result                                  # not the render unchanged
    assert result["error_composite"] <= 0.7 * result["error_no_bounce"], result
    # the same bounce, times that render's filtered albedo rather than the pass render's exact one
    assert result["added_mean"] > 0 and result["added_vs_bounce"] < 0.15, result


def test_cycles_light_passes_are_light_per_covered_area_at_edges(python, extension_zip, tmp_path):
    """What the finished frame's swap stands on (frame.py): measured on the street canyon (bpy
    4.5 and 5.3 alike), an edge's Color x (Direct + Indirect) is 0.94 of its image and a covered
    pixel's 0.92, at a mean edge alpha of 0.46; light passes scaled by coverage would give about
    0.46 x that (the rest of each image is light that is not diffuse)."""
    result = run_scenario(python, "pass_algebra_at_edges", extension_zip, tmp_path)
    assert result["edge_pixels"] > 50 and 0.3 < result["edge_alpha"] < 0.7, result
    assert abs(result["edge_share"] - result["covered_share"]) < 0.1, result
    assert result["edge_share"] > 0.8, result


def test_the_finished_frames_png_is_blenders_own_under_the_view_transform(python, extension_zip, tmp_path):
    result = run_scenario(python, "frame_png", extension_zip, tmp_path)
    for name in ("agx", "standard_look"):
        case = result[name]
        assert case["run"] == "ok" and case["cli_code"] == 0, case
        assert case["report"].endswith(f"wrote {tmp_path / name}.exr and {name}.png"), case["report"]   # both named
        assert case["addon_vs_blender"] <= 2.0 and case["cli_vs_blender"] <= 2.0, case   # of 255, on average
        assert case["plain_srgb_vs_blender"] > 10.0, case       # and the view transform is not plain sRGB
    # a transparent frame's partly covered pixels: straight colour, as Blender saves them (the
    # command line's light rounded to half first: at most one code apart)
    assert result["transparent"]["partial_pixels"] > 2000
    assert result["transparent"]["largest_code_difference"] <= 1, result["transparent"]
    assert result["transparent"]["agx_mean_code_difference"] <= 2.0, result["transparent"]


def test_the_finished_frame_keeps_the_background_and_smooth_edges(python, extension_zip, tmp_path):
    """Measured at 64x48 on the object on the ground (bpy 4.5): band 0.028 traced, 0.044 screen
    space, 0.122 from the pass render alone, Cycles' own 16 samples 0.015; interior 0.050 (SSDO's
    one bounce against the reference's four: the band's error is mostly that, not aliasing)."""
    result = run_scenario(python, "frame_background", extension_zip, tmp_path)
    for choice in ("TRACED", "SCREEN"):
        entry = result[choice]
        assert entry["run"] == "ok", entry
        assert entry["background"] < 0.05, entry               # the render's own sky, in either world mode
        assert entry["band"] < 0.5 * result["aliased_band"], result     # the filtered frame smooths the edges
        assert entry["band"] < 4.0 * result["own_band"], result
    assert result["band_pixels"] > 50


def test_apply_on_render_numbers_each_finished_frame(python, extension_zip, tmp_path):
    result = run_scenario(python, "apply_on_render_frames", extension_zip, tmp_path)
    assert result["files"] == [f"shot{f:04d}.{ext}" for f in (1, 2, 3) for ext in ("exr", "png")]
    assert result["report"].startswith("Apply on Render: 3 frame(s) lit (1-3); the last written to ") and \
        result["report"].endswith("shot0003.exr and its PNG"), result["report"]        # Last Run: not empty
    assert result["has_combined"] and result["indirect_max"] > 0
    assert result["group"]["wired"]                            # wired back after the job
    # the UI's re-composite at the job's end: runs once (a timer returning None), keeps the mute,
    # and a scene closed meanwhile is no error
    assert result["recomposite_returns"] is None and result["recomposite_kept_mute"]
    assert result["recomposite_missing_scene"] is None
    nodes = result["group"]["nodes"]                            # set up twice: nothing doubled
    assert not any(".00" in name for name in nodes) and "SSDO Indirect Denoised" in nodes, nodes
    # and the next composite of the last frame (the UI runs it at once) is that frame's finished
    # frame, the render's noisy bounce swapped out denoised as its image was (to half floats)
    assert result["composite_vs_finished"] < 0.002 < 0.01 < result["render_vs_finished"], result


def test_apply_on_render_with_a_render_border_cropped_and_not(python, extension_zip, tmp_path):
    """A border cropped to itself renders a smaller image: its frame is lit with the camera of that
    window (it stopped the job before: "the camera is for 48x36 pixels but the passes are 26x18")."""
    result = run_scenario(python, "apply_on_render_border", extension_zip, tmp_path)
    assert result["files_False"] == ["border_full_0001.exr", "border_full_0001.png"], result
    assert result["files_True"] == ["border_crop_0001.exr", "border_crop_0001.png"], result
    assert result["shape_False"] == [36, 48, 4] and result["shape_True"] == [18, 26, 4]
    assert result["finite_True"] and result["indirect_max_True"] > 0.05       # SSDO's bounce is in it
    assert result["projection_error_True"] < 0.01 and result["projection_error_False"] < 0.01, result
    # the render's own image, the same pixels: only SSDO's bounce differs (past the cropped frame's
    # edge the floor runs on; past the uncropped border there is nothing)
    assert result["crop_vs_window_SSDO Combined"] < 0.15, result


def test_a_stereo_exr_is_lit_a_view_at_a_time_with_each_eyes_camera(python, extension_zip, tmp_path):
    """Before: `passes` of Blender's multi-view EXR said it had no Position pass (its channels are
    named `ViewLayer.Position.left.X`), and `camera` wrote the mono camera only."""
    result = run_scenario(python, "stereo_exr_by_view", extension_zip, tmp_path)
    assert result["no_view_code"] == 2, result                      # which view: the user says
    assert "left, right" in result["unknown_view_error"], result
    for view in ("left", "right"):
        assert result[f"{view}_by_{view}_code"] == 0, result
        # the eye's own camera puts that view's positions on their pixels (edges aside) ...
        assert result[f"{view}_by_{view}_error"] < 0.05, result
    # ... the other eye's misses them by pixels; and the two views are lit apart
    assert result["left_by_right_error"] > 1.0 and result["left_vs_right"] > 0.05, result


def test_apply_on_render_under_stereo_3d_lights_each_eye_with_its_own_camera(python, extension_zip, tmp_path):
    """Before: the capture wrote ssdo_capture_0001_L.exr and _R.exr, the add-on looked for
    ssdo_capture_0001.exr and the job failed (exit code 2 in the background)."""
    result = run_scenario(python, "apply_on_render_stereo", extension_zip, tmp_path)
    names = lambda frames: [f"ssdo_{f:04d}_{eye}.{ext}" for f in frames for eye in "LR" for ext in ("exr", "png")]
    for job, frames in (("still", (1,)), ("animation", (1, 2))):
        entry = result[job]
        assert entry["files"] == names(frames) and entry["restored"], (job, entry)
        for frame in frames:
            for eye in "LR":
                lit = entry[f"ssdo_{frame:04d}_{eye}"]
                assert lit["finite"] and lit["indirect_max"] > 0.1 and lit["vs_render"] > 0.01, (job, eye, lit)
                # each eye's camera puts its positions on their pixels (0.0005 px: half floats) ...
                assert lit["projection_error"] < 0.01, (job, eye, lit)
        # ... and the other eye's misses them by pixels (6.8 off-axis, 7.5 toe-in, 0.3 apart)
        assert entry["left_by_right_camera"] > 2.0 and entry["left_vs_right"] > 0.05, (job, entry)


def test_apply_on_render_lights_every_view_layer_rendered(python, extension_zip, tmp_path):
    """Before: only the first view layer was captured and lit, into ssdo_####.exr."""
    result = run_scenario(python, "apply_on_render_view_layers", extension_zip, tmp_path)
    assert result["files"] == [f"ssdo_{f:04d}_{layer}.{ext}" for f in (1, 2) for layer in ("Second_Layer", "ViewLayer")
                               for ext in ("exr", "png")], result["files"]
    assert result["restored"] and result["leftover_capture_nodes"] == []
    for frame in (1, 2):
        for layer in ("Second_Layer", "ViewLayer"):
            lit = result[f"ssdo_{frame:04d}_{layer}"]
            assert lit["finite"] and lit["indirect_max"] > 0.1 and lit["vs_render"] > 0.01 and lit["projection_error"] < 0.01
        red, plain = (result[f"ssdo_{frame:04d}_{layer}"]["albedo_mean"] for layer in ("Second_Layer", "ViewLayer"))
        assert red[0] > 10 * red[1] and plain[0] < 1.5 * plain[1], (red, plain)     # each from its own passes
    assert result["layer_vs_layer"] > 0.1
    # after the job the group and the SSDO images are the first layer's
    assert result["group_layers"] == ["ViewLayer"] and result["images_albedo"][0] < 1.5 * result["images_albedo"][1]
    assert result["clash"] == "'Second Layer' and 'Second.Layer'"      # would write the same files: refused


def test_render_ssdo_with_a_cropped_render_border(python, extension_zip, tmp_path):
    """Render SSDO lights the whole frame and keeps the border's window: SSDO's images are the size
    of the cropped render, the whole frame's layers there to the bit, and F12 composites them on
    the cropped render's own pixels (the whole frame's images in it would be misplaced)."""
    result = run_scenario(python, "render_border", extension_zip, tmp_path)
    assert result["whole"] == "ok" and result["cropped"] == "ok", result
    assert "cropped to the render border (26x18)" in result["report"]
    assert result["sizes"] == {"SSDO Indirect": [26, 18], "SSDO Combined": [26, 18]}
    assert result["window_vs_whole"] == 0.0
    assert result["composite_shape"] == [18, 26, 4]
    assert 1e-3 < result["changed"] and result["brightness"] <= 1.03, result
    assert result["swap_vs_bounce_correlation"] > 0.2, result
    assert result["relit"] == 0 and result["relit_size"] == [18, 26, 3], result    # `passes` re-lights its EXR


def test_apply_on_render_that_cannot_write_stops_the_job(python, extension_zip, tmp_path):
    completed = subprocess.run([python, str(SCENARIOS), "apply_on_render_unwritable", str(extension_zip),
                                str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert completed.returncode == 2, completed.stdout[-2000:] + completed.stderr[-2000:]
    lines = [l for l in completed.stdout.splitlines() if l.startswith("SSDO: error:")]
    assert len(lines) == 1 and "cannot write" in lines[0], completed.stdout[-2000:]
    assert "RENDERED ANYWAY" not in completed.stdout and "Traceback" not in completed.stdout + completed.stderr
    assert not any(p.name.startswith("render_") for p in tmp_path.iterdir())


def test_another_files_passes_never_come_back(python, extension_zip, tmp_path):
    result = run_scenario(python, "two_files", extension_zip, tmp_path)
    assert result["first"] == "ok" and result["second"] == "ok"
    assert result["cache_after_open"] == 0                        # File > Open cleared it
    assert result["renders"] == 1 and "passes: cached" not in result["report"]
    assert result["ao_changed"] > 0.05                             # the hidden block's shadow is gone
    assert "Render SSDO first" in result["rerun_without_cache"]  # Re-run Kernel is greyed out, with why


def test_no_memory_leak_line_at_exit(python, extension_zip, tmp_path):
    """Blender 4.5 leaks a File Output input slot that is removed (`layer_slots.clear()`, also in
    plain bpy without the add-on): the add-on keeps the node's own first slot instead."""
    completed = subprocess.run([python, str(SCENARIOS), "clean_exit", str(extension_zip), str(tmp_path)],
                               cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert '"render": "ok"' in completed.stdout and '"calibrate": "ok"' in completed.stdout, completed.stdout[-2000:]
    assert "Not freed memory" not in completed.stdout + completed.stderr


def test_the_panels_properties_are_made_from_the_declarations(python, extension_zip, tmp_path):
    result = run_scenario(python, "declared_properties", extension_zip, tmp_path)
    for name, declared in result["declared"].items():
        made = result["properties"][name]
        assert made["label"] == declared["label"], name
        assert made["default"] == declared["default"] or abs(made["default"] - declared["default"]) < 1e-6, name
    assert result["threads_preference"]
    assert result["whole_frame"] == [4.0, False, 0.0, 2.5]      # the Whole Frame toggle over Reach
    # Beyond the Frame: one choice over Guard Band, Context View and Auto Context, each share kept
    assert result["beyond_frame"] == [["OFF", 0.0, 0.0, False], ["CONTEXT", 0.0, 25.0, False],
                                      ["CONTEXT", 0.0, 40.0, False], ["GUARD", 10.0, 0.0, False],
                                      ["CONTEXT", 0.0, 40.0, False], ["AUTO", 0.0, 0.0, True]], result["beyond_frame"]
    assert {"SSDO_PT_render", "SSDO_PT_estimator", "SSDO_PT_passes", "SSDO_PT_output", "SSDO_PT_last_run",
            "SSDO_PT_presets"} <= set(result["panels"])
    assert result["default_run"] == "ok" and not result["default_ao_image"]
    assert "skipped: AO not asked" in result["default_report"], result["default_report"]
    what, where, took = result["default_summary"]           # the Last Run panel's three lines
    assert what.startswith("Finished frame: ") and where.startswith("Into SSDO's images") and took.endswith(")")
    assert "SSDO_PT_last_run_details" in result["panels"]
    assert result["preview_preset"] == {"samples": 2, "resolution": "QUARTER", "filtered_frame": False}


def test_each_scene_composites_its_own_ssdo_images(python, extension_zip, tmp_path):
    """Render SSDO in a second scene leaves the first scene's F12 composite as it was, to the bit."""
    result = run_scenario(python, "two_scenes", extension_zip, tmp_path)
    assert result["a_run"] == result["b_run"] == result["a_again"] == "ok", result
    assert result["a_after_b"] == 0.0, result
    if "a_tree_kept" in result:                                 # 5.x: B had composited with A's group
        assert result["a_tree_kept"] and result["b_note"] and result["b_tree"].endswith(" (B)"), result
    assert "SSDO Combined" in result["a_images"] and "SSDO Combined (B)" in result["b_images"], result
    assert all(name.endswith(" (B)") for name in result["b_images"]), result
    assert not any(name.endswith(")") for name in result["a_images"]), result      # A's run again made no new ones
    assert result["reads"] == ["SSDO Bounce", "SSDO Bounce (B)"], result
    assert result["b_bounce_differs"] > 1e-3, result          # B lit other surfaces
    # a scene's long name (cut in the image's on 4.x): its images are found again, none made anew
    assert result["long_run"] == "ok" and result["images_after_long_runs"][0] == result["images_after_long_runs"][1]
