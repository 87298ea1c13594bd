"""What one setting is, declared once: the panel's property, both commands' options and the farm
template's parameter are made from an `Option`, and its value is checked against it.

A kernel setting is declared where it lives, as an SSDOSettings field (`setting(...)` in
settings.py); the pass render's and the output's settings are declared in options.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import SSDOInputError

# Where a setting shows: the panel, `passes` (light an EXR), `render` (render and light a .blend),
# the farm template. The pass render's settings mean nothing to `passes`.
EVERYWHERE = frozenset({"panel", "passes", "render", "farm"})
RENDERING = frozenset({"panel", "render", "farm"})
PANEL = frozenset({"panel"})
NOWHERE = frozenset()   # a field the code sets (the benchmark, the add-on preferences), no user surface


@dataclass(frozen=True)
class Option:
    name: str
    kind: str                 # "int", "float", "bool" or "enum"
    default: object           # as the commands spell it
    label: str
    help: str
    group: str                # "kernel": an SSDOSettings field; "passes": the pass render; "output"
    minimum: float | None = None
    maximum: float | None = None
    soft_maximum: float | None = None
    unit: str | None = None   # "LENGTH" (scene units) or "PERCENTAGE"
    choices: tuple = ()       # enum: (value, label, help) with the value as the commands spell it
    surfaces: frozenset = EVERYWHERE
    stored: dict | None = None  # enum stored as another value: {spelling: stored value}
    active_when: tuple = ()   # the bool settings one of which it needs to do anything (greyed without)

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    @property
    def farm_name(self) -> str:
        return "".join(word.title() for word in self.name.split("_"))

    @property
    def values(self) -> tuple:
        return tuple(value for value, _, _ in self.choices)

    def check(self, value) -> None:
        """Raise SSDOInputError naming this setting unless `value` (stored form) is one it takes."""
        what = self.name.replace("_", " ")
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise SSDOInputError(f"{what} must be True or False, got {value!r}")
        elif self.kind == "enum":
            allowed = tuple(self.stored.values()) if self.stored else self.values
            if isinstance(value, bool) or value not in allowed:
                spelled = ", ".join(map(str, self.values))
                if self.stored:             # stored as another value than the commands spell it
                    spelled = ", ".join(f"{stored!r} ({name})" for name, stored in self.stored.items())
                raise SSDOInputError(f"{what} must be one of {spelled}, got {value!r}")
        else:
            is_int = isinstance(value, int) and not isinstance(value, bool)
            is_number = is_int or (isinstance(value, float) and math.isfinite(value))
            if not (is_int if self.kind == "int" else is_number) or not self._in_range(value):
                raise SSDOInputError(f"{what} must be {self.range_text()}, got {value!r}")

    def _in_range(self, value) -> bool:
        return (self.minimum is None or value >= self.minimum) and (self.maximum is None or value <= self.maximum)

    def range_text(self) -> str:
        noun = "an integer" if self.kind == "int" else "a number"
        if self.minimum is not None and self.maximum is not None:
            return f"{noun} from {self.minimum:g} to {self.maximum:g}"
        if self.minimum == 0:
            return f"a non-negative {noun.split()[-1]}"
        if self.minimum is not None:
            return f"{noun} of at least {self.minimum:g}"
        return noun


def setting(default, kind: str, label: str, help: str, **declared):
    """An SSDOSettings field that is also a user's setting: its Option (named after the field) rides
    in the field's metadata, so the dataclass is the one declaration (options.kernel_options)."""
    return field(default=default, metadata={"option": dict(kind=kind, label=label, help=help, **declared)})


def field_option(dataclass_field) -> Option | None:
    """The Option a `setting(...)` field declares, or None for a plain field."""
    declared = dataclass_field.metadata.get("option")
    if declared is None:
        return None
    stored = declared.get("stored")
    default = dataclass_field.default
    if stored is not None:
        default = next(name for name, value in stored.items() if value == default)
    return Option(dataclass_field.name, default=default, group="kernel", **declared)
