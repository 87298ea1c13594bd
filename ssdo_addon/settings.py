"""Kernel parameters, validated once so the kernel itself can trust them."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

from .errors import SSDOInputError

MIN_SAMPLES, MAX_SAMPLES = 1, 256
MIN_RADIUS, MAX_RADIUS = 1e-6, 1e6
# radius 0: the Bitmask slices reach the frame's border, so every surface on screen can shadow and
# light every other; light has no range in nature, and a fixed one in scene units cut the street
# canyon's bounce across a 6 m street (the point estimators need a radius to place their samples).
WHOLE_FRAME = 0.0
MAX_BOUNCE = 1e3
MAX_STEPS = 64
MODES = ("classic", "marched", "bitmask")
RESOLUTION_SETTINGS = (0, 1, 2, 4)
# The names the CLI and the panel give them.
RESOLUTION_NAMES = {"auto": 0, "full": 1, "half": 2, "quarter": 4}


def resolution_name(resolution: int) -> str:
    """'auto', 'full', 'half' or 'quarter' for a resolution setting or trace factor."""
    return next(name for name, value in RESOLUTION_NAMES.items() if value == resolution)
MAX_SMOOTHING = 5
# The pass render's settings (the panel's Passes, `render --pass-samples/--guard-band`).
MAX_PASS_SAMPLES = 4096
MAX_GUARD_BAND = 50.0


@dataclass(frozen=True)
class SSDOSettings:
    """What the SSDO kernel is asked to compute. The defaults are the benchmark's choice (docs/benchmark.md).

    samples: hemisphere directions N per pixel (1..256).
    radius: r_max, the longest sample step, in scene units (1e-6..1e6); 0 (the default), the
        whole frame: Bitmask slices march to the frame's border (Classic and Marched need a radius).
    bounce: strength of the indirect bounce: a factor on the sender area A_s = pi r_max^2 / N
        (Classic) or on the gathered light (Marched, Bitmask), 1 being physical there;
        0 switches the indirect term off (and skips its work).
    seed: seeds the sample pattern; the same seed gives bit-identical output.
    denoise: geometry-aware blur over the interleaved pattern, as in the paper; off gives
        the raw per-pixel estimate.
    pattern_size: side of the interleaved-sampling tile: pattern_size^2 direction sets.
    threads: worker processes; 0 means one per CPU core.
    mode: "classic", the paper's estimator (one point per direction, patch senders of area A_s);
        "marched": each direction is marched in `steps` steps out to r_max and its first hit is
        the sender, whose light arrives with the cosine-weighted estimator (no A_s heuristic); or
        "bitmask": `samples` screen-space slices, each marched both ways in `steps` steps, each
        sample shadowing and lighting a range of 32 equal-weight sectors (see bitmask.py).
    steps: march steps per direction (marched and bitmask modes); cost is linear in steps.
    thickness: how deep (scene units along the view) a surface is assumed to be; samples further
        behind it pass behind the object. 0 means infinitely thick, as in the paper.
    resolution: trace one pixel in resolution x resolution (1 full, 2 half, 4 quarter) and
        bring the layers back with a depth- and normal-aware upsampler (resolution.py); 0, auto,
        traces the coarsest of those grids with at least 120 rows (half at 320x240, quarter
        from 480 rows up).
    smoothing: levels of the edge-aware a-trous filter after the pattern blur (denoise.py),
        each doubling its footprint; 0 leaves the paper's blur alone. Only with denoise.
    continue_past_border: reaching the whole frame (radius 0), Bitmask takes the surface seen at
        the frame's border to continue past it, flat (bitmask.py); False only to measure what
        that brings (the benchmark, the analytic tests).
    """

    # 3 slices: at 2 the flat-shaded torus of the benchmark's object scene kept 4.1% seed-to-seed
    # noise in SSDO Indirect (the normal-guided filter averages little on facets), at 3, 2.4%.
    samples: int = 3
    radius: float = WHOLE_FRAME
    bounce: float = 1.0
    seed: int = 0
    denoise: bool = True
    pattern_size: int = 4
    threads: int = 0
    mode: str = "bitmask"
    steps: int = 36
    thickness: float = 0.6
    resolution: int = 0
    smoothing: int = 3
    continue_past_border: bool = True

    def validated(self) -> "SSDOSettings":
        """Return self after checking every field, or raise SSDOInputError naming the bad one."""
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) \
                or not MIN_SAMPLES <= self.samples <= MAX_SAMPLES:
            raise SSDOInputError(
                f"samples must be an integer from {MIN_SAMPLES} to {MAX_SAMPLES}, got {self.samples!r}")
        if not _is_real(self.radius) or not (self.radius == WHOLE_FRAME or MIN_RADIUS <= self.radius <= MAX_RADIUS):
            raise SSDOInputError(f"radius must be 0 (the whole frame) or between {MIN_RADIUS:g} and "
                                 f"{MAX_RADIUS:g} scene units, got {self.radius!r}")
        if not _is_real(self.bounce) or not 0.0 <= self.bounce <= MAX_BOUNCE:
            raise SSDOInputError(f"bounce must be a number from 0 to {MAX_BOUNCE:g}, got {self.bounce!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SSDOInputError(f"seed must be a non-negative integer, got {self.seed!r}")
        if not isinstance(self.pattern_size, int) or not 1 <= self.pattern_size <= 8:
            raise SSDOInputError(f"pattern_size must be an integer from 1 to 8, got {self.pattern_size!r}")
        if self.mode not in MODES:
            raise SSDOInputError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.radius == WHOLE_FRAME and self.mode != "bitmask":
            raise SSDOInputError(f"radius 0 (the whole frame) needs mode bitmask; mode {self.mode} places its "
                                 f"samples within a radius: give one in scene units (for example 4)")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or not 1 <= self.steps <= MAX_STEPS:
            raise SSDOInputError(f"steps must be an integer from 1 to {MAX_STEPS}, got {self.steps!r}")
        if not _is_real(self.thickness) or self.thickness < 0:
            raise SSDOInputError(f"thickness must be 0 (infinite) or a positive number, got {self.thickness!r}")
        if isinstance(self.resolution, bool) or self.resolution not in RESOLUTION_SETTINGS:
            raise SSDOInputError(f"resolution must be one of {', '.join(map(str, RESOLUTION_SETTINGS))} "
                                 f"(0 auto, 1 full, 2 half, 4 quarter), got {self.resolution!r}")
        if isinstance(self.smoothing, bool) or not isinstance(self.smoothing, int) \
                or not 0 <= self.smoothing <= MAX_SMOOTHING:
            raise SSDOInputError(f"smoothing must be an integer from 0 to {MAX_SMOOTHING}, got {self.smoothing!r}")
        if not isinstance(self.continue_past_border, bool):
            raise SSDOInputError(f"continue_past_border must be True or False, got {self.continue_past_border!r}")
        if not isinstance(self.threads, int) or self.threads < 0:
            raise SSDOInputError(f"threads must be 0 (all cores) or a positive integer, got {self.threads!r}")
        return self

    @property
    def worker_count(self) -> int:
        """threads, or 0: the cores this process may run on (a container's or a farm slot's share)."""
        if self.threads:
            return self.threads
        available = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
        return max(1, len(available) if available else (os.cpu_count() or 1))

    @property
    def sender_area(self) -> float:
        """A_s = pi r_max^2 / N, scaled by the bounce strength: the patch each occluder stands for."""
        return math.pi * self.radius ** 2 / self.samples * self.bounce

    def with_(self, **changes) -> "SSDOSettings":
        return replace(self, **changes).validated()


def check_pass_settings(samples=None, guard_band=None) -> None:
    """The pass render's settings, checked as the panel's limits state them; None = not given."""
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int)
                                or not 1 <= samples <= MAX_PASS_SAMPLES):
        raise SSDOInputError(f"pass samples must be an integer from 1 to {MAX_PASS_SAMPLES}, got {samples!r}")
    if guard_band is not None and (not _is_real(guard_band) or not 0.0 <= guard_band <= MAX_GUARD_BAND):
        raise SSDOInputError(f"guard band must be a percentage from 0 to {MAX_GUARD_BAND:g}, got {guard_band!r}")


# More frames than this in one request is no render job (a million at one a second is 12 days).
MAX_FRAMES = 1_000_000


def parse_frames(text) -> list[int] | None:
    """'7', '1-10', '1,3,5-7', '1-100:5' (OpenJD's range syntax) -> frame numbers; None or '' -> None
    (the scene's current frame). Frames may be negative ('-5--1'), as Blender allows."""
    if text is None or not str(text).strip():
        return None
    import re

    frames = []
    for part in str(text).split(","):
        match = re.fullmatch(r"\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*(?::\s*(\d+)\s*)?)?", part)
        if match is None:
            raise SSDOInputError(f"frames must look like 5, 1-10, 1-100:5 or 1,3,5-7, got {text!r}")
        first, last, step = match.group(1), match.group(2), match.group(3)
        if last is None:
            frames.append(int(first))
            continue
        first, last, step = int(first), int(last), int(step or 1)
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
