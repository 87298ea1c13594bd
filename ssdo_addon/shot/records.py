"""What a shot keeps of each lit frame until its neighbours are finished: the frame as lit alone
(frame_path.LitFrame), the world light it was lit with and what the caller needs to write it.

A farm's lighting tasks read the records its pass-render tasks wrote, so a record is a file: one
pickle per frame, written atomically, stamped with the engine's version and the job's key (the
scene file, its settings) so that a record of another build or another job is never reused.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import SSDOInputError
from ..files.paths import staged

FORMAT = 1


@dataclass
class ShotRecord:
    frame: int
    lit: object                  # frame_path.LitFrame
    environment: object = None   # the world light it was lit with (None: in its passes)
    moving: object = None        # (H, W) bool: what moves on its own in it (motion.py), None: nothing stated
    lights_key: str | None = None   # what the world's light is, stated by the caller (None: its data's digest)
    extra: dict = field(default_factory=dict)   # what the caller writes the frame with


def record_path(folder: str, frame: int) -> str:
    return os.path.join(folder, f"frame_{frame:06d}.ssdo-shot")


def save_record(folder: str, record: ShotRecord, key: str) -> str:
    """The record in `folder`, written atomically; returns its path."""
    os.makedirs(folder, exist_ok=True)
    path = record_path(folder, record.frame)
    with staged(path) as temporary, open(temporary, "wb") as file:
        pickle.dump(_expected(key), file, protocol=pickle.HIGHEST_PROTOCOL)   # read alone by has_record
        pickle.dump(record, file, protocol=pickle.HIGHEST_PROTOCOL)
    return path


def has_record(folder: str, frame: int, key: str) -> bool:
    """Whether `folder` holds this job's record of `frame`, from this build."""
    try:
        with open(record_path(folder, frame), "rb") as file:
            return pickle.load(file) == _expected(key)
    except (OSError, pickle.UnpicklingError, EOFError, ValueError, AttributeError, ImportError):
        return False


def load_record(folder: str, frame: int, key: str) -> ShotRecord:
    path = record_path(folder, frame)
    try:
        with open(path, "rb") as file:
            stamp = pickle.load(file)
            record = pickle.load(file) if stamp == _expected(key) else None
    except FileNotFoundError:
        raise SSDOInputError(f"frame {frame}'s lit record is missing ({path}): its pass render has not run") from None
    except (OSError, pickle.UnpicklingError, EOFError, ValueError, AttributeError, ImportError) as error:
        raise SSDOInputError(f"frame {frame}'s lit record cannot be read ({path}: {error})") from None
    if record is None:
        raise SSDOInputError(f"frame {frame}'s lit record ({path}) is of another job or build: render its passes again")
    return record


def _expected(key: str) -> tuple:
    return FORMAT, engine_build(), key


@functools.lru_cache(maxsize=1)
def engine_build() -> str:
    """A digest of the engine's own source: records of another build are another build's light."""
    return source_digest(Path(__file__).resolve().parents[1], ("**",))


def source_digest(root: Path, folders) -> str:
    """A digest of the Python source in `folders` (glob patterns) under `root`, names and bytes."""
    digest = hashlib.sha1()
    for folder in folders:
        for path in sorted(root.glob(f"{folder}/*.py")):
            digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]
