"""Packages whose public names load their module on first use (PEP 562), so that
``import kinetrack`` and the command line do not pay for numba, pandas or scikit-learn.
Each package also imports the names under ``TYPE_CHECKING``, for type checkers and the
API reference."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable


def lazy_names(package: str, homes: dict[str, str]) -> tuple[Callable, Callable]:
    """``__getattr__`` and ``__dir__`` for ``package``: ``homes`` maps each public name to
    the module that defines it."""
    namespace = vars(sys.modules[package])

    def __getattr__(name: str):
        if name not in homes:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(homes[name]), name)
        namespace[name] = value  # later look-ups skip this function
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *homes})

    return __getattr__, __dir__
