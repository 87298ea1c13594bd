"""Reading Blender's multilayer EXRs and writing the SSDO layers, through OpenImageIO.

Blender writes `<ViewLayer>.<Pass>.<Channel>`: 4.x all passes in one part with short pass
names (`DiffCol`, `DiffDir`, `Emit`), 5.x one part (subimage) per pass with long names
(`Diffuse Color`, `Diffuse Direct`, `Emission`). Both are read the same way here: every
channel of every part is indexed by its full name. Outputs are written atomically.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..base.memory import zeros
from ..base.parallel import over_row_bands
from ..errors import SSDOInputError
from ..scene.camera import Camera
from .paths import can_create_files_in

try:
    import OpenImageIO as oiio
except ImportError:  # pragma: no cover - reported when an EXR is actually needed
    oiio = None

# Pass names, newest first: 5.x long names, 4.x short names.
PASS_ALIASES = {
    "position": ("Position",),
    "normal": ("Normal",),
    "depth": ("Depth",),
    "diffuse_color": ("Diffuse Color", "DiffCol"),
    "diffuse_direct": ("Diffuse Direct", "DiffDir"),
    "diffuse_indirect": ("Diffuse Indirect", "DiffInd"),
    "glossy_color": ("Glossy Color", "GlossCol"),
    "emission": ("Emission", "Emit"),
    "combined": ("Combined",),
    "vector": ("Vector",),
}
PASS_CHANNELS = {"position": "XYZ", "normal": "XYZ", "depth": "Z", "diffuse_color": "RGB",
                 "diffuse_direct": "RGB", "diffuse_indirect": "RGB", "glossy_color": "RGB", "emission": "RGB",
                 "combined": "RGBA", "vector": "XYZW"}
# Blender marks background with Depth 1e10 (Cycles); anything this far is not geometry.
BACKGROUND_DEPTH = 1e9

OUTPUT_LAYERS = (("SSDO Direct", "RGB"), ("SSDO Indirect", "RGB"), ("SSDO AO", "X"), ("SSDO Lit", "RGB"),
                 ("SSDO Combined", "RGBA"))
# Header attribute (int 0/1) stating whether Diffuse Direct holds the world's light; see recipe.py.
CONTENTS_ATTRIBUTE = "ssdoDiffuseDirectHasWorld"
# Every header attribute this add-on writes starts so, and open_exr reads all of them back.
SSDO_ATTRIBUTE_PREFIX = "ssdo"
# The part of an EXR this add-on writes that holds the context view around the frame (Render
# SSDO's Context View, with EXR Passes), so that `passes` of it lights it with the same context.
CONTEXT_LAYER = "SSDO Context"
# The largest finite half float: SSDO's layers are stored in half (_part).
HALF_MAX = np.float32(np.finfo(np.float16).max)
# Preview formats that hold no alpha.


# How an SSDO EXR is compressed (the EXR Codec setting, options.py): OpenEXR's codecs as
# OpenImageIO names them, the lossless ones Blender offers and its DWA pair. What each costs at
# 1080p on the 2-core machine: bench/results/kernel_profile.md.
EXR_CODECS = (
    ("zip", "ZIP", "Lossless, in blocks of 16 rows: Blender's default"),
    ("zips", "ZIPS", "Lossless, one row a block: a little larger than ZIP, read a row at a time by some tools"),
    ("piz", "PIZ", "Lossless wavelet: often the smallest lossless file of a grainy render"),
    ("rle", "RLE", "Lossless run lengths: quicker to write and read than ZIP, larger files"),
    ("none", "None", "Uncompressed: the quickest to write and read, the largest files"),
    ("dwaa", "DWAA", "Lossy, in blocks of 32 rows: the smallest files; passes carried in the file (EXR Passes) "
                     "come back only approximately"),
    ("dwab", "DWAB", "Lossy as DWAA, in blocks of 256 rows"),
)
DEFAULT_EXR_CODEC = "zip"


@contextlib.contextmanager
def silenced(fd: int):
    """What C code writes to file descriptor `fd` goes to the null device meanwhile (Python's own
    sys.stdout/sys.stderr objects are left alone; flush them first if they hold anything)."""
    try:
        saved = os.dup(fd)
    except OSError:   # no such descriptor at all
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def quiet_library():
    """OpenEXR prints its own lines for a damaged file straight to the process's stderr; the
    same news reaches the user as one `ssdo: error:` line, so those are kept off the terminal."""
    return silenced(2)


def require_oiio():
    if oiio is None:
        raise SSDOInputError("OpenImageIO is not installed: pip install openimageio")


@dataclass
class ExrChannels:
    """Every channel of every part of one EXR (or of one of its views: open_exr), by full name,
    and the header attributes of the part they come from."""

    path: Path
    width: int
    height: int
    channels: dict = field(default_factory=dict)    # name -> (subimage, channel index)
    attributes: dict = field(default_factory=dict)
    # A multi-view (stereo) file's views, two or more (the first is the default view); with
    # open_exr(view=...) the channels are that view's, named without it.
    views: tuple = ()
    _input: object = None

    def read(self, name: str) -> np.ndarray:
        subimage, index = self.channels[name]
        return self.read_range(subimage, index, 1, name)[..., 0]

    def read_range(self, subimage: int, first: int, count: int, what: str | None = None) -> np.ndarray:
        """Channels first..first+count-1 of one part as (H, W, count) float32, in the display window."""
        spec = self._input.spec(subimage, 0)
        with quiet_library():
            data = self._input.read_image(subimage, 0, first, first + count, "float")
        if data is None:
            what = what or spec.channelnames[first]
            raise SSDOInputError(f"{self.path} is damaged or truncated: cannot read channel {what} "
                                 f"({self._input.geterror().strip() or 'no detail'})")
        data = np.asarray(data, np.float32).reshape(spec.height, spec.width, count)
        if (spec.x, spec.y, spec.width, spec.height) == (spec.full_x, spec.full_y, self.width, self.height):
            return data
        full = zeros((self.height, self.width, count))   # data window inside display window
        x0, y0 = spec.x - spec.full_x, spec.y - spec.full_y
        xs, ys = slice(max(0, x0), min(self.width, x0 + spec.width)), slice(max(0, y0), min(self.height, y0 + spec.height))
        full[ys, xs] = data[ys.start - y0:ys.stop - y0, xs.start - x0:xs.stop - x0]
        return full

    def close(self):
        if self._input is not None:
            self._input.close()
            self._input = None


def _open_input(path, what: str):
    """An OpenImageIO input for an existing file, or an SSDOInputError naming it."""
    require_oiio()
    path = Path(path)
    if path.is_dir():
        raise SSDOInputError(f"{what} {path} is a folder, not a file")
    if not path.is_file():
        raise SSDOInputError(f"{what} {path} does not exist")
    with quiet_library():
        image = oiio.ImageInput.open(str(path))
    if image is None:
        raise SSDOInputError(f"cannot open {path} as an image: {oiio.geterror().strip()}")
    return path, image


def open_exr(path, view: str | None = None) -> ExrChannels:
    """The channels of an EXR, by name, and the header of the part they are read from.

    A multi-view file holds one frame per view. Its layouts:
    - one part, the view in each channel's name (`ViewLayer.Position.left.X`), the views in its
      `multiView` attribute: Blender's Stereo 3D or Multi-View render saved as one file;
    - a part per view, each part's `view` attribute naming it (OpenEXR's multi-part layout);
      parts with no `view` are shared by every view.
    With `view`, the channels are that view's under their single-view names (`ViewLayer.
    Position.X`); its own parts come before shared ones, and a name with no view in it belongs to
    the default (first) view, as OpenEXR has it for names without a dot. Without `view`, every
    channel is kept as named (the first part's where parts repeat a name). A file that names one
    view only (Blender's per-view files, `frame_L.exr`) is a file of one view. A view the file
    does not have is an SSDOInputError."""
    path, image = _open_input(path, "input file")
    first = image.spec()
    exr = ExrChannels(path=path, width=first.full_width, height=first.full_height, _input=image)
    named = first.getattribute("multiView")
    named = (named,) if isinstance(named, str) else tuple(named or ())
    parts, subimage = [], 0
    while image.seek_subimage(subimage, 0):
        spec = image.spec()
        parts.append((spec, spec.get_string_attribute("view")))
        subimage += 1
    image.seek_subimage(0, 0)
    views = tuple(dict.fromkeys(v for _, v in parts if v)) or named
    exr.views = views if len(views) > 1 else ()
    if view is not None and view not in views:
        image.close()
        raise SSDOInputError(f"{path} has no view {view!r} (its views: {', '.join(views)})" if len(views) > 1
                             else f"{path} is not a multi-view EXR: it has no view {view!r}")
    chosen = view if view is not None else (views[0] if len(views) == 1 else None)
    order = range(len(parts)) if chosen is None else \
        [i for i, (_, v) in enumerate(parts) if v == chosen] + [i for i, (_, v) in enumerate(parts) if not v]
    for index in order:
        spec, part_view = parts[index]
        names = spec.channelnames
        for channel, name in enumerate(names):
            # a part of no view of its own, in a file that names its views: the view is in the name
            name = _in_view(name, named, chosen) if chosen is not None and named and not part_view else name
            if name is not None:
                exr.channels.setdefault(name, (index, channel))
    own = next((spec for spec, v in parts if chosen is not None and v == chosen), first)
    # one header for several views holds one camera, the default view's at best: another view's
    # camera comes from --camera
    one_header_many_views = len(views) > 1 and not any(v for _, v in parts)
    for attribute in ("worldToCamera", "worldToNDC"):
        value = own.getattribute(attribute)
        if value is not None and not (one_header_many_views and chosen != views[0]):
            exr.attributes[attribute] = value
    for attribute in own.extra_attribs:            # everything this add-on states about the frame
        if attribute.name.startswith(SSDO_ATTRIBUTE_PREFIX):
            exr.attributes[attribute.name] = own.getattribute(attribute.name)
    return exr


def _in_view(name: str, views: tuple, view: str) -> str | None:
    """`name` as a channel of `view` without its view (`layer.pass.view.channel` ->
    `layer.pass.channel`), or None when it is another view's. A name with no view in it is the
    default view's."""
    parts = name.split(".")
    if len(parts) >= 2 and parts[-2] in views:
        return ".".join(parts[:-2] + parts[-1:]) if parts[-2] == view else None
    return name if view == views[0] else None


def _split(name: str):
    """'ViewLayer.Diffuse Color.R' -> ('ViewLayer', 'Diffuse Color', 'R'); no layer -> ''."""
    stem, _, channel = name.rpartition(".")
    layer, _, pass_name = stem.rpartition(".")
    return layer, pass_name, channel


def view_layers(exr: ExrChannels) -> list[str]:
    """View layers that have a Position pass, in file order (a context view's part is none)."""
    layers = []
    for name in exr.channels:
        layer, pass_name, _ = _split(name)
        if pass_name == "Position" and layer not in layers and layer != CONTEXT_LAYER:
            layers.append(layer)
    return layers


def find_pass(exr: ExrChannels, layer: str, kind: str, override: str | None = None):
    """Full channel names for a pass, or None when the file lacks it.

    override: a pass name ('Diffuse Color') or a full 'Layer.Pass' stem chosen by the user.
    """
    wanted = PASS_CHANNELS[kind]
    candidates = (override,) if override else PASS_ALIASES[kind]
    for candidate in candidates:
        stems = [candidate] if "." in candidate else [f"{layer}.{candidate}" if layer else candidate]
        for stem in stems:
            names = [f"{stem}.{c}" for c in wanted]
            if all(n in exr.channels for n in names):
                return names
            if kind == "combined" and all(f"{stem}.{c}" in exr.channels for c in "RGB"):
                return [f"{stem}.{c}" for c in "RGB"]
            for spelled in ("RGBA", "XYZ"):     # a File Output node's: 5.x keeps a 3D vector's XYZ alone
                if kind == "vector" and all(f"{stem}.{c}" in exr.channels for c in spelled):
                    return [f"{stem}.{c}" for c in spelled]
    if override:
        raise SSDOInputError(
            f"{exr.path}: no channels {override}.{'/'.join(wanted)} for the {kind.replace('_', ' ')} pass")
    return None


def read_pass(exr: ExrChannels, names) -> np.ndarray:
    """(H, W, len(names)) float32."""
    return read_passes(exr, {"pass": names})["pass"]


# Rows per read in read_passes: a multiple of every scanline EXR's block (1, 16 or 32 lines), so
# each compressed block is decoded once, and few enough that only this band of the file's other
# channels is ever held (at 8K, 256 rows of 40 float channels are 300 MB).
_READ_ROWS = 256


def read_passes(exr: ExrChannels, wanted: dict) -> dict:
    """{key: (H, W, len(names)) float32} for {key: channel names}. Each part is read once, in
    bands of rows over the span of channels wanted from it: every read decodes the compressed
    lines of all the part's channels, so one read per pass would decode the file once per pass.
    A part that is mostly wanted channels is read whole and its passes are views into it."""
    out = {}
    by_part = {}      # subimage -> [(first channel, count, key, first slot, name)], runs of side-by-side channels
    for key, names in wanted.items():
        for slot, name in enumerate(names):
            subimage, index = exr.channels[name]
            runs = by_part.setdefault(subimage, [])
            if runs and runs[-1][2] == key and runs[-1][0] + runs[-1][1] == index:
                first, count, _, start, run_name = runs[-1]
                runs[-1] = (first, count + 1, key, start, run_name)
            else:
                runs.append((index, 1, key, slot, name))
    for subimage, targets in sorted(by_part.items()):
        first = min(index for index, *_ in targets)
        last = max(index + count for index, count, *_ in targets)
        spec = exr._input.spec(subimage, 0)
        whole_frame = (spec.x, spec.y, spec.width, spec.height) == (spec.full_x, spec.full_y, exr.width, exr.height)
        # mostly what is wanted: one read, and the passes are views of it (no copy); a tiled part
        # has no scanlines to read in bands: whole too
        whole = whole_frame and (spec.tile_width > 0 or last - first <= 2 * sum(count for _, count, *_ in targets))
        bands = [(spec.y, spec.height)] if whole else \
            [(row, min(_READ_ROWS, spec.y + spec.height - row)) for row in range(spec.y, spec.y + spec.height, _READ_ROWS)]
        x0 = spec.x - spec.full_x
        xs = slice(max(0, x0), min(exr.width, x0 + spec.width))
        for row, rows in bands:
            top = row - spec.full_y
            if top + rows <= 0 or top >= exr.height:
                continue
            with quiet_library():
                data = exr._input.read_image(subimage, 0, first, last, "float") if whole else \
                    exr._input.read_scanlines(subimage, 0, row, row + rows, 0, first, last, "float")
            if data is None:
                raise SSDOInputError(f"{exr.path} is damaged or truncated: cannot read channel {targets[0][4]} "
                                     f"({exr._input.geterror().strip() or 'no detail'})")
            data = np.asarray(data, np.float32).reshape(rows, spec.width, last - first)
            ys = slice(max(0, top), min(exr.height, top + rows))
            band = data[ys.start - top:ys.stop - top, xs.start - x0:xs.stop - x0]
            for index, count, key, slot, _ in targets:
                if whole and count == len(wanted[key]):
                    out[key] = band[..., index - first:index - first + count]
                    continue
                if key not in out:       # made once: a full-frame array, filled
                    out[key] = zeros((exr.height, exr.width, len(wanted[key])))
                out[key][ys, xs, slot:slot + count] = band[..., index - first:index - first + count]
    return out


def read_image(path) -> np.ndarray:
    """Any image OpenImageIO reads, as (H, W, C) float32 (for world maps)."""
    path, image = _open_input(path, "image file")
    try:
        data = image.read_image(0, 0, 0, image.spec().nchannels, "float")
    finally:
        image.close()
    if data is None:
        raise SSDOInputError(f"cannot read {path}")
    data = np.asarray(data, np.float32)
    return data if data.ndim == 3 else data[..., None]


def read_world_map(path, log=None) -> np.ndarray:
    """A world radiance map as linear float. Integer images (PNG, 8-bit TIFF...) hold sRGB-encoded
    colour, not radiance: they are decoded to linear, and `log` is told so."""
    path, image = _open_input(path, "world map")
    try:
        encoded = image.spec().format.basetype in (oiio.UINT8, oiio.UINT16, oiio.INT8, oiio.INT16)
    finally:
        image.close()
    data = read_image(path)
    if encoded:
        data = np.where(data <= 0.04045, data / 12.92, np.power((np.maximum(data, 0) + 0.055) / 1.055, 2.4))
        if log is not None:
            log(f"world map {path} is an integer image: decoded from sRGB to linear radiance (max 1); "
                "use a float EXR or HDR for a sky brighter than white")
    return data.astype(np.float32)


def context_camera(exr: ExrChannels) -> Camera | None:
    """The camera in the header of the part holding the context view's layers, if there is one."""
    where = exr.channels.get(f"{CONTEXT_LAYER}.Position.X")
    if where is None:
        return None
    spec = exr._input.spec(where[0], 0)
    matrices = [spec.getattribute(name) for name in ("worldToCamera", "worldToNDC")]
    if any(m is None for m in matrices):
        return None
    return Camera.from_exr_attributes(*matrices, spec.width, spec.height)        # its data window


def camera_from_attributes(exr: ExrChannels) -> Camera | None:
    if "worldToCamera" in exr.attributes and "worldToNDC" in exr.attributes:
        return Camera.from_exr_attributes(exr.attributes["worldToCamera"], exr.attributes["worldToNDC"],
                                          exr.width, exr.height)
    return None


def _atomic_target(path: Path) -> Path:
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")


def write_image(path: Path, spec, pixels: np.ndarray) -> None:
    _write_parts(path, [spec], [pixels])


def check_output_folder(path) -> None:
    """The folder of output `path` exists (made if missing) and can be written, or an
    SSDOInputError naming it: checked before any work, so a run never fails after it."""
    folder = Path(path).parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SSDOInputError(f"cannot create output folder {folder}: {error.strerror or error}") from None
    if not os.access(folder, os.W_OK | os.X_OK) or not can_create_files_in(folder):
        raise SSDOInputError(f"cannot write to output folder {folder}: permission denied")


def _write_parts(path, specs, pixels) -> None:
    """Write one or more parts to a temporary file beside `path`, then rename: an interrupted
    or failed write never leaves a truncated output, and never touches an existing one."""
    require_oiio()
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SSDOInputError(f"cannot create output folder {path.parent}: {error.strerror or error}") from None
    temporary = _atomic_target(path)
    output = oiio.ImageOutput.create(str(path))
    if output is None:
        raise SSDOInputError(f"cannot write {path}: {oiio.geterror()}")
    try:
        ok = output.open(str(temporary), tuple(specs)) if len(specs) > 1 else output.open(str(temporary), specs[0])
        for index, (spec, data) in enumerate(zip(specs, pixels)):
            ok = ok and (index == 0 or output.open(str(temporary), spec, "AppendSubimage"))
            ok = ok and output.write_image(data)
        output.close()
        if not ok:
            raise SSDOInputError(f"cannot write {path}: {output.geterror()}")
        os.replace(temporary, path)
    except BaseException:
        try:
            output.close()
        finally:
            temporary.unlink(missing_ok=True)
        raise


def write_layers(path, layers: dict, camera: Camera | None = None, layer_prefix: str = "ViewLayer",
                 letters: dict | None = None, direct_has_world: bool | None = None,
                 attributes: dict | None = None, context: tuple | None = None,
                 codec: str = DEFAULT_EXR_CODEC) -> None:
    """Write {layer name: (H, W, C) array} as one multilayer EXR part, compressed with `codec`
    (one of EXR_CODECS; default ZIP, as Blender's).

    context: (layers, camera, letters) of a context view, written as a second part whose layers
    are named CONTEXT_LAYER.<layer> and whose header holds its own camera (read_context).

    letters: {layer name: channel letters, e.g. "XYZ"}; default RGB(A), or as OUTPUT_LAYERS.
    direct_has_world: stated in the header (CONTENTS_ATTRIBUTE) when the file holds Diffuse Direct.
    attributes: more header attributes, {name: str, int or float}; names start with "ssdo".
    Channels are named `<layer_prefix>.<layer>.<channel>` as Blender names its passes, so
    Blender and compositors show each layer as a pass of the view layer.
    """
    require_oiio()
    if codec not in (names := [name for name, _, _ in EXR_CODECS]):
        raise ValueError(f"EXR codec {codec!r} is not one of {', '.join(names)}")
    spec, pixels = _part(layers, layer_prefix, letters, camera, codec)
    if direct_has_world is not None:
        spec.attribute(CONTENTS_ATTRIBUTE, int(direct_has_world))
    for name, value in (attributes or {}).items():
        if not name.startswith(SSDO_ATTRIBUTE_PREFIX):
            raise ValueError(f"header attribute {name!r} must start with {SSDO_ATTRIBUTE_PREFIX!r}")
        spec.attribute(name, value)
    if context is None:
        write_image(Path(path), spec, pixels)
        return
    context_spec, context_pixels = _part(context[0], CONTEXT_LAYER, context[2], context[1], codec)
    # every part of a multi-part EXR shares the display window: the context's pixels are its
    # data window, from the display window's corner
    context_spec.full_x, context_spec.full_y = spec.full_x, spec.full_y
    context_spec.full_width, context_spec.full_height = spec.full_width, spec.full_height
    spec.attribute("oiio:subimagename", layer_prefix or "frame")
    context_spec.attribute("oiio:subimagename", CONTEXT_LAYER)
    _write_parts(Path(path), [spec, context_spec], [pixels, context_pixels])


def _part(layers: dict, layer_prefix: str, letters: dict | None, camera: Camera | None, codec: str):
    """(ImageSpec, pixels) of one multilayer part (write_layers)."""
    blocks, names = [], []
    for layer, data in layers.items():
        data = np.asarray(data, np.float32)
        if data.ndim == 2:
            data = data[..., None]
        default = dict(OUTPUT_LAYERS).get(layer, "RGBA"[:data.shape[2]])
        channel_letters = (letters or {}).get(layer, default)
        if len(channel_letters) != data.shape[2]:
            raise ValueError(f"layer {layer} has {data.shape[2]} channels, letters {channel_letters!r}")
        prefix = f"{layer_prefix}.{layer}" if layer_prefix else layer
        blocks.append((data, _is_light(f"{prefix}.", layer_prefix)))
        names += [f"{prefix}.{letter}" for letter in channel_letters]
    height, width = blocks[0][0].shape[:2]
    # Light is kept in half floats, as Blender's own half EXRs (relative precision 2^-11, far finer
    # than any of its estimates, and half the file to write); positions and depths stay float32.
    # It is rounded to half here (nearest, ties to even), so every OpenImageIO stores the same bits
    # (3.2 rounds a file of half channels alone differently from a mixed one). Each layer is cast
    # straight into the interleaved pixels, in bands of rows on threads (0.3 s -> 0.09 s at 1080p).
    # Light beyond the largest half (a sun disc, a bright emitter seen directly) is stored as that
    # largest value, white on any display: a plain cast would write inf, which no layer may hold.
    all_light = all(light for _, light in blocks)
    pixels = np.empty((height, width, len(names)), np.float16 if all_light else np.float32)
    starts = np.cumsum([0] + [data.shape[2] for data, _ in blocks])

    def interleave(rows):
        for (data, light), start in zip(blocks, starts):
            target = pixels[rows, :, start:start + data.shape[2]]
            if not light:
                target[...] = data[rows]
                continue
            within = np.clip(data[rows], -HALF_MAX, HALF_MAX)
            # the cast to half rounds the same in a half block as in a float32 one
            target[...] = within if all_light else within.astype(np.float16)
    over_row_bands(height, interleave)
    spec = oiio.ImageSpec(width, height, len(names), "half" if all_light else "float")
    spec.channelnames = tuple(names)
    if not all_light:
        spec.channelformats = tuple(oiio.TypeDesc("half") if light else oiio.TypeDesc("float")
                                    for data, light in blocks for _ in range(data.shape[2]))
    spec.attribute("compression", codec)
    if camera is not None:
        for key, value in camera.exr_attributes().items():
            spec.attribute(key, oiio.TypeMatrix, value)
    return spec, pixels


def _is_light(channel: str, layer_prefix: str) -> bool:
    """The SSDO layers hold light (and visibility) in half floats; passes keep their precision."""
    stem = channel[len(layer_prefix) + 1:] if layer_prefix and channel.startswith(layer_prefix + ".") else channel
    return stem.startswith("SSDO ")


def add_camera_attributes(path, camera: Camera, output=None, direct_has_world: bool | None = None,
                          drop=("File",)) -> None:
    """Copy an EXR (every part) with the camera's worldToCamera/worldToNDC in each header (and,
    given, what its Diffuse Direct holds), so `python -m ssdo_addon passes` needs no --camera.
    Attributes in `drop` are left out: Blender's `File` stamp names the machine's own path.
    Atomic; `output` defaults to `path`."""
    path, source = _open_input(path, "input file")
    specs, pixels = [], []
    try:
        subimage = 0
        while source.seek_subimage(subimage, 0):
            spec = oiio.ImageSpec(source.spec())
            data = source.read_image(subimage, 0, 0, spec.nchannels, "float")
            spec.set_format(oiio.FLOAT)
            for name in drop:
                spec.erase_attribute(name)
            for key, value in camera.exr_attributes().items():
                spec.attribute(key, oiio.TypeMatrix, value)
            if direct_has_world is not None:
                spec.attribute(CONTENTS_ATTRIBUTE, int(direct_has_world))
            specs.append(spec)
            pixels.append(np.ascontiguousarray(data, np.float32))
            subimage += 1
    finally:
        source.close()
    _write_parts(Path(output) if output else path, specs, pixels)
