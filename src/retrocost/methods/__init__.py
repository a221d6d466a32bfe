"""Methods built on the engine: control, estimation, identification."""

from .._lazy import submodule_getattr

__getattr__ = submodule_getattr(__name__)    # submodules on first use (retrocost._lazy)
