"""Every setting a user can set, declared once: its name, type, range, default, label, help and unit.

The panel's PropertyGroup (properties.py), the panel's rows (panels/), the options of `passes`
and `render` (cli.py) and the farm template's parameters (farm/ssdo.openjd.yaml, checked by
tests/test_options.py) are made from this table, so a setting has one name everywhere:
`pass_samples` is the property, `--pass-samples` the option, `PassSamples` the farm parameter,
"Pass Samples" the label. The kernel's settings are the SSDOSettings fields themselves
(settings.py): adding one is one field there, and it shows on every surface its declaration names
(the Estimator sub-panel lists every kernel setting the panel shows, in field order).
"""

from __future__ import annotations

from .config.declaration import PANEL, RENDERING, Option
from .config.settings import MAX_CONTEXT_VIEW, MAX_GUARD_BAND, MAX_PASS_SAMPLES, SSDOSettings, declared_options
from .files.exr_io import DEFAULT_EXR_CODEC, EXR_CODECS
from .lighting.recipe import DEFAULT_WORLD_LIGHT
from .shot.shot_path import DEFAULT_WINDOW

KERNEL_DEFAULTS = SSDOSettings()
# An EXR is written with the EXR setting on, and for every frame of Apply on Render.
EXR_WRITTEN = ("output_exr", "apply_on_render")

OPTIONS = declared_options() + (
    Option("world_light", "enum", DEFAULT_WORLD_LIGHT, "World Light",
           "Where the world's own light on the scene comes from", "passes", choices=(
               ("auto", "Auto", "Traced: by Cycles' pass render, or by Cycles beside Eevee's"),
               ("traced", "Traced", "The world's light traced with exact shadows (beside Eevee's passes by Cycles); "
                                    "SSDO adds the bounce"),
               ("screen", "Screen Space", "SSDO brings the world's light in screen space: no sky noise, but nothing "
                                          "off screen shadows")),
           surfaces=RENDERING),
    Option("pass_engine", "enum", "scene", "Pass Engine", "The engine that renders the passes SSDO reads",
           # (the choices' order is the files': a .blend stores an enum by its position)
           "passes", choices=(("cycles", "Cycles", "Render the passes with Cycles (CPU or GPU)"),
                              ("eevee", "Eevee", "Render the passes with Eevee (fast on a GPU)"),
                              ("scene", "Scene's", "The scene's own engine: Eevee's passes for an Eevee scene, "
                                                   "Cycles' for any other")),
           surfaces=RENDERING),
    Option("pass_samples", "int", 16, "Pass Samples", "Samples of the pass render's light: more gives a cleaner "
                                                      "bounce and takes longer",
           "passes", minimum=1, maximum=MAX_PASS_SAMPLES, soft_maximum=256, surfaces=RENDERING),
    Option("denoise_passes", "bool", True, "Denoise Render", "Denoise the Cycles pass render's light, so few samples "
                                                             "give clean shadows",
           "passes", surfaces=RENDERING),
    Option("filtered_frame", "bool", True, "Frame Render",
           "Render the frame once more as the scene sets it, for smooth edges, glossy and transparency",
           "passes", surfaces=RENDERING),
    Option("guard_band", "float", 0.0, "Guard Band", "Render the passes with a border of this share around the "
                                                     "frame, so what lies just outside it counts",
           "passes", minimum=0.0, maximum=MAX_GUARD_BAND, soft_maximum=25.0, unit="PERCENTAGE", surfaces=RENDERING),
    Option("context_view", "float", 0.0, "Context View",
           "Also render a coarse view this share wider on every side, so what lies beyond the frame lights and "
           "shadows it",
           "passes", minimum=0.0, maximum=MAX_CONTEXT_VIEW, soft_maximum=100.0, unit="PERCENTAGE",
           surfaces=RENDERING),
    Option("auto_context", "bool", True, "Auto Context",
           "With no Guard Band or Context View set, render a 25 % context view where surfaces run on past the frame",
           "passes", surfaces=RENDERING),
    Option("ao_layer", "bool", False, "AO Layer", "Also write SSDO AO, plain ambient occlusion, for comparison or "
                                                  "compositing", "output"),
    Option("exr_passes", "bool", False, "EXR Passes",
           "Also carry the passes in the EXR, so that it can be lit again (larger, slower to write)", "output",
           active_when=EXR_WRITTEN),
    Option("exr_codec", "enum", DEFAULT_EXR_CODEC, "EXR Codec", "How the EXR is compressed", "output",
           choices=EXR_CODECS, active_when=EXR_WRITTEN),
    Option("output_compositor", "bool", True, "Compositor", "Add or update the SSDO node group in the compositor, "
                                                            "wired to the output", "output", surfaces=PANEL),
    Option("shot_window", "int", DEFAULT_WINDOW, "Shot Window",
           "Frames either side whose view of the same surfaces each frame's light is averaged with; 0 lights each "
           "frame alone", "shot",
           minimum=0, maximum=16, surfaces=RENDERING),
    Option("output_exr", "bool", False, "EXR", "Write a multilayer EXR (the layers, the finished frame, the camera) "
                                               "and the finished frame's PNG",
           "output", surfaces=PANEL),
)

BY_NAME = {option.name: option for option in OPTIONS}
# The pass options that only the context view's render reads (its own cache key holds them).
CONTEXT_VIEW_OPTIONS = ("context_view", "auto_context")


def pass_render_values(values: dict, options=OPTIONS) -> tuple:
    """(name, value) of every option the pass render reads, in declaration order, from {name:
    value}: every "passes" option but the context view's. The add-on's cache of pass renders is
    keyed on it, so an option declared tomorrow reaches the key without anyone listing it."""
    return tuple((option.name, values[option.name]) for option in options
                 if option.group == "passes" and option.name not in CONTEXT_VIEW_OPTIONS)


def check_values(values: dict) -> None:
    """Each given value (as the commands spell it; None: not given) checked against its declaration."""
    for name, value in values.items():
        option = BY_NAME[name]
        if value is not None:
            option.check(option.stored[value] if option.stored else value)


def kernel_settings(values: dict, base: SSDOSettings | None = None) -> SSDOSettings:
    """SSDOSettings from {option name: value as the commands spell it} (missing: `base`'s), validated."""
    given = {}
    for name, value in values.items():
        option = BY_NAME[name]
        if option.group != "kernel" or value is None:
            continue
        given[name] = option.stored[value] if option.stored else value
    return (base or KERNEL_DEFAULTS).with_(**given)

# The panel's sub-panels and their rows, in order (panels/render_panel.py draws them; every
# panel setting is in exactly one, tests/test_options.py checks).
PANEL_SECTIONS = (
    ("Estimator", tuple(option.name for option in declared_options() if "panel" in option.surfaces)),
    ("Passes", ("world_light", "pass_engine", "pass_samples", "denoise_passes", "filtered_frame", "guard_band",
                "context_view", "auto_context")),
    ("Animation", ("shot_window",)),
    ("Output", ("output_compositor", "output_exr", "exr_codec", "exr_passes", "ao_layer")),
)

# Presets shipped with the add-on (the panel's preset menu; users add their own there too):
# {name: {setting: value as the commands spell it}}. Settings left out keep their value.
PRESETS = {
    "Preview": {"samples": 2, "resolution": "quarter", "smoothing": 3, "pass_samples": 4,
                "denoise_passes": False, "filtered_frame": False},
    "Final": {"samples": 6, "resolution": "half", "smoothing": 2, "pass_samples": 64,
              "denoise_passes": True, "filtered_frame": True, "context_view": 25.0},
    # the context view: walls and facades beyond the frame shadow Eevee's screen-space sky
    # (bench/results/context_view_eevee.md: the window-lit room 0.63 -> 0.26 at 25 %)
    "Eevee": {"pass_engine": "eevee", "world_light": "auto", "pass_samples": 16, "filtered_frame": True,
              "context_view": 25.0},
}
