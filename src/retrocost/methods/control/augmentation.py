"""RCAC as an adaptive augmentation of a fixed controller (dissertation ch. X).

The fixed controller (e.g. a missile autopilot) stays in the loop; RCAC adds
u(k) to its output. The performance is the tracking error of the loop's main
output against a reference model (the nominal linear closed loop driven by the
same command) or against the command itself; the target filter G_f holds the
Markov parameters of the *closed loop* from u to the performance, which is
the modeling information RCAC needs (ALGORITHMS.md). An optional second
performance channel penalizes the sample-to-sample change of an auxiliary
output (the "oscillation penalty" of the chapter X captions, reconstructed).
"""

from __future__ import annotations

import math

import numpy as np

from ..._validation import (as_finite_vector, check_bool, check_choice, check_int, check_real,
                            check_size, fail)
from ...core.base import StreamingBase
from ...core.lti import as_discrete_ss, markov_parameters
from .rcac import RCAC

__all__ = ["RCACAugmentation"]

_FOLLOW = ("reference", "command")


class RCACAugmentation(StreamingBase):
    """RCAC added to a fixed controller's output, model-following performance.

    With the closed loop x(k+1) = A x + B_r r + B_u u, y = C x (+ D r), the
    augmentation computes each sample

    - y_ref(k): the closed loop's output 0 driven by r alone (reference model);
    - z_1(k) = z_scale (y_ref(k) - y_0(k))  (``follow="reference"``) or
      z_scale (r(k) - y_0(k))  (``follow="command"``);
    - z_2(k) = osc_weight y_scale (y_1(k) - y_1(k-1))  if ``osc_weight > 0``;
    - u(k) = RCAC.step(z, y=[z_1, y_scale y_1], u_applied), limited to ``u_limit``;

    and G_f(q) = sum_i N_i q^-i with N_i the Markov parameters of the closed
    loop from u to z (nf taps).

    Parameters
    ----------
    closed_loop : control.LTI or (A, B, C, D)
        Discrete closed loop with inputs [r, u] and outputs [y_0, y_1, ...]
        (e.g. `retrocost.systems.missile.linear_closed_loop`).
    nc : int
        RCAC controller order.
    nf : int
        Number of Markov parameters in G_f (cover the nonminimum-phase undershoot).
    follow : {"reference", "command"}
        What y_0 must follow.
    z_scale : float
        Scale of the tracking error (e.g. 1/g for accelerations in m/s^2).
    y_scale : float
        Scale of the auxiliary output y_1 in the regressor and in z_2.
    osc_weight : float
        Weight of the oscillation penalty z_2 (0: lz = 1).
    integrator : bool
        Integrator of z in the RCAC regressor.
    Rtheta, Ru, lam, hold : see `RCAC`
    u_limit : float, optional
        |u| limit of the augmentation's output (None: unlimited).

    Attributes
    ----------
    rcac : RCAC
        The adaptive controller (its theta, P, zhat are readable).
    Nf : ndarray, shape (nf, lz, 1)
        Target-filter numerators.
    z : ndarray, shape (lz,)
        Last performance.
    y_ref : float
        Last reference-model output.
    theta : ndarray
        ``rcac.theta``.
    """

    _state_attrs = ("x_ref", "y_ref", "z", "_y1_prev", "k")
    _state_children = ("rcac",)

    def __init__(self, closed_loop, *, nc=4, nf=20, follow="reference", z_scale=1.0,
                 y_scale=1.0, osc_weight=0.0, integrator=False, Rtheta=1.0, Ru=0.0,
                 lam=1.0, hold=0, u_limit=None):
        own = "RCACAugmentation"
        self.closed_loop = closed_loop
        self.nc = check_int(own, "nc", nc, minimum=1)
        self.nf = check_int(own, "nf", nf, minimum=1)
        self.follow = check_choice(own, "follow", follow, _FOLLOW)
        self.z_scale = check_real(own, "z_scale", z_scale, low=0.0, low_open=True)
        self.y_scale = check_real(own, "y_scale", y_scale, low=0.0, low_open=True)
        self.osc_weight = check_real(own, "osc_weight", osc_weight, low=0.0)
        self.integrator = integrator
        check_bool(own, "integrator", integrator)
        self.Rtheta = Rtheta
        self.Ru = Ru
        self.lam = lam
        self.hold = hold
        self.u_limit = None if u_limit is None else check_real(own, "u_limit", u_limit,
                                                               low=0.0, low_open=True)
        ss = as_discrete_ss(closed_loop, own, "closed_loop")
        check_size(own, "nf", 8.0 * self.nf * (ss.noutputs * ss.ninputs + 4), nf,
                   what=f"{self.nf} Markov parameters")
        if ss.ninputs != 2 or ss.noutputs < 2:
            raise fail(own, "closed_loop", "a system with inputs [r, u] and >= 2 outputs",
                       f"{ss.ninputs} inputs, {ss.noutputs} outputs")
        if np.any(ss.D[:2, 1]):
            raise fail(own, "closed_loop", "strictly proper from u to y_0, y_1 (D[:2, 1] = 0)",
                       ss.D)
        self._A, self._Br = ss.A, ss.B[:, 0].copy()
        self._C0, self._D0 = ss.C[0].copy(), float(ss.D[0, 0])
        H = markov_parameters(ss, self.nf)               # H[i - 1] = H_i, (nf, ny, 2)
        rows = [-self.z_scale * H[:, 0, 1]]              # z_1 = -z_scale y_0 + ...
        if self.osc_weight > 0:                          # z_2 = w (1 - q^-1) y_1: H_i - H_(i-1)
            h1 = np.concatenate([[0.0], H[:, 1, 1]])
            rows.append(self.osc_weight * self.y_scale * np.diff(h1))
        self.lz = len(rows)
        self.Nf = np.stack(rows, axis=1)[:, :, None]     # (nf, lz, 1)
        self.rcac = RCAC(self.nc, self.Nf, ly=2, integrator=integrator, Rtheta=Rtheta,
                         Ru=Ru, lam=lam, hold=hold)
        self._zb = np.zeros(self.lz)
        self._yb = np.zeros(2)
        self._ub = np.zeros(1)
        self.reset()

    def reset(self) -> None:
        """Zero the reference model and reset RCAC."""
        self.rcac.reset()
        self.x_ref = np.zeros(self._A.shape[0])
        self.y_ref = 0.0
        self.z = np.zeros(self.lz)
        self._y1_prev = 0.0
        self.k = 0

    @property
    def theta(self) -> np.ndarray:
        return self.rcac.theta

    def step(self, r, y0, y1, u_applied=None) -> float:
        """One sample: command r(k), outputs y_0(k), y_1(k); returns u(k).

        Parameters
        ----------
        r : float
            Command of the fixed loop (e.g. a_c, m/s^2).
        y0 : float
            Main output (e.g. a_n, m/s^2).
        y1 : float
            Auxiliary measured output (e.g. q, rad/s).
        u_applied : float, optional
            Increment actually applied at k-1 (after downstream limits).

        Returns
        -------
        u : float
        """
        r = _scalar("r", r)
        y0 = _scalar("y0", y0)
        y1 = _scalar("y1", y1)
        if u_applied is not None:
            u_applied = _scalar("u_applied", u_applied)
        y_ref = float(self._C0 @ self.x_ref) + self._D0 * r
        target = y_ref if self.follow == "reference" else r
        zb = self._zb
        zb[0] = self.z_scale * (target - y0)
        if self.lz == 2:
            zb[1] = self.osc_weight * self.y_scale * (y1 - self._y1_prev)
        self._yb[0] = zb[0]
        self._yb[1] = self.y_scale * y1
        if u_applied is None:
            ua = None
        else:
            self._ub[0] = u_applied
            ua = self._ub
        u = float(self.rcac.step(zb, y=self._yb, u_applied=ua)[0])
        # state updates after RCAC accepted the sample
        self.x_ref = self._A @ self.x_ref + self._Br * r
        self.y_ref = y_ref
        self.z = zb.copy()
        self._y1_prev = float(y1)
        self.k += 1
        if self.u_limit is not None:
            u = min(max(u, -self.u_limit), self.u_limit)
        return u

    def __repr__(self) -> str:
        return (f"RCACAugmentation(nc={self.nc}, nf={self.nf}, follow={self.follow!r}, "
                f"lz={self.lz}, osc_weight={self.osc_weight:g}, Ru={self.Ru!r})")


def _scalar(name, v) -> float:
    """A finite real number (|x| <= DIVERGENCE_BOUND) from a scalar or a one-element array."""
    if type(v) is float and math.isfinite(v) and abs(v) <= 1e100:
        return v
    return float(as_finite_vector("RCACAugmentation", name, v, 1)[0])
