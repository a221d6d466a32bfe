"""Model copies: the known model a method runs beside the measured system.

Input reconstruction, model refinement and state estimation all drive a copy
of the known model with the output v of an adaptive subsystem (and with the
known, measured inputs w), and compare its output with the measurement
(DESIGN.md). A model copy is a pure map: it holds no state of its own; the
method owns the state x.

- `LinearModelCopy`: x(k+1) = A x + Bv v + Bw w, y = C x + Dw w.
- `NonlinearModelCopy`: x(k+1) = f(x, v, w), y = h(x, w), for callables f, h.
- `rk4`: fixed-step Runge-Kutta discretization of x' = fc(x, v, w).
"""

from __future__ import annotations

import numpy as np

from .._validation import check_int, check_real, fail
from .lti import as_discrete_ss

__all__ = ["LinearModelCopy", "NonlinearModelCopy", "as_model_copy", "rk4"]


class LinearModelCopy:
    """Linear model with adaptive input v and known input w.

    Parameters
    ----------
    sys : control.LTI or (A, B, C, D)
        Discrete-time model; its inputs are split into the adaptive channels
        `v_inputs` and the known channels `w_inputs`. D must be zero on the
        adaptive channels (the adaptive signal acts with at least one step delay).
    v_inputs : sequence of int, optional
        Input indices driven by the adaptive subsystem (default: all).
    w_inputs : sequence of int, optional
        Input indices of known inputs (default: the others).

    Attributes
    ----------
    A, Bv, Bw, C, Dw : ndarray
    nx, nv, nw, ny : int
    """

    def __init__(self, sys, *, v_inputs=None, w_inputs=None, owner: str = "LinearModelCopy"):
        ss = as_discrete_ss(sys, owner, "model")
        m = ss.ninputs
        v = list(range(m)) if v_inputs is None else [int(i) for i in np.atleast_1d(v_inputs)]
        w = ([i for i in range(m) if i not in v] if w_inputs is None
             else [int(i) for i in np.atleast_1d(w_inputs)])
        if not v or set(v) & set(w) or not set(v) | set(w) <= set(range(m)):
            raise fail(owner, "v_inputs", f"disjoint input indices within 0..{m - 1}",
                       (v_inputs, w_inputs))
        if np.any(ss.D[:, v]):
            raise fail(owner, "model", "without feedthrough from the adaptive inputs (D[:, v] = 0)",
                       ss.D)
        self.A, self.C = ss.A, ss.C
        self.Bv, self.Bw = ss.B[:, v], ss.B[:, w]
        self.Dw = ss.D[:, w]
        self.dt = ss.dt
        self.v_inputs, self.w_inputs = v, w
        self.nx, self.nv, self.nw, self.ny = ss.nstates, len(v), len(w), ss.noutputs

    def output(self, x, w=None) -> np.ndarray:
        y = self.C @ x
        return y + self.Dw @ w if self.nw else y

    def advance(self, x, v, w=None) -> np.ndarray:
        x_next = self.A @ x + self.Bv @ v
        return x_next + self.Bw @ w if self.nw else x_next

    def markov_parameters(self, n: int) -> np.ndarray:
        """H_i = C A^(i-1) Bv, i = 1..n, from the adaptive input to the output."""
        from .lti import markov_parameters
        return markov_parameters((self.A, self.Bv, self.C, np.zeros((self.ny, self.nv))), n)

    def linearization(self, x=None, v=None, w=None):
        """(A, Bv, C): the model itself."""
        return self.A, self.Bv, self.C


class NonlinearModelCopy:
    """Nonlinear discrete-time model x(k+1) = f(x, v, w), y = h(x, w).

    Parameters
    ----------
    f : callable (x, v, w) -> x_next
    h : callable (x, w) -> y
    nx, nv, ny : int
    nw : int
        Number of known inputs (0 if none; then w is passed as an empty array).
    jacobians : callable (x, v, w) -> (A, Bv, C), optional
        Linearization, used for Markov-parameter guesses of G_f; central
        differences are used when not given.
    dt : float, optional
        Sample time in seconds (e.g. that of `rk4`); whole-run results then
        give ``time`` in seconds. None: unknown (time in samples).
    """

    def __init__(self, f, h, *, nx, nv, ny, nw=0, jacobians=None, dt=None,
                 owner: str = "NonlinearModelCopy"):
        if not callable(f) or not callable(h):
            raise fail(owner, "f", "callables f(x, v, w) and h(x, w)", (f, h))
        self.f, self.h, self.jacobians = f, h, jacobians
        self.nx = check_int(owner, "nx", nx, minimum=1)
        self.nv = check_int(owner, "nv", nv, minimum=1)
        self.ny = check_int(owner, "ny", ny, minimum=1)
        self.nw = check_int(owner, "nw", nw, minimum=0)
        self.dt = None if dt is None else check_real(owner, "dt", dt, low=0.0, low_open=True)

    def output(self, x, w=None) -> np.ndarray:
        return np.asarray(self.h(x, _w(w, self.nw)), dtype=float).reshape(self.ny)

    def advance(self, x, v, w=None) -> np.ndarray:
        return np.asarray(self.f(x, v, _w(w, self.nw)), dtype=float).reshape(self.nx)

    def linearization(self, x, v=None, w=None, eps: float = 1e-6):
        """(A, Bv, C) at (x, v, w), from `jacobians` or central differences."""
        v = np.zeros(self.nv) if v is None else np.asarray(v, dtype=float)
        w = _w(w, self.nw)
        x = np.asarray(x, dtype=float)
        if self.jacobians is not None:
            return tuple(np.asarray(M, dtype=float) for M in self.jacobians(x, v, w))
        A = np.empty((self.nx, self.nx))
        Bv = np.empty((self.nx, self.nv))
        C = np.empty((self.ny, self.nx))
        for i in range(self.nx):
            dx = np.zeros(self.nx)
            dx[i] = eps * max(1.0, abs(x[i]))
            A[:, i] = (self.advance(x + dx, v, w) - self.advance(x - dx, v, w)) / (2 * dx[i])
            C[:, i] = (self.output(x + dx, w) - self.output(x - dx, w)) / (2 * dx[i])
        for i in range(self.nv):
            dv = np.zeros(self.nv)
            dv[i] = eps * max(1.0, abs(v[i]))
            Bv[:, i] = (self.advance(x, v + dv, w) - self.advance(x, v - dv, w)) / (2 * dv[i])
        return A, Bv, C

    def markov_parameters(self, n: int, x=None, v=None, w=None) -> np.ndarray:
        """Markov parameters of the linearization at (x, v, w) (x = 0 by default)."""
        from .lti import markov_parameters
        x = np.zeros(self.nx) if x is None else x
        A, Bv, C = self.linearization(x, v, w)
        return markov_parameters((A, Bv, C, np.zeros((self.ny, self.nv))), n)


def as_model_copy(model, owner: str = "model", **kwargs):
    """Accept a model copy, or a linear system (converted to `LinearModelCopy`)."""
    if isinstance(model, (LinearModelCopy, NonlinearModelCopy)):
        return model
    return LinearModelCopy(model, owner=owner, **kwargs)


def rk4(fc, dt: float, substeps: int = 1):
    """Discretize x' = fc(x, v, w) by `substeps` classical RK4 steps per sample dt.

    Returns f(x, v, w) -> x(k+1), holding v and w constant over the sample.
    """
    h = dt / substeps

    def f(x, v, w):
        x = np.asarray(x, dtype=float)
        for _ in range(substeps):
            k1 = fc(x, v, w)
            k2 = fc(x + 0.5 * h * k1, v, w)
            k3 = fc(x + 0.5 * h * k2, v, w)
            k4 = fc(x + h * k3, v, w)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    return f


def _w(w, nw):
    if w is None:
        return np.zeros(nw)
    return np.asarray(w, dtype=float).reshape(nw)
