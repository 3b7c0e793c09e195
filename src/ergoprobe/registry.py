"""One registry per kind of component (controllers, estimators, worlds), in the manner of
:func:`ergoprobe.world.shapes.register_shape`: a component is added by one decorator in the
file that defines it, next to its settings dataclass; nothing else lists it by name.

Depends only on :mod:`ergoprobe.errors`; the built-in components register themselves when
their package is imported, which :meth:`Registry.names` does on first use.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, is_dataclass
from typing import Any, TypeVar

from ergoprobe.errors import ConfigError

F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class Entry:
    """One registered component.

    Attributes
    ----------
    name
        The name used in configuration files and on the command line.
    factory
        Builds the component (the signature depends on the kind, see the registry's ``doc``).
    settings
        The frozen dataclass of its parameters, or ``None`` when it has none.
    key
        The run-configuration sub-table that holds ``settings`` (several components may
        share one, as the baselines share ``baselines``).
    reads
        Other components' sub-tables this one reads as its own (the team world reads the
        ``array`` table, the array world the ``probes`` table).
    """

    name: str
    factory: Callable[..., Any]
    settings: type | None
    key: str | None
    reads: tuple[str, ...] = ()


class Registry:
    """Named factories of one kind of component.

    Parameters
    ----------
    kind
        ``"controller"``, ``"estimator"`` or ``"world"`` (used in error messages).
    packages
        Modules whose import registers the built-in components.
    doc
        The factory signature, for error messages and docs.
    """

    def __init__(self, kind: str, packages: tuple[str, ...], doc: str):
        self.kind = kind
        self.packages = packages
        self.doc = doc
        self._entries: dict[str, Entry] = {}

    def register(
        self, name: str, settings: type | None = None, key: str | None = None, reads: tuple[str, ...] = ()
    ) -> Callable[[F], F]:
        """Decorator registering ``factory`` under ``name``.

        Parameters
        ----------
        name
            The component's name.
        settings
            Its parameters: a frozen dataclass whose fields all have defaults. A run
            configuration holds an instance of it as the sub-table ``key``.
        key
            Name of that sub-table; defaults to ``name``.
        reads
            Other components' sub-tables the component reads as its own settings.
        """
        if settings is not None and not is_dataclass(settings):
            raise TypeError(f"settings of {self.kind} {name!r} must be a dataclass, got {settings!r}")
        table = (key or name) if settings is not None else None

        def deco(factory: F) -> F:
            old = self._entries.get(name)
            if old is not None and old.factory is not factory:
                raise ValueError(f"{self.kind} {name!r} is already registered")
            self._entries[name] = Entry(name, factory, settings, table, tuple(reads))
            return factory

        return deco

    def _load(self) -> None:
        for pkg in self.packages:
            importlib.import_module(pkg)

    def names(self) -> tuple[str, ...]:
        """Every registered name, in registration order."""
        self._load()
        return tuple(self._entries)

    def get(self, name: str) -> Entry:
        """The entry of ``name``; an unknown name is a :class:`ConfigError` listing the allowed."""
        self._load()
        if name not in self._entries:
            raise ConfigError(f"unknown {self.kind} {name!r}; allowed: {', '.join(self._entries)}", key=self.kind)
        return self._entries[name]

    def owners(self, table: str) -> tuple[str, ...]:
        """The names of the components whose settings the sub-table ``table`` holds (its own
        ``key`` or one it ``reads``), in registration order."""
        self._load()
        return tuple(e.name for e in self._entries.values() if table == e.key or table in e.reads)

    def tables(self) -> dict[str, type]:
        """Sub-table name -> settings dataclass of every registered component that has one."""
        self._load()
        out: dict[str, type] = {}
        for e in self._entries.values():
            if e.key is None or e.settings is None:
                continue
            if out.setdefault(e.key, e.settings) is not e.settings:
                raise ValueError(f"{self.kind} {e.name!r}: table {e.key!r} already holds {out[e.key].__name__}")
        return out


CONTROLLERS = Registry("controller", ("ergoprobe.control",), "(dynamics, basis, config: RunConfig) -> Controller")
ESTIMATORS = Registry("estimator", ("ergoprobe.estimate",), "(bounds (n, 2), config: RunConfig) -> Estimator")
WORLDS = Registry("world", ("ergoprobe.worlds",), "(scene: Scene, config: RunConfig) -> World")

#: ``@register_controller("name", settings=MyConfig)`` on a factory ``(dynamics, basis, config) -> Controller``.
register_controller = CONTROLLERS.register
#: ``@register_estimator("name", settings=MyConfig)`` on a factory ``(bounds, config) -> Estimator``.
register_estimator = ESTIMATORS.register
#: ``@register_world("name", settings=MyConfig)`` on a factory ``(scene, config) -> World``.
register_world = WORLDS.register
