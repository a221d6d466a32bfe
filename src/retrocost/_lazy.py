"""Subpackages imported on first attribute access (PEP 562 module ``__getattr__``).

``import retrocost`` stays light (no numba, python-control, SciPy or
matplotlib); ``rc.methods.estimation.fir_inverse`` still works without an
explicit import, as it did when the package imported everything up front.
"""

from __future__ import annotations

import importlib
import importlib.util

__all__ = ["submodule_getattr"]


def submodule_getattr(package: str, names: dict | None = None):
    """A module ``__getattr__`` for `package` that imports on first access.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : dict, optional
        Public name -> module (relative to `package`) that defines it; such a
        name is imported from its module. Any other name that is a submodule
        of `package` is imported as that submodule.

    Returns
    -------
    callable
        ``__getattr__(name)``; it stores what it found in the package, so each
        name is looked up once, and raises `AttributeError` otherwise.
    """
    names = names or {}

    def __getattr__(name: str):
        mod = importlib.import_module(package)
        if name in names:
            value = getattr(importlib.import_module(names[name], package), name)
        elif not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}"):
            value = importlib.import_module(f".{name}", package)
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        mod.__dict__[name] = value       # later look-ups skip this function
        return value

    return __getattr__
