"""Module attributes that import their home on first access (PEP 562).

The package and :mod:`acsf_torchrl.envs` name the env factories and experts without importing
dm_control or Meta-World until a user reaches for one.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(
    module: str, homes: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``module``: ``name`` comes from ``homes[name]``.

    The first access imports the home module and stores the value in ``module``'s globals, so
    later lookups skip ``__getattr__``.

    Examples:
        >>> import sys, types
        >>> mod = sys.modules["lazy_demo"] = types.ModuleType("lazy_demo")
        >>> mod.__getattr__, mod.__dir__ = lazy_attributes("lazy_demo", {"sqrt": "math"})
        >>> "sqrt" in dir(mod), "sqrt" in vars(mod), mod.sqrt(4.0), "sqrt" in vars(mod)
        (True, False, 2.0, True)
        >>> mod.cos
        Traceback (most recent call last):
        ...
        AttributeError: module 'lazy_demo' has no attribute 'cos'
        >>> del sys.modules["lazy_demo"]
    """
    namespace = sys.modules[module].__dict__

    def __getattr__(name: str) -> Any:
        if name not in homes:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(homes[name]), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *homes})

    return __getattr__, __dir__
