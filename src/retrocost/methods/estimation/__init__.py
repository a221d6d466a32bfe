"""Estimation: input reconstruction and adaptive state estimation."""

from ..._lazy import submodule_getattr
from .ase import AdaptiveStateEstimator, StateEstimateResult

__all__ = ["AdaptiveStateEstimator", "StateEstimateResult"]

__getattr__ = submodule_getattr(__name__)    # submodules on first use (retrocost._lazy)
