"""The finished frame as an 8-bit image a person looks at: through the scene's view transform
(display.py), with Blender's own choices for alpha and PNG encoding."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .display import ViewSettings, display_codes
from .exr_io import require_oiio, write_image

NO_ALPHA_SUFFIXES = (".jpg", ".jpeg")
# libpng's PNG_FILTER_UP, as OpenImageIO's png:filter takes it (write_preview).
PNG_FILTER_UP = 0x20


def write_preview(path, image: np.ndarray, view=None, log=None) -> None:
    """Linear (H, W, 3 or 4) light as the 8-bit PNG (or JPEG, TIFF) Blender would save of it:
    through `view` (display.ViewSettings; default plain sRGB). Alpha is kept unless all opaque, and
    then the colour is straight (display_codes); a JPEG holds the premultiplied light, over black."""
    require_oiio()
    import OpenImageIO as oiio

    if Path(path).suffix.lower() in NO_ALPHA_SUFFIXES and np.shape(image)[-1] == 4:
        # no alpha to keep: the light over black, premultiplied as it is, as Blender saves a JPEG
        image = np.asarray(image)[..., :3]
    pixels = display_codes(image, view or ViewSettings(), log=log)
    if pixels.shape[2] == 4 and (pixels[..., 3] == 255).all():
        pixels = np.ascontiguousarray(pixels[..., :3])
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], "uint8")
    # the codes are straight colour already (display_codes): OpenImageIO must not divide them by
    # alpha again, as it does to what it takes for premultiplied
    spec.attribute("oiio:UnassociatedAlpha", 1)
    # zlib level 1, what Blender's PNG default (Compression 15%) comes to: OpenImageIO's 6 took
    # 2-3x as long at 1080p for files a few percent smaller
    spec.attribute("png:compressionLevel", 1)
    # each row predicted from the one above (libpng's PNG_FILTER_UP) instead of a choice among
    # all five filters per row: half the encoding time at 1080p, files within a few percent
    spec.attribute("png:filter", PNG_FILTER_UP)
    write_image(Path(path), spec, pixels)
