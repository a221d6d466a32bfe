"""A fixed-gain discrete PID (the baseline of chapter XI) and its model-based tuning.

`FixedPID` uses the same `PIDRegressor` as `AdaptivePID`, so both controllers
act on exactly the same signals; only the gains differ (fixed here, adapted
there). Optional back-calculation anti-windup feeds the saturation excess back
into the integrator. `tune_pid_ise` chooses the gains from a linear model by
minimizing the integral of squared error of unit-step responses.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize as sopt

from ..._validation import (as_real_array, check_bool, check_choice, check_int, check_real,
                            check_size, fail, read_into)
from ...errors import DIVERGENCE_BOUND
from ...core._kernels import all_finite
from ...core.base import StreamingBase
from ...core.lti import as_discrete_ss
from ...core.pid_regressor import PIDRegressor
from .adaptive_pid import _bounds

__all__ = ["FixedPID", "tune_pid_ise", "pid_step_ise", "pid_max_sensitivity"]

#: Default bound on the peak sensitivity of `tune_pid_ise` (Astrom and Hagglund
#: recommend Ms in 1.4..2; 2 is the usual upper value, a gain margin >= 2 and
#: a phase margin >= 29 deg).
MS_MAX = 2.0


class FixedPID(StreamingBase):
    """Discrete PID with fixed gains, optionally with back-calculation anti-windup.

    u(k) = Kp z(k-1) + Ki g(k) + Kd d(k) on the signals of `PIDRegressor`
    (k0 = 1: g(k) = g(k-1) + z(k-1), d(k) = a d(k-1) + (1 - a)(z(k-1) - z(k-2))),
    with z = y - r. With ``anti_windup=True`` the integrator also receives the
    saturation excess (back-calculation):

        g(k+1) = g(k) + z(k) + Ki^+ Kt (u_a(k) - u(k)),

    u_a the applied (saturated) control and Ki^+ the pseudo-inverse of Ki, i.e.
    the integral contribution Ki g moves by Kt (u_a - u).

    Parameters
    ----------
    Kp, Ki, Kd : float or array_like (lu, lz)
        Gains (z = y - r convention). Scalars are multiplied by the identity.
    lz : int
        Number of error channels (used with scalar gains).
    derivative_filter : float
        Pole a in [0, 1) of the derivative low-pass.
    anti_windup : bool
        Back-calculation on (True) or off.
    tracking_time : float or array_like (lu,), optional
        Tt in samples; Kt = 1 / Tt. Default (Astrom and Hagglund's rule of
        thumb) per channel Tt = sqrt(Ti Td) with Ti = Kp/Ki and Td = Kd/Kp from
        the diagonal gains, Tt = Ti when Kd = 0, and never below 1 sample.
    u_limits : tuple (low, high), optional
        Actuator limits; used for u_a when `step` is not given `u_applied`.

    Attributes
    ----------
    u : ndarray, shape (lu,)
        Last (unsaturated) control.
    Kt : ndarray, shape (lu,)
        Back-calculation gains (1 / Tt).
    regressor : PIDRegressor
    """

    _state_attrs = ("u", "k")
    _state_children = ("regressor",)

    def __init__(self, Kp=0.0, Ki=0.0, Kd=0.0, *, lz=1, derivative_filter=0.0,
                 anti_windup=False, tracking_time=None, u_limits=None):
        owner = type(self).__name__
        self.Kp, self.Ki, self.Kd = Kp, Ki, Kd
        self.lz = check_int(owner, "lz", lz, minimum=1)
        self.derivative_filter = derivative_filter
        self.anti_windup = anti_windup
        self.tracking_time = tracking_time
        self.u_limits = u_limits
        K = {}
        for name, value in (("Kp", Kp), ("Ki", Ki), ("Kd", Kd)):
            arr = as_real_array(owner, name, value, finite=False,
                                rule=f"a finite scalar or an array of shape (lu, {self.lz})")
            if arr.ndim == 0:
                arr = arr * np.eye(self.lz)
            if arr.ndim != 2 or arr.shape[1] != self.lz or not np.all(np.isfinite(arr)):
                raise fail(owner, name, f"a finite scalar or an array of shape (lu, {self.lz})",
                           arr)
            K[name] = arr
        shapes = {K[n].shape for n in K}
        if len(shapes) != 1:
            raise fail(owner, "Kd", "of the same shape as Kp and Ki", f"shape {K['Kd'].shape}")
        self.lu = K["Kp"].shape[0]
        self._K = np.hstack([K["Kp"], K["Ki"], K["Kd"]])        # (lu, 3 lz)
        self.regressor = PIDRegressor(self.lz, self.lu, terms="pid", k0=1,
                                      derivative_filter=derivative_filter, owner=owner)
        check_bool(owner, "anti_windup", anti_windup)
        self._Ki_pinv = np.linalg.pinv(K["Ki"])
        self.Kt = 1.0 / _tracking_time(owner, tracking_time, K, self.lu)
        self._u_lo, self._u_hi = _bounds(owner, "u_limits", u_limits, self.lu)
        self._zin = np.zeros(self.lz)
        self._uin = np.zeros(self.lu)
        self.reset()

    def reset(self) -> None:
        """Zero history and integrator."""
        self.regressor.reset()
        self.u = np.zeros(self.lu)
        self.k = 0

    def gains(self) -> dict:
        """{"Kp", "Ki", "Kd"}, each of shape (lu, lz)."""
        lz = self.lz
        return {"Kp": self._K[:, :lz].copy(), "Ki": self._K[:, lz:2 * lz].copy(),
                "Kd": self._K[:, 2 * lz:].copy()}

    def step(self, z, u_applied=None) -> np.ndarray:
        """Advance one sample and return the (unsaturated) control u(k).

        Parameters
        ----------
        z : array_like, shape (lz,)
            z(k) = y(k) - r(k).
        u_applied : array_like, shape (lu,), optional
            Control applied at k-1 (after saturation). Defaults to sat(u(k-1))
            with `u_limits`, else u(k-1) (then anti-windup has no effect).
        """
        owner = type(self).__name__
        z = read_into(owner, "z", z, self._zin)
        if u_applied is None:
            ua = self.u if self._u_lo is None else np.clip(self.u, self._u_lo, self._u_hi)
        else:
            ua = read_into(owner, "u_applied", u_applied, self._uin)
        for name, v in (("z", z), ("u_applied", ua)):
            if not all_finite(v):
                raise fail(owner, name, "finite (no NaN or inf)", v.copy())
            if np.max(np.abs(v)) > DIVERGENCE_BOUND:
                raise fail(owner, name, f"at most {DIVERGENCE_BOUND:.0e} in magnitude", v.copy())
        if self.anti_windup:
            # the excess of step k-1 enters g(k) together with z(k-1) (same timing)
            self.regressor.add_to_integrator(self._Ki_pinv @ (self.Kt * (ua - self.u)))
        phi = self.regressor.advance(self.u, z, z)
        self.u = self._K @ phi
        self.k += 1
        return self.u.copy()


def _tracking_time(owner, tracking_time, K, lu):
    if tracking_time is not None:
        arr = as_real_array(owner, "tracking_time", tracking_time, finite=False,
                            rule=f"a positive scalar or an array of shape ({lu},)")
        try:
            Tt = np.broadcast_to(arr, (lu,)).copy()
        except ValueError:
            raise fail(owner, "tracking_time", f"a positive scalar or an array of shape ({lu},)",
                       tracking_time) from None
        if not np.all(np.isfinite(Tt)) or np.any(Tt <= 0):
            raise fail(owner, "tracking_time", "positive and finite", tracking_time)
        return Tt
    Tt = np.ones(lu)
    n = min(lu, K["Kp"].shape[1])
    for a in range(n):
        kp, ki, kd = K["Kp"][a, a], K["Ki"][a, a], K["Kd"][a, a]
        if ki == 0 or kp == 0:
            continue
        Ti = abs(kp / ki)
        Tt[a] = np.sqrt(Ti * abs(kd / kp)) if kd != 0 else Ti
    return np.maximum(Tt, 1.0)


# -- model-based tuning ---------------------------------------------------

def _closed_loop(A, B, C, Kp, Ki, Kd, a):
    """Closed loop of the plant and the k0 = 1 PID, state [x; z(k-1); g; d], input r.

    x(k+1) = A x + B (Kp p + Ki g + Kd d), p(k+1) = z(k), g(k+1) = g + z(k),
    d(k+1) = a d + (1 - a)(z(k) - p), with z(k) = C x(k) - r.
    """
    n, lz = A.shape[0], C.shape[0]
    N = n + 3 * lz
    p, g, d = slice(n, n + lz), slice(n + lz, n + 2 * lz), slice(n + 2 * lz, N)
    Acl = np.zeros((N, N))
    Acl[:n, :n] = A
    Acl[:n, p] = B @ Kp
    Acl[:n, g] = B @ Ki
    Acl[:n, d] = B @ Kd
    Acl[p, :n] = C
    Acl[g, :n] = C
    Acl[g, g] = np.eye(lz)
    Acl[d, :n] = (1 - a) * C
    Acl[d, p] = -(1 - a) * np.eye(lz)
    Acl[d, d] = a * np.eye(lz)
    Bcl = np.zeros((N, lz))
    Bcl[p] = Bcl[g] = -np.eye(lz)
    Bcl[d] = -(1 - a) * np.eye(lz)
    Ccl = np.zeros((lz, N))
    Ccl[:, :n] = C
    return Acl, Bcl, Ccl


def pid_step_ise(sys, Kp, Ki, Kd, *, derivative_filter=0.0) -> float:
    """Infinite-horizon ISE of the unit-step responses of a PID loop (linear, no saturation).

    Sum over channels j of sum_{k>=0} ||z(k)||^2 for r = e_j (a unit step on
    channel j at k = 0, zero initial state). With integral action
    z(k) = C_cl A_cl^k delta0, delta0 = -xi_ss (the closed loop's steady
    state), so ISE = trace(delta0' W delta0) with W = sum_k (A_cl')^k C_cl' C_cl A_cl^k,
    the solution of the discrete Lyapunov equation, summed here by doubling
    (W <- W + A' W A, A <- A^2) until A^(2^j) vanishes.
    Returns inf if the closed loop is not asymptotically stable (A^(2^j) does
    not vanish within 2^40 samples) or a steady error remains (no integral
    action in some direction).
    """
    ss = as_discrete_ss(sys, "pid_step_ise")
    lz = ss.noutputs
    a = check_real("pid_step_ise", "derivative_filter", derivative_filter, low=0.0, high=1.0,
                   high_open=True)
    return _step_ise(ss.A, ss.B, ss.C, *(_as_gain(K, lz, "pid_step_ise", n) for n, K in
                                         (("Kp", Kp), ("Ki", Ki), ("Kd", Kd))), a)


def _step_ise(A, B, C, Kp, Ki, Kd, derivative_filter):
    lz = C.shape[0]
    Acl, Bcl, Ccl = _closed_loop(A, B, C, Kp, Ki, Kd, derivative_filter)
    try:
        Xss = np.linalg.solve(np.eye(Acl.shape[0]) - Acl, Bcl)   # steady state per unit step
    except np.linalg.LinAlgError:
        return np.inf
    if np.max(np.abs(Ccl @ Xss - np.eye(lz))) > 1e-9:           # z_ss = C x_ss - r != 0
        return np.inf
    D = Ccl @ Xss                                                 # z(0) = -D, z(k) = -Ccl A^k Xss
    W = Ccl.T @ Ccl
    Ak = Acl
    with np.errstate(all="ignore"):
        for _ in range(40):
            W = W + Ak.T @ W @ Ak
            Ak = Ak @ Ak
            size = np.abs(Ak).max()
            if not np.isfinite(size) or size > 1e12:
                return np.inf
            if size < 1e-16:
                J = float(np.trace(Xss.T @ W @ Xss))
                return J if np.isfinite(J) and J >= np.trace(D.T @ D) - 1e-12 else np.inf
    return np.inf


def _as_gain(K, lz, owner="pid_step_ise", name="K"):
    arr = as_real_array(owner, name, K, rule=f"a finite scalar or an array of shape (lu, {lz})")
    return arr * (np.eye(lz) if arr.ndim == 0 else 1.0)


def pid_max_sensitivity(sys, Kp, Ki, Kd, *, derivative_filter=0.0, nw=512) -> float:
    """Peak of the sensitivity max_w sigma_max((I - G C)^-1) of a PID loop.

    G(e^jw) = C (e^jw I - A)^-1 B the plant and C(e^jw) = Kp q^-1 + Ki q^-1/(1 - q^-1)
    + Kd (1 - a) q^-1 (1 - q^-1)/(1 - a q^-1) the strictly proper PID of
    `FixedPID` (u = C z, z = y - r, so z = -(I - G C)^-1 r). Evaluated on `nw`
    frequencies in (0, pi].
    """
    owner = "pid_max_sensitivity"
    ss = as_discrete_ss(sys, owner)
    lz = ss.noutputs
    a = check_real(owner, "derivative_filter", derivative_filter, low=0.0, high=1.0,
                   high_open=True)
    nw = check_int(owner, "nw", nw, minimum=1)
    check_size(owner, "nw", 16.0 * nw * (ss.nstates + lz) ** 2, nw,
               what=f"the responses at {nw} frequencies")
    return _Sensitivity(ss, nw)(*(_as_gain(K, lz, owner, n) for n, K in
                                  (("Kp", Kp), ("Ki", Ki), ("Kd", Kd))), a)


class _Sensitivity:
    """Peak sensitivity with the plant's frequency response computed once."""

    def __init__(self, ss, nw):
        A, B, C = ss.A, ss.B, ss.C
        n = A.shape[0]
        w = np.pi * np.arange(1, nw + 1) / nw
        q = np.exp(1j * w)
        self.qi = 1.0 / q
        self.G = C @ np.linalg.solve(q[:, None, None] * np.eye(n) - A,
                                     np.broadcast_to(B, (nw,) + B.shape))
        self.I = np.eye(C.shape[0])

    def __call__(self, Kp, Ki, Kd, a):
        qi = self.qi
        cp, ci = qi, qi / (1 - qi)
        cd = (1 - a) * qi * (1 - qi) / (1 - a * qi)
        if self.I.shape[0] == 1 and Kp.shape == (1, 1):
            M = 1.0 - self.G[:, 0, 0] * (cp * Kp[0, 0] + ci * Ki[0, 0] + cd * Kd[0, 0])
            return float(1.0 / max(np.abs(M).min(), 1e-300))
        if not (np.any(Kp - np.diag(np.diag(Kp))) or np.any(Ki - np.diag(np.diag(Ki)))
                or np.any(Kd - np.diag(np.diag(Kd)))) and Kp.shape[0] == Kp.shape[1]:
            c = (cp[:, None] * np.diag(Kp) + ci[:, None] * np.diag(Ki)
                 + cd[:, None] * np.diag(Kd))                     # decentralized: G C = G diag(c)
            M = self.I - self.G * c[:, None, :]
        else:
            Cp = cp[:, None, None] * Kp + ci[:, None, None] * Ki + cd[:, None, None] * Kd
            M = self.I - self.G @ Cp
        if M.shape[1:] == (2, 2):
            # sigma_min^2 of a 2x2 matrix: the smaller root of s^2 - ||M||_F^2 s + |det M|^2
            fro = np.sum(np.abs(M) ** 2, axis=(1, 2))
            det = np.abs(M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]) ** 2
            s2 = 2.0 * det / (fro + np.sqrt(np.maximum(fro ** 2 - 4.0 * det, 0.0)))
        else:
            s2 = np.linalg.svd(M, compute_uv=False)[:, -1] ** 2
        return float(1.0 / np.sqrt(max(s2.min(), 1e-300)))


def tune_pid_ise(sys, *, derivative_filter=0.0, structure="diagonal", max_sensitivity=MS_MAX,
                 maxiter=4000):
    """PID gains from a model: minimum step ISE under an Ms bound (baseline).

    Minimizes `pid_step_ise` (unit steps on every channel, no saturation)
    subject to `pid_max_sensitivity` <= `max_sensitivity` (None: no bound), by
    Nelder-Mead over the gains (3 lu for ``structure="diagonal"``, 3 lu lz for
    "full") with the bound as a penalty ISE (1 + 1e4 excess^2), excess the
    relative violation. The start is the first stabilizing low-gain PI
    controller Kp = -eps M, Ki = -eps^2 M, eps = 2^-j (j = 0, 1, ...), with
    M = G(1)^+ when the DC gain is finite, else the pseudo-inverse of the first
    nonzero Markov parameter (proportional action with a slower integral also
    suits integrating plants). The loop is the strictly proper PID of
    `FixedPID`.

    Returns
    -------
    gains : dict
        {"Kp", "Ki", "Kd"} arrays of shape (lu, lz), "ise" the step ISE and
        "Ms" the peak sensitivity reached.
    """
    owner = "tune_pid_ise"
    ss = as_discrete_ss(sys, owner)
    a = check_real(owner, "derivative_filter", derivative_filter, low=0.0, high=1.0,
                   high_open=True)
    if max_sensitivity is not None:
        check_real(owner, "max_sensitivity", max_sensitivity, low=1.0, low_open=True)
    lz, lu = ss.noutputs, ss.ninputs
    check_choice(owner, "structure", structure, ("diagonal", "full"))
    if structure == "diagonal" and lz != lu:
        raise fail(owner, "structure", '"full" for a non-square plant', structure)

    def unpack(p):
        if structure == "diagonal":
            p = p.reshape(3, lu)
            return [np.diag(p[j]) for j in range(3)]
        p = p.reshape(3, lu, lz)
        return [p[j] for j in range(3)]

    def pack(Kp, Ki, Kd):
        if structure == "diagonal":
            return np.concatenate([np.diag(K) for K in (Kp, Ki, Kd)])
        return np.concatenate([K.ravel() for K in (Kp, Ki, Kd)])

    sens = _Sensitivity(ss, 512)

    def cost(p):
        K = unpack(p)
        J = _step_ise(ss.A, ss.B, ss.C, *K, a)
        if not np.isfinite(J):
            return 1e30
        if max_sensitivity is not None:
            excess = max(0.0, sens(*K, a) / max_sensitivity - 1.0)
            J *= 1.0 + 1e4 * excess ** 2
        return J

    M = _low_gain_direction(ss)
    if structure == "diagonal":
        M = np.diag(np.diag(M))
    start = None
    for j in range(40):
        eps = 2.0 ** -j
        cand = pack(-eps * M, -eps ** 2 * M, np.zeros((lu, lz)))
        if cost(cand) < 1e30:
            start = cand
            break
    if start is None:
        raise fail(owner, "sys", "stabilizable by a low-gain PI controller", "no stable start")
    best = sopt.minimize(cost, start, method="Nelder-Mead",
                         options=dict(maxiter=maxiter, maxfev=maxiter, xatol=1e-4, fatol=1e-8,
                                      adaptive=True))
    # one restart from the optimum: Nelder-Mead's simplex can collapse early
    best = sopt.minimize(cost, best.x, method="Nelder-Mead",
                         options=dict(maxiter=maxiter, maxfev=maxiter, xatol=1e-6,
                                      fatol=1e-10, adaptive=True))
    Kp, Ki, Kd = unpack(best.x)
    return {"Kp": Kp, "Ki": Ki, "Kd": Kd,
            "ise": pid_step_ise(ss, Kp, Ki, Kd, derivative_filter=a),
            "Ms": sens(Kp, Ki, Kd, a)}


def _low_gain_direction(ss):
    """G(1)^+ when the DC gain is finite, else the first nonzero Markov parameter's ^+."""
    A, B, C = ss.A, ss.B, ss.C
    n = A.shape[0]
    if np.min(np.abs(np.linalg.eigvals(np.eye(n) - A))) > 1e-9:
        G1 = C @ np.linalg.solve(np.eye(n) - A, B)
        if np.linalg.matrix_rank(G1) == min(G1.shape):
            return np.linalg.pinv(G1)
    Ak_B = B
    for _ in range(n):
        H = C @ Ak_B
        if np.any(np.abs(H) > 1e-12):
            return np.linalg.pinv(H)
        Ak_B = A @ Ak_B
    return np.eye(ss.ninputs, ss.noutputs)
