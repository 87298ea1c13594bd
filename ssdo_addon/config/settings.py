"""Kernel parameters, validated once so the kernel itself can trust them."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from ..base.parallel import available_cores
from ..errors import SSDOInputError
from .declaration import NOWHERE, field_option, setting

MIN_SAMPLES, MAX_SAMPLES = 1, 256
MIN_RADIUS, MAX_RADIUS = 1e-6, 1e6
# radius 0: the Bitmask slices reach the frame's border, so every surface on screen can shadow and
# light every other; light has no range in nature, and a fixed one in scene units cut the street
# canyon's bounce across a 6 m street (the point estimators need a radius to place their samples).
WHOLE_FRAME = 0.0
MAX_BOUNCE = 1e3
MAX_STEPS = 64
MAX_DIFFUSE_BOUNCES = 4
# The names the CLI and the panel give them.
RESOLUTION_NAMES = {"auto": 0, "full": 1, "half": 2, "quarter": 4}


def resolution_name(resolution: int) -> str:
    """'auto', 'full', 'half' or 'quarter' for a resolution setting or trace factor."""
    return next(name for name, value in RESOLUTION_NAMES.items() if value == resolution)
MAX_SMOOTHING = 5
# The pass render's settings (the panel's Passes, `render --pass-samples/--guard-band`).
MAX_PASS_SAMPLES = 4096
MAX_GUARD_BAND = 50.0
MAX_CONTEXT_VIEW = 200.0


@dataclass(frozen=True)
class SSDOSettings:
    """What the SSDO kernel is asked to compute, each field declared once with its label, help and
    limits (declaration.setting): the panel, both commands and the farm template are made from
    them (options.py), and `validated` checks them. The defaults are the benchmark's choice
    (docs/benchmark.md); the estimators themselves are described in docs/how-it-works.md.

    radius: r_max in scene units; 0 (the default), the whole frame: Bitmask slices march to the
        frame's border (Classic and Marched need a radius).
    bounce: a factor on the sender area A_s = pi r_max^2 / N (Classic) or on the gathered light
        (Marched, Bitmask), 1 being physical there; 0 switches the indirect term off (and skips its work).
    thickness: scene units along the view; 0 means infinitely thick, as in the paper.
    resolution: stored as the trace factor (1 full, 2 half, 4 quarter; 0 auto, the coarsest of
        those grids with at least 120 rows), named as RESOLUTION_NAMES spells it.
    """

    mode: str = setting("bitmask", "enum", "Method", "How the light is found: Bitmask, the default, is the most "
                                                     "accurate", choices=(
        ("classic", "Classic", "The original paper's method: points within Reach; fast, the least accurate"),
        ("marched", "Marched", "Marches each direction to the first surface within Reach"),
        ("bitmask", "Bitmask", "Marches slices of the view: every surface in view shadows and lights the others")))
    # 3 slices: at 2 the flat-shaded torus of the benchmark's object scene kept 4.1% seed-to-seed
    # noise in SSDO Indirect (the normal-guided filter averages little on facets), at 3, 2.4%.
    samples: int = setting(3, "int", "Directions", "Directions traced per pixel: more is smoother and slower",
                           minimum=MIN_SAMPLES, maximum=MAX_SAMPLES, soft_maximum=64)
    radius: float = setting(WHOLE_FRAME, "float", "Reach", "How far light and shadow reach, in scene units; 0 "
                                                           "reaches the whole frame (Bitmask only)",
                            minimum=0.0, maximum=MAX_RADIUS, soft_maximum=20.0, unit="LENGTH")
    bounce: float = setting(1.0, "float", "Bounce Strength", "Strength of the bounced light, 1 being physical; 0 "
                                                             "turns it off",
                            minimum=0.0, maximum=MAX_BOUNCE, soft_maximum=4.0)
    # 4, as Cycles' default: the finished frame replaces the render's diffuse bounces with these,
    # and Bitmask applies each one past the first to the one march's claims (transport.py), a few
    # per cent of the lighting each; Marched marches again per bounce at a quarter of the steps,
    # Classic runs a whole pass per bounce (its cost grows with them).
    diffuse_bounces: int = setting(MAX_DIFFUSE_BOUNCES, "int", "Bounces",
                                   "How many times light bounces between the surfaces in view (one without a Diffuse "
                                   "Color pass)",
                                   minimum=1, maximum=MAX_DIFFUSE_BOUNCES)
    steps: int = setting(36, "int", "Steps", "Steps along each direction: more finds thinner objects and costs more "
                                             "(not Classic)", minimum=1, maximum=MAX_STEPS)
    thickness: float = setting(0.6, "float", "Thickness", "How deep each surface is taken to be: light passes behind "
                                                          "thinner objects; 0 is solid",
                              minimum=0.0, soft_maximum=10.0, unit="LENGTH")
    resolution: int = setting(0, "enum", "Trace Resolution", "Trace the light on a coarser grid and refine it along "
                                                             "the image's edges", stored=RESOLUTION_NAMES, choices=(
        ("auto", "Auto", "The coarsest of the grids below with at least 120 rows"),
        ("full", "Full", "Trace every pixel"),
        ("half", "Half", "Trace one pixel in 2x2"),
        ("quarter", "Quarter", "Trace one pixel in 4x4")))
    denoise: bool = setting(True, "bool", "Denoise Lighting", "Smooth SSDO's noise along surfaces; off shows the raw "
                                                              "estimate")
    smoothing: int = setting(3, "int", "Smoothing", "How far Denoise Lighting smooths, each level twice as far as "
                                                    "the one before",
                             minimum=0, maximum=MAX_SMOOTHING, active_when=("denoise",))
    seed: int = setting(0, "int", "Noise Seed", "The noise pattern's seed: the same seed gives the same image",
                        minimum=0)
    pattern_size: int = setting(4, "int", "Pattern Size", "Side of the interleaved-sampling tile: "
                                                          "pattern_size^2 direction sets", minimum=1, maximum=8,
                                surfaces=NOWHERE)
    threads: int = setting(0, "int", "Threads", "Worker processes for the kernel; 0: one per CPU core of this "
                                                "machine. The image is the same for any number",
                           minimum=0, maximum=1024, surfaces=frozenset({"passes", "preferences"}))
    # Reaching the whole frame (radius 0), Bitmask takes the surface seen at the frame's border to
    # continue past it, flat (bitmask.py); False only to measure what that brings.
    continue_past_border: bool = setting(True, "bool", "Continue Past Border", "Take the surface at the "
                                                                                "frame's border to continue "
                                                                                "past it, flat",
                                         surfaces=NOWHERE)
    # Bitmask takes consecutive samples on one surface (one plane, or two planes meeting between
    # them) to cover the directions between them too (bitmask_surfaces.connect_samples); False only to measure it.
    connect_surfaces: bool = setting(True, "bool", "Connect Surfaces", "Take consecutive samples on one "
                                                                      "surface to cover the directions "
                                                                      "between them",
                                     surfaces=NOWHERE)
    # What a sender seen from behind sends (estimators/hidden_side.py): "fitted", its visible side's
    # light scaled by the frame's fitted dependence on orientation; "black" and "visible" are the
    # alternatives measured against it (python -m bench.context_view --hidden-sides).
    # More bounces send each bounce's light along the claims of one march (estimators/transport.py),
    # about 66 bytes per traced pixel x slice: above this many (a context view's cells included),
    # about 1.1 GB, each bounce is a march of its own instead, to about the same light. Under it:
    # the default to 8K, the Final preset to 1440p and at 4K without its context view.
    claims_limit: int = setting(1 << 24, "int", "Claims Limit", "Traced pixels x slices up to which more "
                                                                "bounces are sent along one march's claims",
                                minimum=0, maximum=1 << 40, surfaces=NOWHERE)
    hidden_side: str = setting("fitted", "enum", "Hidden Side", "What a surface seen from behind sends",
                               choices=(("fitted", "Fitted", "Its visible side's light, scaled by how the "
                                                             "frame's light depends on orientation"),
                                        ("black", "Black", "Nothing"),
                                        ("visible", "Visible", "Its visible side's light")),
                               surfaces=NOWHERE)

    def validated(self) -> "SSDOSettings":
        """Return self after checking every field, or raise SSDOInputError naming the bad one."""
        if _is_real(self.radius) and self.radius < 0:
            raise SSDOInputError(f"radius must be 0 (the whole frame) or between {MIN_RADIUS:g} and "
                                 f"{MAX_RADIUS:g} scene units, got {self.radius!r}")
        for declared in fields(self):
            field_option(declared).check(getattr(self, declared.name))
        if 0.0 < self.radius < MIN_RADIUS:
            raise SSDOInputError(f"radius must be 0 (the whole frame) or between {MIN_RADIUS:g} and "
                                 f"{MAX_RADIUS:g} scene units, got {self.radius!r}")
        if self.radius == WHOLE_FRAME and self.mode != "bitmask":
            raise SSDOInputError(f"radius 0 (the whole frame) needs mode bitmask; mode {self.mode} places its "
                                 f"samples within a radius: give one in scene units (for example 4)")
        return self

    @property
    def worker_count(self) -> int:
        """threads, or 0: the cores this process may run on (a container's or a farm slot's share)."""
        return self.threads or available_cores()

    @property
    def sender_area(self) -> float:
        """A_s = pi r_max^2 / N, scaled by the bounce strength: the patch each occluder stands for."""
        return math.pi * self.radius ** 2 / self.samples * self.bounce

    def with_(self, **changes) -> "SSDOSettings":
        return replace(self, **changes).validated()


def declared_options() -> tuple:
    """The Option of every SSDOSettings field, in declaration order."""
    return tuple(field_option(declared) for declared in fields(SSDOSettings))


MODES = next(option for option in declared_options() if option.name == "mode").values


# More frames than this in one request is no render job (a million at one a second is 12 days).
MAX_FRAMES = 1_000_000
# Blender's frame numbers run from -MAX_FRAME to MAX_FRAME (MAXFRAME in DNA_scene_types.h);
# Scene.frame_set fails beyond them, after any frame before had been rendered.
MAX_FRAME = 1_048_574


def check_frame(frame: int, what: str) -> int:
    """`frame`, or an SSDOInputError naming `what` when Blender has no such frame."""
    if abs(frame) > MAX_FRAME:
        raise SSDOInputError(f"{what} {frame} is beyond Blender's frames ({-MAX_FRAME}..{MAX_FRAME})")
    return frame


def parse_frames(text) -> list[int] | None:
    """'7', '1-10', '1,3,5-7', '1-100:5' (OpenJD's range syntax) -> frame numbers; None -> None
    (the scene's current frame); '' is an error, not a silent current frame. Frames may be
    negative ('-5--1'), as Blender allows, within its range (check_frame)."""
    if text is None:
        return None
    if not str(text).strip():
        raise SSDOInputError("--frames is empty: give frames such as 5, 1-10, 1-100:5 or 1,3,5-7, or leave it out "
                             "for the scene's current frame")
    import re

    frames = []
    for part in str(text).split(","):
        match = re.fullmatch(r"\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*(?::\s*(\d+)\s*)?)?", part)
        if match is None:
            raise SSDOInputError(f"frames must look like 5, 1-10, 1-100:5 or 1,3,5-7, got {text!r}")
        first, last, step = match.group(1), match.group(2), match.group(3)
        if last is None:
            frames.append(check_frame(int(first), f"frame in {text!r}:"))
            continue
        first, last, step = (check_frame(int(first), f"frame in {text!r}:"),
                             check_frame(int(last), f"frame in {text!r}:"), int(step or 1))
        if last < first:
            raise SSDOInputError(f"frames {part.strip()!r} ends before it starts (in {text!r})")
        if step < 1:
            raise SSDOInputError(f"frames {part.strip()!r}: the step must be at least 1 (in {text!r})")
        if (last - first) // step + 1 + len(frames) > MAX_FRAMES:
            raise SSDOInputError(f"frames {text!r} asks for more than {MAX_FRAMES:,} frames")
        frames.extend(range(first, last + 1, step))
    return list(dict.fromkeys(frames))


def _is_real(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
