"""A small generic registry: built-ins register by decorator, plugins arrive by entry point."""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable, Iterator
from typing import Any, Generic, TypeVar

from quad_ctrl.errors import UnknownPluginError, escape_text

__all__ = ["Registry"]

T = TypeVar("T")


class Registry(Generic[T]):
    """Maps names to plugin classes.

    Args:
        kind: what is registered ("controller", "disturbance"), used in messages.
        entry_point_group: importlib entry-point group scanned once, lazily, for plugins.
    """

    def __init__(
        self,
        kind: str,
        entry_point_group: str | None = None,
        check: Callable[[Any], None] | None = None,
    ) -> None:
        self.kind = kind
        self.entry_point_group = entry_point_group
        #: raises (TypeError) for an entry point's object that cannot be a plugin of this kind
        self.check = check
        self._items: dict[str, T] = {}
        self._origin: dict[str, str] = {}
        self._loaded_entry_points = entry_point_group is None
        #: plugins that failed to load: {"name", "entry_point", "distribution", "error"}
        self.errors: list[dict[str, str]] = []

    def register(self, name: str, *, origin: str = "quad_ctrl") -> Callable[[T], T]:
        """Decorator registering ``obj`` under ``name``; a duplicate name raises ValueError."""

        def deco(obj: T) -> T:
            self.add(name, obj, origin=origin)
            return obj

        return deco

    def add(self, name: str, obj: T, *, origin: str = "quad_ctrl", replace: bool = False) -> None:
        """Register ``obj`` under ``name`` (ValueError if the name is taken).

        ``replace``: a name this ``origin`` registered before is registered again (a notebook
        cell run twice); a name another origin holds, a built-in's above all, is still refused.
        """
        plain = isinstance(name, str) and name.isascii()  # isalnum() alone admits 'x²', 'ж'
        if not plain or not name.replace("_", "").replace("-", "").isalnum():
            raise ValueError(
                f"invalid {self.kind} name {name!r} (ASCII letters, digits, '_' and '-' only)"
            )
        if name in self._items and not (replace and self._origin[name] == origin):
            hint = "" if replace else "; add(..., replace=True) registers it again from its origin"
            raise ValueError(
                f"{self.kind} {name!r} is already registered (by {self._origin[name]}){hint}"
            )
        self._items[name] = obj
        self._origin[name] = origin

    def _load_entry_points(self) -> None:
        if self._loaded_entry_points:
            return
        self._loaded_entry_points = True
        assert self.entry_point_group is not None
        try:
            eps = list(importlib.metadata.entry_points(group=self.entry_point_group))
        except Exception as exc:  # a broken installed distribution's metadata
            self._report("*", self.entry_point_group, "?", exc)
            return
        from quad_ctrl.plugin_guard import quiet_stdout

        for ep in eps:
            dist = ep.dist.name if ep.dist else "?"
            if ep.name in self._items:  # a plugin may not shadow a built-in or another plugin
                prev = self._origin[ep.name]
                if prev == f"entry point {ep.value} ({dist})":
                    continue  # the same entry point seen twice (a distribution on two paths)
                taken = (
                    f"a built-in {self.kind} (built-ins win)"
                    if prev == "quad_ctrl"
                    else f"already provided by {prev} (the first found wins)"
                )
                self._report(ep.name, ep.value, dist, f"name {ep.name!r} is {taken}")
                continue
            try:
                with quiet_stdout():  # a plugin printing on import cannot corrupt stdout JSON
                    obj = ep.load()
                    if self.check is not None:
                        self.check(obj)
                self.add(ep.name, obj, origin=f"entry point {ep.value} ({dist})")
            except (Exception, SystemExit) as exc:  # its import raised: skipped, reported once
                self._report(ep.name, ep.value, dist, exc)

    def _report(self, name: str, value: str, dist: str, exc: BaseException | str) -> None:
        """Record and print (once, on stderr, escaped) a plugin that was skipped.

        ``exc``: what its import or check raised, or (a str) why its name was refused.
        """
        import sys

        clash = isinstance(exc, str)
        error = escape_text(exc if clash else f"{type(exc).__name__}: {exc}")
        self.errors.append(
            {"name": name, "entry_point": value, "distribution": dist, "error": error}
        )
        what = "is not registered" if clash else "failed to load and is skipped"
        print(
            f"quad-ctrl: warning: {self.kind} plugin {escape_text(name)!r} (entry point "
            f"{escape_text(value)}, distribution {escape_text(dist)}) {what}: {error}",
            file=sys.stderr,
        )

    def get(self, name: str) -> T:
        """The object registered as ``name``; UnknownPluginError lists the valid names."""
        self._load_entry_points()
        try:
            return self._items[name]
        except KeyError:
            valid = ", ".join(sorted(self._items))
            for e in self.errors:
                if e["name"] == name:  # an installed plugin that could not be loaded
                    raise UnknownPluginError(
                        f"{self.kind} plugin {name!r} (entry point "
                        f"{escape_text(e['entry_point'])}, distribution "
                        f"{escape_text(e['distribution'])}) failed to load: "
                        f"{e['error']}; valid: {valid}"
                    ) from None
            raise UnknownPluginError(f"unknown {self.kind} {name!r}; valid: {valid}") from None

    def origin(self, name: str) -> str:
        """Where ``name`` came from (``quad_ctrl`` or an entry point)."""
        self._load_entry_points()
        return self._origin[name]

    def names(self) -> list[str]:
        """Sorted registered names (entry points included)."""
        self._load_entry_points()
        return sorted(self._items)

    def __contains__(self, name: object) -> bool:
        self._load_entry_points()
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())
