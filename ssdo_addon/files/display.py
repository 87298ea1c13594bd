"""Linear light to the 8-bit image a person sees, as Blender shows it: the scene's view transform.

Blender saves a PNG through the scene's colour management (`scene.view_settings` and
`display_settings`): exposure (a scale by 2^exposure in scene-linear light), the look, the view
transform (Standard, AgX, Filmic, ...) for the display device, then gamma. `ViewSettings` holds
those choices; EXRs this add-on writes carry them in their header (`ssdoView*` attributes), so the
command line's PNG of a frame is the one Blender would save.

The transform itself is OpenColorIO's, through OpenImageIO, with Blender's own configuration
(shipped inside the bpy package, found without importing bpy, or named by $OCIO). Without that
configuration only "Standard" (plain sRGB) can be made, and the caller is told so.

Alpha: a render's light is premultiplied by its coverage, and a PNG holds straight colour.
Blender divides the light by alpha before the view transform when it saves one (a film-transparent
frame's edge pixel shows its surface's colour, not a darkened one): display_codes does the same.
"""

from __future__ import annotations

import functools
import glob
import importlib.util
import os
from dataclasses import dataclass

import numpy as np

from ..base.parallel import over_row_bands
from ..errors import SSDOInputError
from .exr_io import HALF_MAX

LINEAR_SPACE = "Linear Rec.709"
ATTRIBUTES = {"display_device": "ssdoViewDisplay", "view_transform": "ssdoViewTransform", "look": "ssdoViewLook",
              "exposure": "ssdoViewExposure", "gamma": "ssdoViewGamma"}


@dataclass(frozen=True)
class ViewSettings:
    """A scene's colour management, in Blender's own names ("None" is Blender's no-look)."""

    display_device: str = "sRGB"
    view_transform: str = "Standard"
    look: str = "None"
    exposure: float = 0.0
    gamma: float = 1.0

    @property
    def is_plain_srgb(self) -> bool:
        return (self.display_device, self.view_transform, self.look, self.exposure, self.gamma) == \
            ("sRGB", "Standard", "None", 0.0, 1.0)

    def attributes(self) -> dict:
        return {name: getattr(self, field) for field, name in ATTRIBUTES.items()}

    @classmethod
    def from_attributes(cls, attributes: dict) -> "ViewSettings | None":
        """The settings an EXR's header states, or None when it states none."""
        if ATTRIBUTES["view_transform"] not in attributes:
            return None
        given = {field: attributes[name] for field, name in ATTRIBUTES.items() if name in attributes}
        for field in ("exposure", "gamma"):
            if field in given:
                given[field] = float(given[field])
        return cls(**given)


def blender_config() -> str | None:
    """Blender's OpenColorIO configuration: $OCIO, else the one inside the installed bpy package."""
    named = os.environ.get("OCIO")
    if named and os.path.isfile(named):
        return named
    try:
        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):
        spec = None
    for folder in (spec.submodule_search_locations or []) if spec is not None else []:
        found = sorted(glob.glob(os.path.join(folder, "*", "datafiles", "colormanagement", "config.ocio")))
        if found:
            return found[-1]
    return None


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    linear = np.clip(linear, 0.0, 1.0)
    encoded = np.power(linear, 1 / 2.4)
    encoded *= 1.055
    encoded -= 0.055
    np.copyto(encoded, 12.92 * linear, where=linear <= 0.0031308)
    return encoded


def to_display(rgba: np.ndarray, view: ViewSettings, config: str | None = None, log=None) -> np.ndarray:
    """(H, W, 3 or 4) linear Rec.709 -> (H, W, same) display values in [0, 1], alpha kept.

    Without Blender's configuration, non-Standard settings fall back to plain sRGB (exposure and
    gamma still applied) and `log` is told once. Plain sRGB is computed in bands of rows on
    threads (a whole-frame numpy map: parallel.over_row_bands); OpenColorIO runs on its own threads."""
    rgba = np.asarray(rgba, np.float32)
    config = config or blender_config()
    plain = _is_plain(view, config, log)
    out = np.empty(rgba.shape, np.float32)
    shown = None if plain else _ocio_display(_exposed(rgba, view), view, config)

    def finish(rows):
        display = srgb_encode(_exposed(rgba[rows], view)) if plain else shown[rows]
        if view.gamma != 1.0:
            display = np.power(np.clip(display, 0.0, 1.0), 1.0 / view.gamma)
        np.clip(display, 0.0, 1.0, out=out[rows, :, :3])
        np.clip(np.nan_to_num(rgba[rows, :, 3:], nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0, out=out[rows, :, 3:])
    over_row_bands(rgba.shape[0], finish)
    return out


def display_codes(rgba: np.ndarray, view: ViewSettings, config: str | None = None, log=None) -> np.ndarray:
    """(H, W, 3 or 4) linear light, premultiplied by alpha -> (H, W, same) uint8: the 8-bit image
    Blender saves of it, straight colour beside its alpha (module doc).

    Plain sRGB (any exposure and gamma) maps each channel on its own, so the light is rounded to
    the half float its EXR layer holds and every half's code is looked up: the PNG is then exactly
    the EXR's frame as to_display shows it, for a third of the CPU time (to_display takes three
    powers per value). The partly covered pixels (an edge over a transparent background, usually
    a few thousand) are divided by their alpha and shown apart (_shown). OpenColorIO's transforms
    mix the channels: to_display of the straight colour, then rounded."""
    rgba = np.asarray(rgba, np.float32)
    config = config or blender_config()
    codes = np.empty(rgba.shape, np.uint8)
    if _is_plain(view, config, log):
        colour, alpha = _half_code_tables(view, config)
        partial = []                             # (flat pixel indices, their halves) per band of rows

        def looked_up(rows):
            with np.errstate(over="ignore"):     # beyond the half range: inf, coded as the EXR's HALF_MAX
                halves = rgba[rows].astype(np.float16).view(np.uint16)
            np.take(colour, halves, out=codes[rows])
            if rgba.shape[2] == 4:
                codes[rows, :, 3] = alpha[halves[..., 3]]
                # alpha strictly between 0 and 1 as the EXR holds it: its 16 bits between those of
                # +0 and 1.0 (negative halves, inf and NaN lie above)
                bits = halves[..., 3].ravel()
                where = np.flatnonzero((bits > 0) & (bits < _HALF_ONE))
                if where.size:
                    partial.append((where + rows.start * rgba.shape[1], halves.reshape(-1, 4).take(where, axis=0)))
        # one thread: the lookups hold the GIL (two threads took 1.2x as long as one at 1080p)
        over_row_bands(rgba.shape[0], looked_up, threads=1)
        if partial:
            where = np.concatenate([w for w, _ in partial])
            held = np.concatenate([h for _, h in partial]).view(np.float16).astype(np.float32)
            np.minimum(np.maximum(held, -HALF_MAX, out=held), HALF_MAX, out=held)   # inf: the EXR's HALF_MAX
            codes.reshape(-1, 4)[where, :3] = _eight_bit(_shown(_straight(held), view, config)[:, :3])
        return codes
    if rgba.shape[2] == 4:
        partial = _partly_covered(rgba[..., 3].ravel())
        if partial.size:
            rgba = rgba.copy()
            rgba.reshape(-1, 4)[partial] = _straight(rgba.reshape(-1, 4).take(partial, axis=0))
    shown = to_display(rgba, view, config)

    def rounded(rows):
        codes[rows] = _eight_bit(shown[rows])
    over_row_bands(rgba.shape[0], rounded)
    return codes


def _shown(pixels: np.ndarray, view: ViewSettings, config: str | None) -> np.ndarray:
    """to_display of (K, 4) pixels, laid out as rows of 1024 (to_display works in bands of rows:
    a frame of smoke or hair over a transparent background has millions of partly covered
    pixels, which as one row would run on one thread, and as K rows of one pixel in K / 64 bands)."""
    count = pixels.shape[0]
    rows = -(-count // _ROW_PIXELS)
    image = np.zeros((rows * _ROW_PIXELS, 4), np.float32)
    image[:count] = pixels
    return to_display(image.reshape(rows, _ROW_PIXELS, 4), view, config).reshape(-1, 4)[:count]


_ROW_PIXELS = 1024


def _partly_covered(alpha: np.ndarray) -> np.ndarray:
    """Flat indices of the pixels whose alpha lies strictly between 0 and 1 (NaN is neither)."""
    return np.flatnonzero((alpha > 0) & (alpha < 1))


def _straight(rgba: np.ndarray) -> np.ndarray:
    """(K, 4) premultiplied pixels, 0 < alpha < 1, as straight colour beside the same alpha (light
    over a vanishing alpha stays the largest float: white, never an inf the display takes for 0)."""
    out = rgba.astype(np.float32, copy=True)
    with np.errstate(over="ignore"):
        out[:, :3] /= out[:, 3:]
    limit = np.finfo(np.float32).max
    colour = out[:, :3]
    # only what the division made infinite: light that was inf already is shown as opaque inf is
    np.copyto(colour, np.minimum(np.maximum(colour, -limit), limit), where=np.isfinite(rgba[:, :3]))
    return out


def _eight_bit(shown: np.ndarray) -> np.ndarray:
    """Display values in [0, 1] as 8-bit codes, rounded to the nearest (the cast truncates)."""
    scaled = shown * np.float32(255.0)
    scaled += np.float32(0.5)
    return scaled.astype(np.uint8)


@functools.lru_cache(maxsize=8)          # an animation's frames share their view: made once
def _half_code_tables(view: ViewSettings, config: str | None) -> tuple:
    """(colour, alpha): the uint8 code of every half float, indexed by its 16 bits, through
    to_display's plain sRGB and display_codes' rounding. The infinities get the codes of the
    largest finite halves, which is what the EXR holds for light beyond them (exr_io.HALF_MAX)."""
    bits = np.arange(1 << 16, dtype=np.uint16)
    every_half = bits.view(np.float16).astype(np.float32)
    every_half[bits == _HALF_INF] = HALF_MAX
    every_half[bits == _HALF_INF | 0x8000] = -HALF_MAX
    # as a 256 x 256 image: to_display works in bands of rows, and 65,536 rows of one pixel were
    # a thousand bands (0.16-0.23 s of a command's preview, for 5 ms of arithmetic)
    image = np.repeat(every_half.reshape(256, 256, 1), 4, axis=2)
    codes = _eight_bit(to_display(image, view, config)).reshape(-1, 4)
    colour, alpha = codes[:, 0].copy(), codes[:, 3].copy()
    colour.setflags(write=False)             # shared by every call for this view (lru_cache)
    alpha.setflags(write=False)
    return colour, alpha


# The bits of half float +inf, and of 1.0.
_HALF_INF = 0x7C00
_HALF_ONE = 0x3C00


def _is_plain(view: ViewSettings, config: str | None, log) -> bool:
    """Plain sRGB: the view asks for it, or Blender's configuration was not found (`log` is told)."""
    plain = view.view_transform == "Standard" and view.look == "None" and view.display_device == "sRGB"
    if not plain and config is None:
        if log is not None:
            log(f"Blender's colour configuration was not found (install bpy, or set $OCIO to its config.ocio): "
                f"the PNG is plain sRGB, not {view.view_transform!r}")
        plain = True
    return plain


def _exposed(rgba: np.ndarray, view: ViewSettings) -> np.ndarray:
    """The colour scaled by 2^exposure, non-finite values black."""
    rgb = np.nan_to_num(rgba[..., :3], nan=0.0, posinf=0.0, neginf=0.0)
    rgb *= np.float32(2.0 ** view.exposure)
    return rgb


def _ocio_display(rgb: np.ndarray, view: ViewSettings, config: str) -> np.ndarray:
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(rgb.shape[1], rgb.shape[0], 3, "float")
    source = oiio.ImageBuf(spec)
    source.set_pixels(oiio.ROI(), np.ascontiguousarray(rgb, np.float32))
    if view.look not in ("None", ""):
        # the look on its own, scene-linear to scene-linear (OpenColorIO runs it in its process
        # space): OpenImageIO 3.0's ociodisplay applied `looks` wrongly (23/255 off AgX - Punchy)
        source = oiio.ImageBufAlgo.ociolook(source, view.look, LINEAR_SPACE, LINEAR_SPACE, unpremult=False,
                                            colorconfig=config)
        if source.has_error:
            raise SSDOInputError(f"cannot apply the look {view.look!r}: {source.geterror().strip()}")
    result = oiio.ImageBufAlgo.ociodisplay(source, view.display_device, view.view_transform,
                                           fromspace=LINEAR_SPACE, unpremult=False, colorconfig=config)
    if result.has_error:
        raise SSDOInputError(f"cannot apply the view transform {view.view_transform!r} on display "
                             f"{view.display_device!r}: {result.geterror().strip()}")
    return np.asarray(result.get_pixels(oiio.FLOAT), np.float32).reshape(rgb.shape)
