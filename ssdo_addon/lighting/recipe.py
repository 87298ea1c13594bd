"""One lighting recipe: passes, and a statement of what they hold, in; the SSDO layers and the lit
diffuse image out. Every caller (Render SSDO, Apply on Render, Calibrate, `passes`, the benchmark)
lights through `light_passes`, so the same passes and settings give the same bits on every path.

Every light is counted once. The statement that decides how is `PassContents.direct_has_world`:

- True (Blender's normal render; Apply on Render; the add-on's pass render with world light
  "traced"): Diffuse Direct already holds the world's light with ray-traced shadows, and every
  sender's radiance (Diffuse Direct x Diffuse Color + Emission) already holds the world it
  passes on. SSDO then adds the bounce only: SSDO Direct is zero and no world map is needed.
- False (the add-on's black-world pass render, world light "screen"): Diffuse Direct holds the
  lamps alone, so SSDO Direct brings the world with per-direction screen-space visibility, and
  senders pass on that world light too (the kernel's albedo pre-pass).

The lit image, the `SSDO Lit` layer, is the same sum either way:
    Diffuse Direct x Diffuse Color + Emission + (SSDO Direct + SSDO Indirect) x Diffuse Color.

The finished frame, `SSDO Combined`, is the render's whole image with its diffuse bounce SSDO's
(finished_frame.py); `finish` makes it from the render that holds the frame, on every path.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..base.parallel import over_row_bands
from ..config.settings import resolution_name
from ..errors import SSDOInputError
from ..files.passes import FrameSource
from ..scene.environment import UniformEnvironment
from .compute import compute_ssdo
from .edge_coverage import narrow_beside
from .finished_frame import finished_frame, world_background

WORLD_LIGHTS = ("traced", "screen")
# What a user chooses: one of WORLD_LIGHTS, or "auto": traced, with either pass engine (the
# benchmark, docs/how-it-works.md "World light"). Cycles traces the world's light with exact
# shadows in its own pass render and wins on every scene once its sky shadows are denoised. Eevee's
# Diffuse Light holds the world probe's light with no sky shadows, and SSDO's screen-space world
# light lets the sky through every wall no view holds (a window-lit room 1.7x the truth's mean),
# so with Eevee's passes Cycles traces the world's light alone beside them (no lamp, no bounce:
# pipeline/pass_render.py), 0.40 -> 0.13 in that room, under no GI's 0.25.
WORLD_LIGHT_CHOICES = ("auto",) + WORLD_LIGHTS
DEFAULT_WORLD_LIGHT = "auto"
AUTO_WORLD_LIGHT = {"CYCLES": "traced", "EEVEE": "traced"}
BLACK = UniformEnvironment((0.0, 0.0, 0.0))


@dataclass(frozen=True)
class PassContents:
    """What a set of passes already holds; stated by whoever rendered them, never guessed."""

    direct_has_world: bool

    @property
    def world_light(self) -> str:
        """Where the world's direct light comes from for passes like these."""
        return "traced" if self.direct_has_world else "screen"

    @classmethod
    def for_world_light(cls, world_light: str, engine: str = "CYCLES") -> "PassContents":
        """What the add-on's own pass render with `engine` ("CYCLES" or "EEVEE") holds for a
        world-light choice (one of WORLD_LIGHT_CHOICES)."""
        if world_light not in WORLD_LIGHT_CHOICES:
            raise SSDOInputError(f"world light must be one of {', '.join(WORLD_LIGHT_CHOICES)}, got {world_light!r}")
        if world_light == "auto":
            if engine not in AUTO_WORLD_LIGHT:
                raise SSDOInputError(f"pass engine must be one of {', '.join(AUTO_WORLD_LIGHT)}, got {engine!r}")
            world_light = AUTO_WORLD_LIGHT[engine]
        return cls(direct_has_world=world_light == "traced")


NORMAL_RENDER = PassContents(direct_has_world=True)
BLACK_WORLD_RENDER = PassContents(direct_has_world=False)

# Auto Context renders a context view of AUTO_CONTEXT_VIEW where at least AUTO_CONTEXT_CONTINUING
# of the frame's hemisphere leaves the frame over a surface that runs on past its border
# (beyond_frame.continuing_share). What a context view changes grows with that share: about twice
# it on the sample scenes (the object on the ground, 0.020: 4 % less error with Eevee's passes;
# the streets, the window-lit room and city_block, 0.18-0.30: 10-50 %). Below 1 % it can change
# the frame by about 2 % at most, and none is rendered: a space the frame holds whole, as the
# Cornell box (0.009, no change at all). bench/results/context_view.md, eevee_frames.md.
AUTO_CONTEXT_VIEW = 25.0
AUTO_CONTEXT_CONTINUING = 0.01


def context_share(context_view: float, auto_context: bool, continuing: float | None = None) -> float:
    """The context view's share for a run: the setting's; with Auto Context and none set,
    AUTO_CONTEXT_VIEW where the frame's continuing share (beyond_frame.py) is at least
    AUTO_CONTEXT_CONTINUING, none where it is less or was not measured (None)."""
    if context_view > 0 or not auto_context or continuing is None:
        return float(context_view)
    return AUTO_CONTEXT_VIEW if continuing >= AUTO_CONTEXT_CONTINUING else 0.0


@dataclass
class Lighting:
    """The layers of one frame, (H, W, 3) / (H, W) float32, row 0 at the top, always finite.

    direct, indirect: light before albedo (Blender's light-pass convention); ao: visibility (None
    when it was not asked for);
    lit: the finished diffuse image (`SSDO Lit`); world_light: "traced" or "screen";
    combined: (H, W, 4) the finished frame (`SSDO Combined`, see finish), frame_note which it was.
    """

    direct: np.ndarray
    indirect: np.ndarray
    ao: np.ndarray
    lit: np.ndarray
    world_light: str
    stats: dict = field(default_factory=dict)
    combined: np.ndarray | None = None
    frame_note: str = ""

    def layers(self) -> dict:
        """The layers as the EXRs name them."""
        layers = {"SSDO Direct": self.direct, "SSDO Indirect": self.indirect, "SSDO AO": self.ao,
                  "SSDO Lit": self.lit}
        if self.ao is None:             # not asked for: not computed, not written
            del layers["SSDO AO"]
        if self.combined is not None:
            layers["SSDO Combined"] = self.combined
        return layers


def light_passes(passes, camera, settings, contents: PassContents, environment=None,
                 progress=None, frame="passes", ao: bool = True, reuse: bool = False, context=None) -> Lighting:
    """Light `passes` (a passes.RenderPasses) seen by `camera` with `settings` (SSDOSettings).

    environment: the world light (UniformEnvironment, EquirectEnvironment or an RGB triple);
    read only when the passes hold no world light (contents.direct_has_world False).
    frame: what the finished frame is made from: "passes" (their own Combined, if they have one),
    a passes.FrameSource, or None for no finished frame (a caller that crops and finishes later).
    ao: whether the SSDO AO layer is wanted; when not, it is not computed and Lighting.ao is None. reuse: a frame
    whose passes equal the previous reuse call's gets its layers back (compute_ssdo's). context: a
    context.ContextView around the frame, rendered with the same recipe (compute_ssdo's).
    What was skipped is in stats["skipped"] (strings for the summary line's "skipped: ...").
    """
    if contents.direct_has_world:
        world = BLACK                         # the world is in Diffuse Direct and in the senders
    else:
        if environment is None:
            raise SSDOInputError("the passes hold no world light, so SSDO needs the world's: "
                                 "give a world colour or map")
        world = environment
    if frame == "passes":
        frame = passes.frame_source(world_in_image=contents.direct_has_world) or "diffuse"
    # the senders send what their diffuse and glossy sides reflect (passes.sent, passes.reflectance)
    result = compute_ssdo(passes.position, passes.normal, camera, radiance=passes.sent, mask=passes.mask,
                          environment=world, settings=settings, albedo=passes.reflectance, progress=progress, ao=ao,
                          reuse=reuse, context=context)
    lit = lit_image(passes, result.direct, result.indirect)
    stats = dict(result.stats, world_light=contents.world_light)
    lighting = Lighting(direct=result.direct, indirect=result.indirect, ao=result.ao if ao else None, lit=lit,
                        world_light=contents.world_light, stats=stats)
    if frame is not None:
        lighting = finish(lighting, frame if isinstance(frame, FrameSource) else None, passes.mask, camera,
                          world, passes)
    return lighting


def finish(lighting: Lighting, source: FrameSource | None, geometry, camera, environment=None,
           passes=None) -> Lighting:
    """`lighting` with its finished frame made from `source`, the render that holds the frame
    (finished_frame.finished_frame; None: the diffuse image). The world's radiance for the background is
    `environment`, used only when the source was rendered without the world. passes: the passes
    lit, whose surfaces a filtered frame's silhouette pixels are taken apart by (edge_coverage.py)."""
    background = None
    if source is not None and not source.shows_world and not source.film_transparent:
        background = world_background(camera, environment)
    narrow = narrow_beside(passes, source) if passes is not None else None
    made = finished_frame(source, lighting, geometry, background, narrow)
    return replace(lighting, combined=made.rgba, frame_note=made.note)


def trace_note(stats: dict) -> str:
    """How the light was traced, for the panel's report and the command line's summary."""
    if stats.get("traced") is False:
        return "not traced"
    note = f"traced at {resolution_name(stats['resolution'])} resolution"
    if stats.get("full_resolution_pixels"):
        note += f" ({stats['full_resolution_pixels']} thin-surface pixels at full)"
    return note


def skip_note(stats: dict) -> str:
    """What the frame did not need, for the summary line: "skipped: AO not asked, ..." or ""."""
    skipped = stats.get("skipped") or []
    return f"skipped: {', '.join(skipped)}" if skipped else ""


def lit_image(passes, direct, indirect) -> np.ndarray:
    """Diffuse Direct x Diffuse Color + Emission (the senders' radiance, `passes.radiance`) +
    (SSDO Direct + SSDO Indirect) x Diffuse Color; a missing Diffuse Color counts as white."""
    albedo, radiance = passes.diffuse_color, passes.radiance
    image = np.empty(np.shape(direct), np.float32)

    def lit(rows):                   # in blocks of rows on threads: no full-frame temporaries
        band = image[rows]
        np.add(direct[rows], indirect[rows], out=band)
        if albedo is not None:
            band *= albedo[rows]
        if radiance is not None:
            band += radiance[rows]
    over_row_bands(image.shape[0], lit)
    return image
