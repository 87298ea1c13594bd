"""What a frame was lit with, stated in its EXR header, so that re-lighting the file needs no options.

A file whose Diffuse Direct holds no world light (`ssdoDiffuseDirectHasWorld` 0, a screen-space
world) cannot be lit again without the world it was lit with; a file lit with settings other than
the defaults gives other bits without them. Every writer of such a file states both, through
`header`, and `passes` reads them back through `read`:

- `ssdoWorldColor`: a uniform world, "r,g,b" as the shortest decimals that give back the same
  float32 values (so a re-light is bit-identical);
- `ssdoWorldMap`: a map read from a file, JSON {"path": absolute path, "sha256": its content hash};
  re-lighting refuses, in one line, a map that is gone or has changed since;
- `ssdoWorldImage`: a small map that exists in no file (the add-on's bake of a node world),
  "WIDTHxHEIGHT:" + base64 of the zlib-compressed float32 RGB texels, row 0 at the top;
- `ssdoSettings`: the kernel settings as JSON (every SSDOSettings field but threads, which
  changes no bit).

A traced world (Diffuse Direct holds it) states no world: nothing else is needed to light it again.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config.settings import SSDOSettings
from ..errors import SSDOInputError
from ..scene.environment import EquirectEnvironment, UniformEnvironment
from .paths import file_digest

WORLD_COLOR_ATTRIBUTE = "ssdoWorldColor"
# A frame lit with a context view around it (Render SSDO's Context View, in percent): `passes`
# has only the frame and cannot repeat that light, and says so.
CONTEXT_VIEW_ATTRIBUTE = "ssdoContextView"
WORLD_MAP_ATTRIBUTE = "ssdoWorldMap"
WORLD_IMAGE_ATTRIBUTE = "ssdoWorldImage"
SETTINGS_ATTRIBUTE = "ssdoSettings"
# A map without a file is kept in the header up to this many texels (the add-on bakes 128x64):
# about 120 kB of header; a larger one would make every frame's header as big as a small image.
MAX_EMBEDDED_TEXELS = 256 * 128
# Settings that change no bit of the result.
_UNSTATED_SETTINGS = ("threads",)


def header(environment=None, settings: SSDOSettings | None = None) -> dict:
    """The ssdo* header attributes for a frame lit with `environment` (the world SSDO brought in:
    a UniformEnvironment or EquirectEnvironment, None when the render traced it) and `settings`.

    For exr_io.write_layers(..., attributes=header(environment, settings))."""
    attributes = {}
    if isinstance(environment, UniformEnvironment):
        attributes[WORLD_COLOR_ATTRIBUTE] = ",".join(repr(float(v)) for v in environment.color)
    elif isinstance(environment, EquirectEnvironment):
        source = getattr(environment, "source", None)
        if source is not None:
            attributes[WORLD_MAP_ATTRIBUTE] = json.dumps({"path": str(source[0]), "sha256": source[1]})
        elif environment.image.shape[0] * environment.image.shape[1] <= MAX_EMBEDDED_TEXELS:
            image = np.ascontiguousarray(environment.image[..., :3], np.float32)
            packed = base64.b64encode(zlib.compress(image.tobytes(), 6)).decode("ascii")
            attributes[WORLD_IMAGE_ATTRIBUTE] = f"{image.shape[1]}x{image.shape[0]}:{packed}"
        else:
            attributes[WORLD_MAP_ATTRIBUTE] = json.dumps({"path": None, "sha256": None})
    elif environment is not None:
        raise TypeError(f"not a world light: {environment!r}")
    if settings is not None:
        stated = {field.name: getattr(settings, field.name) for field in dataclasses.fields(settings)
                  if field.name not in _UNSTATED_SETTINGS}
        attributes[SETTINGS_ATTRIBUTE] = json.dumps(stated, sort_keys=True)
    return attributes


@dataclass(frozen=True)
class Provenance:
    """What a header says a frame was lit with. world: a description of the stated world for
    messages ("uniform 0.3,0.5,0.9", "map /sky.exr"), None when the header states none."""

    source: Path
    world: str | None
    settings: dict | None
    _attributes: dict

    def environment(self, log=None):
        """The stated world light, read and checked now (a map file must still be the one used)."""
        attributes, where = self._attributes, f"{self.source}'s header"
        if WORLD_COLOR_ATTRIBUTE in attributes:
            try:
                return UniformEnvironment([float(v) for v in str(attributes[WORLD_COLOR_ATTRIBUTE]).split(",")])
            except (ValueError, SSDOInputError):
                raise SSDOInputError(f"{where} has a damaged {WORLD_COLOR_ATTRIBUTE} "
                                     f"{attributes[WORLD_COLOR_ATTRIBUTE]!r}; give --world-color R,G,B") from None
        if WORLD_IMAGE_ATTRIBUTE in attributes:
            try:
                size, packed = str(attributes[WORLD_IMAGE_ATTRIBUTE]).split(":", 1)
                width, height = (int(v) for v in size.split("x"))
                texels = np.frombuffer(zlib.decompress(base64.b64decode(packed)), np.float32)
                return EquirectEnvironment(texels.reshape(height, width, 3).copy())
            except (ValueError, zlib.error, SSDOInputError):
                raise SSDOInputError(f"{where} has a damaged {WORLD_IMAGE_ATTRIBUTE}; give --world-map "
                                     "or --world-color") from None
        if WORLD_MAP_ATTRIBUTE in attributes:
            stated = _json(attributes[WORLD_MAP_ATTRIBUTE], WORLD_MAP_ATTRIBUTE, where)
            path = stated.get("path") if isinstance(stated, dict) else None
            if not path:
                raise SSDOInputError(f"{self.source} was lit with a world map its header does not hold (a map "
                                     "made in memory); give --world-map EQUIRECT.exr or --world-color R,G,B")
            path = Path(path)
            if not path.is_file():
                raise SSDOInputError(f"{self.source} was lit with the world map {path}, which is gone; give "
                                     "--world-map EQUIRECT.exr or --world-color R,G,B")
            if file_digest(path) != stated.get("sha256"):
                raise SSDOInputError(f"{self.source} was lit with the world map {path}, which has changed since "
                                     "(its content differs); give --world-map to light it with the map as it is "
                                     "now, or --world-color R,G,B")
            return EquirectEnvironment.from_file(path, log)
        return None

    def base_settings(self, defaults: SSDOSettings) -> SSDOSettings:
        """`defaults` with the settings the header states (threads stay the caller's)."""
        if self.settings is None:
            return defaults
        known = {field.name for field in dataclasses.fields(SSDOSettings)} - set(_UNSTATED_SETTINGS)
        stated = {name: value for name, value in self.settings.items() if name in known}
        try:
            return defaults.with_(**stated)
        except SSDOInputError as error:
            raise SSDOInputError(f"{self.source}'s header states settings SSDO refuses ({error}); give the "
                                 "kernel options yourself") from None


def read(source, attributes: dict) -> Provenance:
    """What the header `attributes` (exr_io.open_exr(...).attributes) of `source` state."""
    attributes = dict(attributes or {})
    where = f"{source}'s header"
    world = None
    if WORLD_COLOR_ATTRIBUTE in attributes:
        world = f"uniform {attributes[WORLD_COLOR_ATTRIBUTE]}"
    elif WORLD_IMAGE_ATTRIBUTE in attributes:
        world = f"a {str(attributes[WORLD_IMAGE_ATTRIBUTE]).split(':', 1)[0]} map kept in the header"
    elif WORLD_MAP_ATTRIBUTE in attributes:
        stated = _json(attributes[WORLD_MAP_ATTRIBUTE], WORLD_MAP_ATTRIBUTE, where)
        world = f"map {stated.get('path') if isinstance(stated, dict) else None}"
    settings = None
    if SETTINGS_ATTRIBUTE in attributes:
        settings = _json(attributes[SETTINGS_ATTRIBUTE], SETTINGS_ATTRIBUTE, where)
        if not isinstance(settings, dict):
            raise SSDOInputError(f"{where} has a damaged {SETTINGS_ATTRIBUTE}; give the kernel options yourself")
    return Provenance(source=Path(source), world=world, settings=settings, _attributes=attributes)


def _json(text, name: str, where: str):
    try:
        return json.loads(str(text))
    except ValueError:
        raise SSDOInputError(f"{where} has a damaged {name} (not JSON)") from None
