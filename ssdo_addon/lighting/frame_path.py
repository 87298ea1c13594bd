"""One frame, from its passes to what a user keeps, the same way for every entry point: the
`passes` command, Render SSDO, the `render` command (which runs Render SSDO's pipeline) and Apply
on Render. The Blender side hands over what only Blender knows (the passes it rendered, the
camera of the view, the frame it rendered, whether the film is transparent); here the frame is
lit, cut to what the render shows, finished, and described in the notes every caller reports.
Writing its files is files/frame_exr.py's (the EXR) and the caller's (images, compositor, PNG)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..estimators import compiled_steps
from .crop import cropped_passes, cropped_result, windowed
from .recipe import PassContents, finish, light_passes, lit_image, skip_note, trace_note

COMPILED_NOTE = "march compiled (numba)"


@dataclass
class LitFrame:
    """A frame lit and finished: its passes, layers and finished frame cut to the frame the
    render shows, the FrameSource it was finished from (None: the diffuse image), the camera of
    that frame, and the notes that say how it was lit."""

    passes: object           # passes.RenderPasses
    lighting: object         # recipe.Lighting, with its finished frame
    frame: object            # passes.FrameSource or None
    camera: object
    notes: list
    window: tuple | None = None   # the render border's window it was cut to, if any

    @property
    def stats(self) -> dict:
        return self.lighting.stats


def light_frame(passes, camera, settings, contents: PassContents, environment=None, *, frame=None,
                film_transparent=None, own_light_inseparable: bool = False, ao: bool = False, context=None,
                reuse: bool = False, progress=None, border=(0, 0), frame_camera=None, window=None) -> LitFrame:
    """Light `passes` (seen by `camera`) with `settings`, as `contents` says they were rendered.

    frame: the finished frame's FrameSource (a render of its own); None: the passes' own
    Combined, with `film_transparent` and `own_light_inseparable` as the caller knows them (None:
    as the passes state). border: the guard band's (columns, rows) cropped off after lighting,
    frame_camera the camera of the frame inside it; window: the render border's (left, top,
    width, height) when the render shows that window alone. The rest is light_passes'."""
    lighting = light_passes(passes, camera, settings, contents, environment, progress=progress, frame=None, ao=ao,
                            reuse=reuse, context=context)
    passes, lit = cropped_passes(passes, border), cropped_result(lighting, border)
    camera = frame_camera or camera
    if frame is None:
        frame = passes.frame_source(world_in_image=contents.direct_has_world)
        if frame is not None and film_transparent is not None:
            frame = replace(frame, film_transparent=film_transparent)
        if frame is not None and own_light_inseparable:
            frame = replace(frame, own_light_inseparable=True)
    notes = []
    if window is not None:
        passes, lit, frame, camera = windowed(passes, lit, frame, camera, window)
        notes.append(f"cropped to the render border ({window[2]}x{window[3]})")
    finished = finish(lit, frame, passes.mask, camera, environment, passes)
    return LitFrame(passes=passes, lighting=finished, frame=frame, camera=camera, window=window,
                    notes=notes + lighting_notes(finished.stats) + [FINISHED_NOTE + finished.frame_note])


def relit(lit: LitFrame, direct, indirect, environment=None, note: str | None = None) -> LitFrame:
    """`lit` finished again with other SSDO light (before albedo) in place of its own: the shot's
    (shot/blend.py). `environment` as light_frame was given it."""
    lighting = replace(lit.lighting, direct=direct, indirect=indirect, lit=lit_image(lit.passes, direct, indirect),
                       combined=None)
    finished = finish(lighting, lit.frame, lit.passes.mask, lit.camera, environment, lit.passes)
    return replace(lit, lighting=finished, notes=lit.notes + ([note] if note else []))


def lighting_notes(stats: dict) -> list[str]:
    """How the light was traced, what was compiled and skipped, and why numba was not used."""
    notes = [trace_note(stats)]
    if stats.get("compiled_march"):
        notes.append(COMPILED_NOTE)
    if skip_note(stats):
        notes.append(skip_note(stats))
    failure = compiled_steps.active().failure
    if failure:
        notes.append(f"numba is installed but could not be used ({failure}): "
                     "the march ran in NumPy")
    return notes


FINISHED_NOTE = "finished frame: "


def report_lines(timings: dict, notes: list, written: str | None) -> list[str]:
    """The three lines a run's report opens with: what the frame became, where it went and how
    long it took (its longest stages); the notes hold the rest."""
    finished = next((note[len(FINISHED_NOTE):] for note in notes if note.startswith(FINISHED_NOTE)), None)
    what = f"Finished frame: {finished}" if finished else (notes[0] if notes else "Lit")
    where = f"Wrote {written}" if written else "Into SSDO's images and the compositor group"
    longest = sorted(timings.items(), key=lambda item: -item[1])[:2]
    took = f"{sum(timings.values()):.1f} s" + (f" ({', '.join(f'{name} {seconds:.1f} s' for name, seconds in longest)})"
                                               if longest else "")
    return [what, where, took]
