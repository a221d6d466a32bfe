"""Nonlinear plants with several unknown physical parameters (model refinement of parameters).

Both are model copies whose adaptive input v is the vector of unknown
parameters, with compiled maps (`retrocost.core.compiled_model`), so a model
refinement runs a whole record in one kernel:

- `duffing`: a Duffing oscillator m x'' + c x' + k x + a x^3 = F with unknown
  damping c, linear stiffness k and cubic stiffness a; the position is measured.
- `cascaded_tanks`: two tanks in cascade with square-root (Torricelli) outflows,
  h1' = k1 u - k2 sqrt(h1), h2' = k3 sqrt(h1) - k4 sqrt(h2), with the four flow
  coefficients unknown; both levels are measured (from h2 alone the four are not
  identifiable: (k1, k2, k3) -> (s k1, sqrt(s) k2, k3 / sqrt(s)) with h1 -> s h1
  leaves h2 unchanged).

The equations are the standard ones; the numbers are reconstructed
(docs/ch04-model-refinement.md). The truth is the same model with the true
parameters held as the input, simulated by a separate instance.
"""

from __future__ import annotations

import numpy as np

from .._validation import check_real
from ..core._kernels import jit
from ..core.compiled_model import CompiledModelCopy, model_function

__all__ = ["duffing", "cascaded_tanks", "tanks_steady_state", "DUFFING_VALUES", "TANKS_VALUES",
           "TANK_LEVEL_FLOOR"]

#: Duffing oscillator (reconstructed): mass (kg), true damping c (N s/m), linear
#: stiffness k (N/m), cubic stiffness a (N/m^3); sample time (s) and RK4 substeps.
DUFFING_VALUES = {"m": 1.0, "c": 0.3, "k": 1.0, "a": 0.6, "dt": 0.1, "substeps": 2}

#: Cascaded tanks (reconstructed, after the cascaded-tanks benchmark form): true
#: pump coefficient k1 (cm/(V s)), outflow of tank 1 k2, inflow into tank 2 k3 and
#: outflow of tank 2 k4 (cm^0.5/s); sample time (s) and RK4 substeps.
TANKS_VALUES = {"k1": 0.02, "k2": 0.04, "k3": 0.035, "k4": 0.03, "dt": 4.0, "substeps": 2}

#: Levels (cm) below which sqrt(h) is held at sqrt(TANK_LEVEL_FLOOR) (an empty tank).
TANK_LEVEL_FLOOR = 1e-6


def duffing(*, m: float = DUFFING_VALUES["m"], dt: float = DUFFING_VALUES["dt"],
            substeps: int = DUFFING_VALUES["substeps"]) -> CompiledModelCopy:
    """m x'' + c x' + k x + a x^3 = F, x = [position (m), velocity (m/s)].

    v = [c, k, a] (the unknown parameters), w = [F] (N), y = [position].
    Discretized by RK4 with `substeps` steps per sample of `dt` s.
    """
    p = [check_real("duffing", "m", m, low=0.0, low_open=True)]
    return CompiledModelCopy(_duffing_fc, _duffing_fc_jac, _position_output,
                             _position_output_jacobian, p, nx=2, nv=3, ny=1, nw=1, dt=dt,
                             substeps=substeps, owner="duffing")


def cascaded_tanks(*, dt: float = TANKS_VALUES["dt"],
                   substeps: int = TANKS_VALUES["substeps"]) -> CompiledModelCopy:
    """h1' = k1 u - k2 sqrt(h1), h2' = k3 sqrt(h1) - k4 sqrt(h2), levels in cm.

    v = [k1, k2, k3, k4], w = [u] (pump voltage, V), y = [h1, h2]. RK4 with
    `substeps` steps per sample of `dt` s.
    """
    return CompiledModelCopy(_tanks_fc, _tanks_fc_jac, _levels_output, _levels_output_jacobian,
                             (), nx=2, nv=4, ny=2, nw=1, dt=dt, substeps=substeps,
                             owner="cascaded_tanks")


# -- Duffing (p = [m]), continuous time ------------------------------------------------------
@model_function("f")
def _duffing_fc(x, v, w, p, dx):
    c, k, a = v[0], v[1], v[2]
    dx[0] = x[1]
    dx[1] = (w[0] - c * x[1] - k * x[0] - a * x[0] * x[0] * x[0]) / p[0]


@model_function("jacobians")
def _duffing_fc_jac(x, v, w, p, Fx, Fv):
    m = p[0]
    Fx[0, 0] = 0.0
    Fx[0, 1] = 1.0
    Fx[1, 0] = -(v[1] + 3.0 * v[2] * x[0] * x[0]) / m
    Fx[1, 1] = -v[0] / m
    Fv[0, 0] = 0.0
    Fv[0, 1] = 0.0
    Fv[0, 2] = 0.0
    Fv[1, 0] = -x[1] / m
    Fv[1, 1] = -x[0] / m
    Fv[1, 2] = -x[0] * x[0] * x[0] / m


@model_function("output")
def _position_output(x, w, p, out):
    out[0] = x[0]


@model_function("output_jacobian")
def _position_output_jacobian(x, w, p, C):
    for j in range(C.shape[1]):
        C[0, j] = 0.0
    C[0, 0] = 1.0


# -- cascaded tanks (no constants), continuous time --------------------------------------------------
@jit
def _sqrt_level(h):
    """(sqrt(h), d sqrt(h) / dh), held at the floor for an empty tank."""
    if h > TANK_LEVEL_FLOOR:
        s = np.sqrt(h)
        return s, 0.5 / s
    return np.sqrt(TANK_LEVEL_FLOOR), 0.0


@model_function("f")
def _tanks_fc(x, v, w, p, dx):
    s1, _ = _sqrt_level(x[0])
    s2, _ = _sqrt_level(x[1])
    dx[0] = v[0] * w[0] - v[1] * s1
    dx[1] = v[2] * s1 - v[3] * s2


@model_function("jacobians")
def _tanks_fc_jac(x, v, w, p, Fx, Fv):
    s1, d1 = _sqrt_level(x[0])
    s2, d2 = _sqrt_level(x[1])
    Fx[0, 0] = -v[1] * d1
    Fx[0, 1] = 0.0
    Fx[1, 0] = v[2] * d1
    Fx[1, 1] = -v[3] * d2
    for j in range(4):
        Fv[0, j] = 0.0
        Fv[1, j] = 0.0
    Fv[0, 0] = w[0]
    Fv[0, 1] = -s1
    Fv[1, 2] = s1
    Fv[1, 3] = -s2


@model_function("output")
def _levels_output(x, w, p, out):
    out[0] = x[0]
    out[1] = x[1]


@model_function("output_jacobian")
def _levels_output_jacobian(x, w, p, C):
    C[0, 0] = 1.0
    C[0, 1] = 0.0
    C[1, 0] = 0.0
    C[1, 1] = 1.0


def tanks_steady_state(u: float, k=None) -> np.ndarray:
    """Levels [h1, h2] (cm) in equilibrium with a constant pump voltage u."""
    k1, k2, k3, k4 = (TANKS_VALUES[n] for n in ("k1", "k2", "k3", "k4")) if k is None else k
    h1 = (k1 * u / k2) ** 2
    return np.array([h1, (k3 * np.sqrt(h1) / k4) ** 2])
