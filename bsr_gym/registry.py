"""One shape for every registry of the suite: tasks, controllers, engines, policies, optimizers,
shipped sequences, mutations, character kinds, agent presets.

A :class:`Registry` is a ``dict`` from a name to what it names, with one way to add to it (which
refuses a name already taken by something else) and one error for a name it lacks, naming the
valid ones. Env ids stay in Gymnasium's own registry (``bsr_gym.envs``).
"""
from __future__ import annotations

from typing import Any, Callable, Hashable, Iterable, Mapping, TypeVar

V = TypeVar("V")
_MISSING = object()


class Registry(dict):
    """Named things of one ``kind`` (the word its errors use: "task", "backend", ...).

    ``note`` is added to the error for an unknown name (what the caller might have meant).
    """

    def __init__(self, kind: str, entries: Mapping[Hashable, Any] | Iterable[tuple[Hashable, Any]] = (),
                 note: str = "") -> None:
        super().__init__(entries)
        self.kind, self.note = kind, note

    def register(self, name: Hashable, value: Any = _MISSING) -> Any:
        """Add ``value`` under ``name`` (or, without a value, a decorator that adds what it decorates).
        A name taken by another value is refused: a registry never changes what a name means."""
        if value is _MISSING:
            return lambda decorated: self.register(name, decorated)
        if name in self and self[name] is not value:
            raise ValueError(f"{self.kind} {name!r} is already registered: a registry never changes what a name means")
        self[name] = value
        return value

    def valid(self, among: Callable[[Any], bool] | None = None) -> list[Hashable]:
        """The names, in registration order (those whose value passes ``among``, if given)."""
        return [name for name, value in self.items() if among is None or among(value)]

    def lookup(self, name: Hashable, among: Callable[[Any], bool] | None = None) -> Any:
        """What ``name`` names; a ValueError naming the valid names if it names nothing (of those
        whose value passes ``among``)."""
        valid = self.valid(among)
        if not _hashable(name) or name not in valid:
            raise ValueError(f"unknown {self.kind} {name!r}; valid: {', '.join(map(str, valid))}{self.note}")
        return self[name]

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {dict(self)!r})"


def _hashable(value: Any) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True
