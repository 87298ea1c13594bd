"""Every file a command reads or writes, checked before any work: nothing lost, nothing half-done.

Inputs must exist and be of the right kind (told by their first bytes, not their names). Outputs
must not be an input or another output (by any path: `./`, a symlink or a hard link), must not
be a folder, must have a format that can hold what is written, and their folder must exist or
be creatable and writable. A missing output folder is made, as `--help` says.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path

from ..errors import SSDOInputError

EXR_MAGIC = b"\x76\x2f\x31\x01"
BLEND_MAGICS = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")   # plain, gzip, zstd-compressed .blend
PREVIEW_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff")


def _first_bytes(path: Path, count: int = 8) -> bytes:
    try:
        with open(path, "rb") as handle:
            return handle.read(count)
    except OSError as error:
        raise SSDOInputError(f"cannot read {path}: {error.strerror or error}") from None


def existing_file(path, what: str) -> Path:
    """`path` as a Path if it is a readable file; else an error naming `what` it should be."""
    path = Path(path)
    if path.is_dir():
        raise SSDOInputError(f"{what} {path} is a folder, not a file")
    if not path.exists():
        raise SSDOInputError(f"{what} {path} does not exist")
    return path


def exr_input(path, what: str = "input file") -> Path:
    path = existing_file(path, what)
    if _first_bytes(path, 4) != EXR_MAGIC:
        raise SSDOInputError(f"{what} {path} is not an OpenEXR file (render a multilayer EXR in Blender: "
                             "Output Properties > File Format > OpenEXR MultiLayer)")
    return path


def blend_input(path, what: str = "scene file") -> Path:
    path = existing_file(path, what)
    if not is_blend(path):
        raise SSDOInputError(f"{what} {path} is not a .blend file")
    return path


def is_blend(path) -> bool:
    return _first_bytes(Path(path)).startswith(BLEND_MAGICS)


@contextlib.contextmanager
def staged(path):
    """A hidden path beside `path`, this process's own, for a file written whole in the block
    (often on another thread): moved to `path` when the block ends, removed if it raises (an
    error, a Ctrl-C), so a failed run leaves neither."""
    temporary = Path(path).with_name(f".{Path(path).stem}.staged-{os.getpid()}{Path(path).suffix}")
    try:
        yield str(temporary)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def write_text_atomically(path, text: str) -> None:
    """Write `text` to a temporary file beside `path`, then rename: never a half-written file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SSDOInputError(f"cannot create output folder {path.parent}: {error.strerror or error}") from None
    temporary = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    try:
        temporary.write_text(text)
        os.replace(temporary, path)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        raise SSDOInputError(f"cannot write {path}: {error.strerror or error}") from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


# A camera JSON is a few hundred bytes; anything this big is some other file.
MAX_CAMERA_JSON_BYTES = 1 << 20


def camera_input(path) -> Path:
    """`--camera`: an existing camera JSON (UTF-8 text) or a .blend (whose camera is exported)."""
    path = existing_file(path, "camera file")
    head = _first_bytes(path)
    if head.startswith(BLEND_MAGICS):
        return path
    hint = ("give a camera JSON {width, height, world_to_camera, world_to_ndc}, e.g. from "
            "`python -m ssdo_blender camera SCENE.blend -o camera.json`, or the .blend itself")
    if head.startswith(EXR_MAGIC):
        raise SSDOInputError(f"camera file {path} is an OpenEXR image, not a camera JSON; {hint}")
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_CAMERA_JSON_BYTES + 1)
    except OSError as error:
        raise SSDOInputError(f"cannot read camera file {path}: {error.strerror or error}") from None
    if len(data) > MAX_CAMERA_JSON_BYTES:
        raise SSDOInputError(f"camera file {path} is over {MAX_CAMERA_JSON_BYTES >> 20} MiB, not a camera JSON; {hint}")
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        raise SSDOInputError(f"camera file {path} is not a text file (a binary file?), not a camera JSON; "
                             f"{hint}") from None
    return path


def same_file(a: Path, b: Path) -> bool:
    """True when writing `b` would replace `a`: the same path, a link to it, or a hard link."""
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


# Extensions Blender replaces with its output format's own (an image path named for another format).
IMAGE_SUFFIXES = (".exr",) + PREVIEW_SUFFIXES


def numbered_exr(path: str, frame: int, number_always: bool = False, name_suffix: str = "") -> str:
    """An output path numbered for `frame`: a folder (ending in / or \\, Blender's separators on
    every system) gets ssdo_####.exr; the last run of '#' in the file name (never in a folder's
    name) becomes the frame number, as Blender writes it (%.*d: shot_## is shot_07, shot_-05);
    number_always (an animation's frames): a name without '#' gets four digits before the
    extension (shot.exr -> shot0007.exr, where Blender's own would be shot.exr0007.exr). An
    image extension is replaced by .exr (shot.png -> shot.exr), any other name gets .exr.
    name_suffix (a view layer's or a stereo view's, '_L'): after the number, as Blender puts a view's."""
    cut = max(path.rfind("/"), path.rfind("\\")) + 1
    folder, name = path[:cut], path[cut:] or "ssdo_####.exr"
    stem, suffix = os.path.splitext(name)
    if suffix.lower() in IMAGE_SUFFIXES:
        name = stem
    if "#" not in name and number_always:
        name += "####"
    if "#" in name:
        end = name.rindex("#") + 1
        start = len(name[:end].rstrip("#"))
        name = name[:start] + "%.*d" % (end - start, frame) + name[end:]
    return folder + name + name_suffix + ".exr"


def writable_folder(folder: Path, what: str) -> None:
    """`folder` exists and is writable, or can be made: its nearest existing ancestor is a
    writable folder."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise SSDOInputError(f"cannot create the folder for {what}: {probe} is a file")
    if not os.access(probe, os.W_OK | os.X_OK) or not can_create_files_in(probe):
        raise SSDOInputError(f"cannot write {what}: folder {probe} is not writable")


def can_create_files_in(folder: Path) -> bool:
    """Whether a file can be made in the existing `folder`, tried for real (an unnamed temporary
    file, gone when closed): permission bits alone say yes for root under /proc, or on a
    read-only mount."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def check_outputs(inputs, outputs) -> None:
    """inputs: paths read; outputs: {flag: (path, allowed suffixes, what the file holds)}.

    Raises an SSDOInputError naming the flag and the path at fault; writes nothing."""
    seen = {}
    for flag, (path, suffixes, holds) in outputs.items():
        if path is None:
            continue
        path = Path(path)
        if path.is_dir():
            raise SSDOInputError(f"{flag} {path} is a folder; name the file to write")
        if path.suffix.lower() not in suffixes:
            raise SSDOInputError(f"{flag} {path}: {holds} must be a {' or '.join(suffixes)} file")
        for source in inputs:
            if source is not None and same_file(Path(source), path):
                raise SSDOInputError(f"{flag} {path} would overwrite the input {source}; choose another path")
        for other_flag, other in seen.items():
            if same_file(other, path):
                raise SSDOInputError(f"{flag} {path} is the same file as {other_flag}; choose another path")
        writable_folder(path.parent, f"{flag} {path}")
        seen[flag] = path


def file_digest(path) -> str:
    """sha256 of a file's content, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
