"""One declaration per setting (ssdo_addon/options.py): every surface has every setting it should,
under the one name, and nothing in the bpy-free core reaches up into the Blender side."""

import dataclasses
import re
import shutil
import subprocess
import sys

from test_blender import ROOT

from ssdo_addon.commands.cli import build_parser
from ssdo_addon.config.settings import SSDOSettings
from ssdo_addon.options import KERNEL_DEFAULTS, OPTIONS, PANEL_SECTIONS
from ssdo_blender.commands.main import build_parser as build_blender_parser

sys.path.insert(0, str(ROOT / "farm"))
import declared_settings  # noqa: E402


def _flags(command: str) -> set:
    parser = build_parser() if command == "passes" else build_blender_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction").choices[command]
    return {flag for action in sub._actions for flag in action.option_strings}


def test_kernel_settings_are_the_settings_dataclass_with_its_defaults():
    fields = {field.name for field in dataclasses.fields(SSDOSettings)}
    for option in OPTIONS:
        if option.group == "kernel":
            assert option.name in fields, option.name
            if option.name != "resolution":               # declared by name ("auto"), stored as 0
                assert option.default == getattr(KERNEL_DEFAULTS, option.name), option.name


def test_both_commands_have_every_setting_declared_for_them_under_its_own_name():
    for command in ("passes", "render"):
        flags = _flags(command)
        for option in OPTIONS:
            if command in option.surfaces:
                assert option.flag in flags, (command, option.flag)
                if option.kind == "bool":
                    assert f"--no-{option.name.replace('_', '-')}" in flags, (command, option.name)
    assert "--pass-engine" in _flags("render") and "--denoise-passes" in _flags("render")


def test_the_farm_template_is_made_from_the_declarations():
    text = declared_settings.TEMPLATE.read_text()
    assert declared_settings.rewritten(text) == text, "run: python farm/declared_settings.py"
    for option in declared_settings.farm_options():
        assert f"- name: {option.farm_name}\n" in text, option.farm_name
        assert f"args+=({option.flag}" in text, option.flag


def test_the_farm_doc_names_every_parameter_of_both_templates():
    farm_doc = (ROOT / "docs" / "farm.md").read_text()
    for template in ("ssdo.openjd.yaml", "ssdo_passes.openjd.yaml"):
        text = (ROOT / "farm" / template).read_text()
        # the job parameters: the top-level list's names, before the job environments and steps
        parameters = re.split(r"\n(?:jobEnvironments|steps):", text)[0]
        names = re.findall(r"^  - name: (\w+)$", parameters, flags=re.MULTILINE)
        assert len(names) > 5, template
        assert [name for name in names if f"`{name}`" not in farm_doc] == [], template


def test_every_panel_setting_is_in_exactly_one_sub_panel():
    placed = [name for _, names in PANEL_SECTIONS for name in names]
    assert sorted(placed) == sorted(option.name for option in OPTIONS if "panel" in option.surfaces)


def test_the_core_imports_without_the_blender_side(tmp_path):
    """Every module of ssdo_addon, copied away from operators/ and panels/, imports without bpy."""
    shutil.copytree(ROOT / "ssdo_addon", tmp_path / "ssdo_addon", ignore=shutil.ignore_patterns("__pycache__"))
    script = ("import pkgutil, importlib, sys, ssdo_addon\n"
              "for m in pkgutil.iter_modules(ssdo_addon.__path__):\n"
              "    if m.name != '__main__': importlib.import_module('ssdo_addon.' + m.name)\n"
              "assert 'bpy' not in sys.modules, 'bpy imported'\n"
              "assert not any(n.startswith(('operators', 'panels', 'ssdo_blender', 'bl_ext', 'properties'))\n"
              "               for n in sys.modules), 'the Blender side imported'\n"
              "print('ok')")
    completed = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True)
    assert completed.stdout.strip() == "ok", completed.stderr[-3000:]


def test_the_shipped_presets_set_declared_settings_to_valid_values():
    from ssdo_addon.options import BY_NAME, PRESETS, check_values, kernel_settings

    for name, values in PRESETS.items():
        for setting, value in values.items():
            option = BY_NAME[setting]
            if option.kind == "enum":
                assert value in option.values, (name, setting)
        kernel_settings(values)                                   # raises on a bad kernel value
        check_values(values)


def test_the_core_points_render_and_camera_to_the_blender_side(capsys):
    from ssdo_addon.commands.cli import main

    for command in ("render", "camera"):
        assert main([command, "scene.blend"]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and f"python -m ssdo_blender {command}" in lines[0], lines


def test_a_kernel_setting_is_one_field_that_reaches_every_surface_it_names():
    """SSDOSettings' fields are the kernel's declarations: each one's Option is made from the field
    (name and default), validated by it, and on every surface it names (the panel's Estimator)."""
    import pytest

    from ssdo_addon.config.declaration import field_option
    from ssdo_addon.errors import SSDOInputError

    estimator = dict(PANEL_SECTIONS)["Estimator"]
    farm = {option.name for option in declared_settings.farm_options()}
    flags = {command: _flags(command) for command in ("passes", "render")}
    for field in dataclasses.fields(SSDOSettings):
        option = field_option(field)
        assert option is not None and option in OPTIONS, field.name
        assert ("panel" in option.surfaces) == (field.name in estimator), field.name
        assert ("farm" in option.surfaces) == (field.name in farm), field.name
        for command in ("passes", "render"):
            assert (command in option.surfaces) == (option.flag in flags[command]), (command, field.name)
    with pytest.raises(SSDOInputError, match="^steps must be an integer from 1 to 64, got 65$"):
        KERNEL_DEFAULTS.with_(steps=65)
    with pytest.raises(SSDOInputError, match="^denoise must be True or False, got 1$"):
        KERNEL_DEFAULTS.with_(denoise=1)
    with pytest.raises(SSDOInputError, match=r"^resolution must be one of 0 \(auto\), 1 \(full\), 2 \(half\), "
                                             r"4 \(quarter\), got 3$"):
        KERNEL_DEFAULTS.with_(resolution=3)


def test_the_pass_render_key_holds_every_pass_option_even_one_declared_later():
    """The add-on's cached pass renders are keyed on options.pass_render_values: a pass option
    added to the declarations changes the key with no list to update, so it never brings stale
    passes back; the context view's own options stay out (its render has its own key)."""
    from dataclasses import replace as replaced

    from ssdo_addon.options import BY_NAME, CONTEXT_VIEW_OPTIONS, OPTIONS, pass_render_values

    values = {option.name: option.default for option in OPTIONS}
    key = pass_render_values(values)
    assert {name for name, _ in key} == {option.name for option in OPTIONS if option.group == "passes"} \
        - set(CONTEXT_VIEW_OPTIONS)
    assert pass_render_values(dict(values, pass_samples=17)) != key
    assert pass_render_values(dict(values, context_view=25.0)) == key
    added = replaced(BY_NAME["pass_samples"], name="pass_bounces", default=2)
    with_added = OPTIONS + (added,)
    assert pass_render_values(dict(values, pass_bounces=2), with_added) != key
    assert pass_render_values(dict(values, pass_bounces=2), with_added) != \
        pass_render_values(dict(values, pass_bounces=3), with_added)


def test_every_panel_tooltip_is_one_sentence_and_the_docs_hold_the_rest():
    """A tooltip a user reads at a glance (one sentence, at most 120 characters, its choices too),
    and docs/blender.md's table names every panel setting by its label with the detail."""
    from ssdo_addon.options import BY_NAME

    table = (ROOT / "docs" / "blender.md").read_text().split("## The panel's settings", 1)[1]
    for option in OPTIONS:
        if "panel" not in option.surfaces:
            continue
        for text in (option.help,) + tuple(help_ for _, _, help_ in option.choices):
            assert len(text) <= 120 and ". " not in text and not text.endswith("."), (option.name, text)
        assert f"| **{option.label}** |" in table, option.label
        for need in option.active_when:
            assert need == "apply_on_render" or BY_NAME[need].kind == "bool", option.name
    assert BY_NAME["smoothing"].active_when == ("denoise",)
    # Apply on Render writes its frames' EXRs with or without the EXR setting
    assert BY_NAME["exr_codec"].active_when == BY_NAME["exr_passes"].active_when == ("output_exr", "apply_on_render")
