"""One registry pattern for models, produce types, methods, force laws, scenes, detectors, volume
estimators and grasp planners.

A duplicate name raises; an unknown name raises listing the known ones; aliases resolve to
their canonical name.

Registries live in the layer that defines what they hold, and layers above fill those that
name a ``plugins`` entry-point group: the modules a distribution's metadata lists in that
group are imported the first time the registry is read, and each adds its entries on import.
``dfgrasp.learned`` adds its method (``dfgrasp.methods``), volume estimators
(``dfgrasp.estimators``) and grasp planner (``dfgrasp.grasp_planners``) this way; another
package adds its own in the same groups, without dfgrasp importing it. A registry loads its
own group only, so reading the methods imports no estimator (nor open3d with it).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from importlib.metadata import entry_points
from typing import Generic, TypeVar

from dfgrasp.errors import ConfigError, UnknownNameError

T = TypeVar("T")
_loaded: set[str] = set()  # the entry-point groups imported in this process


def load_plugins(group: str) -> None:
    """Import every entry point of ``group`` once per process (each registers its entries on
    import)."""
    if group in _loaded:
        return
    _loaded.add(group)
    for entry in entry_points(group=group):
        try:
            entry.load()
        except Exception as exc:
            raise ConfigError(f"the dfgrasp plugin {entry.name!r} ({entry.value}) does not "
                              f"load: {type(exc).__name__}: {exc}") from exc


class Registry(Generic[T]):
    """``plugins``: the entry-point group through which layers above add to this registry
    (loaded when it is first read); None for a registry only its own layer fills."""

    def __init__(self, kind: str, plugins: str | None = None) -> None:
        self.kind = kind
        self.plugins = plugins
        self._items: dict[str, T] = {}
        self._aliases: dict[str, str] = {}

    def _complete(self) -> None:
        if self.plugins is not None:
            load_plugins(self.plugins)

    def add(self, name: str, item: T, aliases: tuple[str, ...] = ()) -> T:
        for key in (name, *aliases):
            if key in self._items or key in self._aliases:
                raise ConfigError(f"duplicate {self.kind} name {key!r}")
        self._items[name] = item
        for alias in aliases:
            self._aliases[alias] = name
        return item

    def register(self, name: str, aliases: tuple[str, ...] = ()) -> Callable[[T], T]:
        """Decorator form of :meth:`add`."""

        def deco(item: T) -> T:
            return self.add(name, item, aliases)

        return deco

    def canonical(self, name: str) -> str:
        self._complete()
        if name in self._items:
            return name
        if name in self._aliases:
            return self._aliases[name]
        known = ", ".join(self.names())
        raise UnknownNameError(f"unknown {self.kind} {name!r}; known: {known}")

    def get(self, name: str) -> T:
        return self._items[self.canonical(name)]

    def names(self) -> list[str]:
        self._complete()
        return list(self._items)

    def aliases_of(self, name: str) -> list[str]:
        self._complete()
        return [a for a, target in self._aliases.items() if target == name]

    def __contains__(self, name: object) -> bool:
        self._complete()
        return name in self._items or name in self._aliases

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def items(self) -> list[tuple[str, T]]:
        self._complete()
        return list(self._items.items())
