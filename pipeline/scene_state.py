"""Temporary changes to the user's data, undone exactly, on success, error or cancel."""

from __future__ import annotations


class SettingsGuard:
    """Records each attribute's old value before changing it; `restore()` undoes in reverse.

        with SettingsGuard() as guard:
            guard.set(scene.render, "engine", "CYCLES")
            ...                       # render; the old engine is back afterwards, whatever happens
    """

    def __init__(self):
        self._changes = []
        self._undo_calls = []

    def set(self, owner, attribute: str, value) -> None:
        old = getattr(owner, attribute)
        if _same(old, value):
            return
        self._changes.append((owner, attribute, plain_copy(old)))
        setattr(owner, attribute, value)

    def on_restore(self, undo) -> None:
        """Run `undo()` during restore (for changes that are not one attribute, e.g. new data)."""
        self._changes.append((None, None, undo))

    def restore(self) -> list[str]:
        problems = []
        while self._changes:
            owner, attribute, old = self._changes.pop()
            try:
                if owner is None:
                    old()
                else:
                    setattr(owner, attribute, old)
            except Exception as error:  # keep restoring the rest; report what could not be
                problems.append(f"{attribute or 'cleanup'}: {error}")
        return problems

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.restore()
        return False


def plain_copy(value):
    """bpy vectors, colours and arrays as (nested) tuples: they are views into the data."""
    if hasattr(value, "__len__") and not isinstance(value, str):
        return tuple(plain_copy(item) for item in value)
    return value


def _same(a, b) -> bool:
    try:
        return plain_copy(a) == plain_copy(b)
    except Exception:
        return False
