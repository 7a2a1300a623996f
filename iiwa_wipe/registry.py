"""The one registry idiom: every kind of thing a trial is made of (robots, surfaces, tools, materials,
controllers, stages, metrics, sinks) has one `Registry`, in the module that defines the kind, and an
entry is added to it with `register`, as a call or as a decorator:

    TOOLS.register("brush", BRUSH)           # an entry
    @METRICS.register("peak_force_n", ...)   # a decorated function, with the kind's own fields

The built-in entries are registered beside their definitions; a new one is its own module that
registers it (docs/architecture.md has the table, tests/test_registries.py adds a throw-away entry of
every kind in a temporary module). The config, the CLI and the docs read the names from the registry,
so no second list names them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

T = TypeVar("T")


class Registry(Generic[T]):
    """Entries of one kind by name, in the order they were registered. `make`, where given, turns
    `register`'s arguments into the entry (a kind whose entries carry fields of their own: a metric's
    meaning, a stage's slot), and is called as make(name, thing, **fields)."""

    def __init__(self, kind: str, make: Callable[..., T] | None = None):
        self.kind = kind
        self._make = make
        self._entries: dict[str, T] = {}

    def register(self, name: str, thing=None, **fields):
        """Add `thing` under `name` and return it; with no `thing`, a decorator that adds what it
        decorates. A name registered twice is refused (a module imported twice registers nothing new:
        the same entry again is accepted)."""
        if thing is None:

            def decorator(decorated):
                self.register(name, decorated, **fields)
                return decorated

            return decorator
        entry = thing if self._make is None else self._make(name, thing, **fields)
        if name in self._entries:
            if self._entries[name] == entry:
                return entry
            raise ValueError(f"{self.kind} {name!r} is registered already")
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove an entry (what a test that registered a throw-away one calls after it)."""
        del self._entries[name]

    def __getitem__(self, name: str) -> T:
        try:
            return self._entries[name]
        except KeyError:
            known = ", ".join(map(str, self._entries))
            raise ValueError(f"unknown {self.kind} {name!r}; {self.kind}s: {known}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def names(self) -> tuple[str, ...]:
        return tuple(self._entries)

    def items(self) -> list[tuple[str, T]]:
        return list(self._entries.items())

    def values(self) -> list[T]:
        return list(self._entries.values())
