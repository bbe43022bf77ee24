"""Lazy public names (PEP 562): a package imports a submodule only when a name from it is used.

This is how "simulate only the effects a scene calls for" starts: importing ``stokestrap``
or ``bisolver`` costs nothing until a component is actually touched.
"""
from __future__ import annotations

import importlib
from typing import Callable


def lazy_exports(package: str, table: dict[str, str]) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """Return ``(__getattr__, __dir__)`` for ``package`` from ``{name: "submodule:attr"}``."""

    def __getattr__(name: str) -> object:
        try:
            target = table[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        mod_name, _, attr = target.partition(":")
        mod = importlib.import_module(f"{package}.{mod_name}")
        return getattr(mod, attr or name)

    def __dir__() -> list[str]:
        return sorted(table)

    return __getattr__, __dir__
