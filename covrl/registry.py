"""Registries of named, configurable pieces (baselines, models): each registers where it is
defined, and its package imports every module in it, so no other file lists the names."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Entry:
    """What a name stands for: ``build`` (a class or a builder function) and ``schema``, the
    dataclass that types its config (Hydra's ``<name>_schema``)."""

    build: Callable
    schema: type


class Registry(dict):
    """``name -> Entry``; :meth:`register` is the decorator that adds one."""

    def __init__(self, kind: str, schema: type):
        super().__init__()
        self.kind, self.schema = kind, schema

    def register(self, name: str, schema: type | None = None) -> Callable:
        """Register the decorated class or function as ``<kind>=<name>``, its config typed by
        ``schema`` (default: the kind's base schema)."""
        def add(build: Callable) -> Callable:
            if name in self:
                raise ValueError(f"{self.kind} {name!r} is registered twice")
            self[name] = Entry(build, schema or self.schema)
            return build
        return add


def import_all(package: str, path: Iterable[str]) -> None:
    """Import every module of ``package`` (its ``__path__``), so that each registers itself."""
    for module in pkgutil.iter_modules(path):
        importlib.import_module(f"{package}.{module.name}")
