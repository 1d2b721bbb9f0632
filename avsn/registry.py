"""Every "name -> implementation" table of the project, in one style: ``"module:attr"`` strings.

A part's interface module (the policy base, the detector protocol) imports no implementation:
the implementations are named here by import path and imported only when asked for, so
``avsn.runtime`` never pulls in torch or pybullet, and no import circle can form. The names are
known without importing anything, so a command can validate a run config before it starts.

    from avsn.registry import POLICIES
    POLICIES.names()                       # ('dreamer', 'goal_seek_scan', 'nav2', ...)
    factory = POLICIES.load("nav2")        # imports the module, returns the attribute
    POLICIES.check("nav3", where="roles.rl.params.policy")   # UnknownNameError naming the key

A table may also take ``"package.module:attr"`` directly where a name is expected (a user's own
class), as run configs always could.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable
from typing import Any


class UnknownNameError(LookupError):
    """A name that no table entry has (and that is not a ``module:attr`` path)."""


class RegistryLoadError(ImportError):
    """A table entry (or a ``module:attr`` path) that does not import or lacks its attribute."""


class Registry:
    """One table: ``kind`` (what the names name, for messages) and ``name -> "module:attr"``."""

    def __init__(self, kind: str, entries: dict[str, str] | None = None):
        self.kind = kind
        self._entries: dict[str, str] = {}
        for name, target in (entries or {}).items():
            self.register(name, target)

    def register(self, name: str, target: str) -> None:
        """Add ``name``; a second registration of the same name with another target is a bug."""
        if ":" not in target:
            raise ValueError(f"{self.kind} {name!r}: target {target!r} is not 'module:attr'")
        old = self._entries.get(name)
        if old is not None and old != target:
            raise ValueError(f"{self.kind} {name!r} is already registered as {old!r}")
        self._entries[name] = target

    def names(self) -> tuple[str, ...]:
        return tuple(sorted(self._entries))

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def target(self, name: str, *, where: str | None = None) -> str:
        """The ``module:attr`` for ``name`` (or ``name`` itself when it is such a path)."""
        if name in self._entries:
            return self._entries[name]
        if isinstance(name, str) and ":" in name:
            return name
        at = f"{where}: " if where else ""
        raise UnknownNameError(
            f"{at}unknown {self.kind} {name!r} (known: {', '.join(self.names())}, or 'module:attr')"
        )

    def check(self, name: str, *, where: str | None = None) -> None:
        """Raise :class:`UnknownNameError` (naming ``where``, e.g. a config key path) unless known."""
        self.target(name, where=where)

    def load(self, name: str, *, where: str | None = None) -> Any:
        """Import the entry's module and return its attribute."""
        target = self.target(name, where=where)
        module_name, _, attr = target.partition(":")
        at = f"{where}: " if where else ""
        try:
            module = importlib.import_module(module_name)
        except ImportError as e:
            raise RegistryLoadError(f"{at}{self.kind} {name!r}: cannot import {module_name} ({e})") from e
        try:
            return getattr(module, attr)
        except AttributeError:
            raise RegistryLoadError(f"{at}{self.kind} {name!r}: {module_name} has no {attr!r}") from None

    def extend(self, entries: Iterable[tuple[str, str]]) -> None:
        for name, target in entries:
            self.register(name, target)
