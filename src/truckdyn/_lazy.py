"""Names of a package imported from its submodules on first use (:pep:`562`).

A package lists which submodule defines each public name; :func:`lazy_names` gives it the
module-level ``__getattr__`` and ``__dir__`` that import the submodule when a name is first
asked for and keep the value in the package's namespace, so later lookups cost nothing.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def lazy_names(package: str, namespace: dict[str, Any], modules: Mapping[str, Iterable[str]],
               public: Iterable[str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package`` (its ``globals()`` as ``namespace``), where
    ``modules`` maps each submodule to the names it defines and ``public`` is ``__all__``."""
    where = {name: mod for mod, names in modules.items() for name in names}
    listed = tuple(public)

    def getattr_(name: str) -> Any:
        mod = where.get(name)
        if mod is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{mod}"), name)
        namespace[name] = value
        return value

    def dir_() -> list[str]:
        return sorted(set(namespace) | set(listed))

    return getattr_, dir_
