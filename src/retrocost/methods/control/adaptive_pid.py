"""Adaptive PID control by the retrospective cost (dissertation ch. XI).

RCAC restricted to a PID structure: the engine `AdaptiveSubsystem` with the
`PIDRegressor`, plus three things the PID setting needs around it — bounds on
the gains (a projection after each update), the saturation-aware cost (the
applied, saturated control enters u_f) and an optional normalization of z.
"""

from __future__ import annotations

import numpy as np

from ..._validation import (as_real_array, check_k0, check_real, fail, read_into)
from ...errors import DIVERGENCE_BOUND
from ...core._kernels import rls_rows_update
from ...core.adaptive_subsystem import AdaptiveSubsystem
from ...core.pid_regressor import PIDRegressor
from ...core.target_filter import as_target_filter
from .rcac import _size

__all__ = ["AdaptivePID"]


class AdaptivePID(AdaptiveSubsystem):
    """Adaptive PID controller tuned online by the retrospective cost.

    u(k) = Phi(k) theta(k) with the PID regressor (`PIDRegressor`, k0 = 1)

        phi(k) = [z(k-1); g(k); d(k)],  g(k) = g(k-1) + z(k-1),
        d(k) = a d(k-1) + (1 - a)(z(k-1) - z(k-2))   (a = derivative_filter; 0: z(k-1) - z(k-2)),

    so u = Kp z(k-1) + Ki g(k) + Kd d(k) (z = y - r, so the gains are the
    negatives of the textbook ones for a plant of positive gain). Each `step`
    first moves theta to the exact minimizer of the cumulative retrospective
    cost J_k (`AdaptiveSubsystem`, plus the saturation term when ``Rsat > 0``),
    then projects it onto the gain bounds, then returns u(k).

    Parameters
    ----------
    Nf : array_like, shape (nf,) or (nf, lz, lu), or FIR `control.LTI`
        Target filter G_f(q) = sum_i N_i q^-i; usually the first nonzero Markov
        parameter(s) of the plant from u to z (`rc.markov_parameters`).
    lz, lu : int, optional
        Sizes of z and u; default to the shape of `Nf`.
    structure : {"full", "diagonal"}
        Full MIMO gain matrices (lu, lz) or decentralized gains (lz == lu).
    terms : str
        Terms in the regressor, a subset of ``"pid"`` (e.g. ``"pi"``).
    k0 : {1, 0}
        1: strictly proper (default); 0: exactly proper (phi uses z(k)).
    derivative_filter : float
        Pole a in [0, 1) of a first-order low-pass on the derivative term.
    gain_bounds : tuple (low, high), optional
        Bounds on theta, each a scalar or an array of shape (ltheta,) (use
        ``-np.inf`` / ``np.inf`` for no bound; `theta_of` builds arrays from
        gain matrices). After each update theta <- clip(theta, low, high) and
        u = Phi theta is recomputed. While a bound is active theta is no longer
        the minimizer of J_k (see Notes).
    u_limits : tuple (low, high), optional
        Actuator limits, scalars or arrays of shape (lu,). Used only when
        `step` is not told the applied control: u_f then uses
        sat(u(k-1)) instead of the internal u(k-1). The returned u is always the
        internal, unsaturated Phi theta.
    nu : float
        Normalization of the performance, z <- z / (1 + nu ||z||) before it
        enters the regressor and the cost (flight-code form; 0 = off).
    Rsat : float or array_like (lu,)
        Weight of the saturation term (reconstructed, see Notes): at each step
        whose previous control was saturated in channel a, J_k gains
        Rsat_a (Phi_a(k-1) theta - u_a,a(k-1))^2, pulling the internal control
        of the saturated channel back to what the actuator delivered. 0 = off.
    Rtheta, Rz, Ru, lam, hold, theta0
        Engine settings, see `AdaptiveSubsystem` (Rtheta: P(0) = Rtheta^-1;
        Rz, Ru: weights of zhat and of u = Phi theta in J_k; lam: forgetting in
        (0, 1]; hold: steps without update; theta0: prior mean and initial theta,
        which must lie inside `gain_bounds`).

    Attributes
    ----------
    theta, P, Phi, u, Phi_f, u_f, zhat, k
        See `AdaptiveSubsystem`; `u` and `zhat` are those of the projected theta.
    regressor : PIDRegressor
        Holds the error history, the integrator g and the derivative state.
    ltheta : int
        lu * nterms * lz (full) or nterms * lu (diagonal).
    n_projected : int
        Number of steps at which a gain bound was active.

    Notes
    -----
    Saturation: the applied (saturated) control u_a enters u_f = G_f u_a, so
    zhat = z + G_f (Phi theta) - G_f u_a asks "what would z have been had the
    actuator delivered Phi theta instead of what it did deliver"; with the
    internal u in u_f the cost would credit the controller with control it never
    applied. `rc.simulate(..., u_limits=...)` passes u_a back each step.

    Saturation term (``Rsat > 0``): without it the cost only sees that more
    control would have helped, so during a long saturation the gains (above
    all Ki, whose regressor g keeps growing) rise and the internal u runs far
    past the limit: the adaptive loop winds up like a fixed PID. The extra
    quadratic term keeps theta the exact minimizer of the extended cost
    (it is one more unit-weight RLS row per saturated channel, applied with the
    engine's own kernel after the engine's rows of the same step, so it is
    forgotten at the same rate lam).

    Gain bounds: the projection is applied to theta only; P is kept. The next
    update starts from the projected theta, so afterwards theta minimizes J_k
    with its prior term re-centred at the projected point rather than J_k
    itself; without an active bound the iterates equal those of the
    unconstrained engine exactly.

    Examples
    --------
    >>> G = ct.ss([[1.0]], [[1.0]], [[1.0]], 0, dt=1)        # integrator, H1 = 1
    >>> ctl = rc.AdaptivePID([1.0])
    >>> res = rc.simulate(G, ctl, r=np.ones(300))
    >>> bool(abs(res.z[-1, 0]) < 1e-3)
    True
    """

    _state_attrs = AdaptiveSubsystem._state_attrs + ("n_projected",)

    def __init__(self, Nf, *, lz=None, lu=None, structure="full", terms="pid", k0=1,
                 derivative_filter=0.0, gain_bounds=None, u_limits=None, nu=0.0,
                 Rsat=0.0, Rtheta=1.0, Rz=1.0, Ru=0.0, lam=1.0, hold=0, theta0=None):
        owner = type(self).__name__
        tf = as_target_filter(Nf, owner)
        check_k0(owner, k0)
        self.lz = _size(owner, "lz", lz, tf.lz)
        self.lu = _size(owner, "lu", lu, tf.lu)
        self.structure = structure
        self.terms = terms
        self.k0 = k0
        self.derivative_filter = derivative_filter
        self.gain_bounds = gain_bounds
        self.u_limits = u_limits
        self.nu = nu
        self.Rsat = Rsat
        regressor = PIDRegressor(self.lz, self.lu, structure=structure, terms=terms, k0=k0,
                                 derivative_filter=derivative_filter, owner=owner)
        self._nu = check_real(owner, "nu", nu, low=0.0)
        self._u_lo, self._u_hi = _bounds(owner, "u_limits", u_limits, self.lu)
        self._th_lo, self._th_hi = _bounds(owner, "gain_bounds", gain_bounds, regressor.ltheta)
        self._ssat = _sat_weight(owner, Rsat, self.lu)
        self._zin = np.zeros(self.lz)
        self._uin = np.zeros(self.lu)
        super().__init__(regressor, Nf, Rtheta=Rtheta, Rz=Rz, Ru=Ru, lam=lam, hold=hold,
                         theta0=theta0)
        if self._th_lo is not None and (np.any(self._theta0 < self._th_lo)
                                        or np.any(self._theta0 > self._th_hi)):
            raise fail(owner, "theta0", "inside `gain_bounds`", self._theta0)

    def reset(self) -> None:
        """Return to the initial state (theta = theta0, P = Rtheta^-1, zero history)."""
        super().reset()
        self.n_projected = 0

    def step(self, z, u_applied=None) -> np.ndarray:
        """Advance one sample: update the gains with z(k), then return u(k).

        Parameters
        ----------
        z : array_like, shape (lz,)
            Performance z(k) = y(k) - r(k).
        u_applied : array_like, shape (lu,), optional
            Control actually applied at k-1 (after saturation); enters u_f.
            Defaults to sat(u(k-1)) with `u_limits`, else to u(k-1).

        Returns
        -------
        u : ndarray, shape (lu,)
            The internal, unsaturated control Phi(k) theta(k).
        """
        owner = type(self).__name__
        zin = read_into(owner, "z", z, self._zin)
        if u_applied is not None:
            u_applied = read_into(owner, "u_applied", u_applied, self._uin)
        for name, sig in (("z", zin), ("u_applied", u_applied)):
            if sig is not None and not np.all(np.abs(sig) <= DIVERGENCE_BOUND):
                raise fail(owner, name, "finite (no NaN or inf)" if not np.all(np.isfinite(sig))
                           else f"at most {DIVERGENCE_BOUND:.0e} in magnitude", sig.copy())
        if self._nu > 0.0:
            zin = zin / (1.0 + self._nu * np.linalg.norm(zin))
        if u_applied is None and self._u_lo is not None:
            u_applied = np.clip(self.u, self._u_lo, self._u_hi)
        if self._ssat is None:
            super().step(zin, u_applied=u_applied)
        else:
            u_prev, updating = self.u.copy(), self.k >= self.hold
            super().step(zin, u_applied=u_applied)
            if updating and u_applied is not None:
                self._saturation_rows(zin, u_prev)
        if self._th_lo is not None:
            self._project(zin)
        return self.u.copy()

    def _saturation_rows(self, z, u_prev) -> None:
        """RLS rows sqrt(Rsat_a) (Phi_a(k-1) theta - u_a,a(k-1)) of the saturated channels."""
        ua = self._ua_hist[0]                       # applied control of step k-1
        sat = (ua != u_prev) & (self._ssat > 0)
        if not np.any(sat):
            return
        w = self._ssat[sat][:, None]
        X = w * self._Phi_hist[0][sat]              # Phi(k-1), rows of the saturated channels
        t = w[:, 0] * ua[sat]
        rls_rows_update(self.theta, self.P, np.ascontiguousarray(X), t, 1.0)
        self.u[:] = self.Phi @ self.theta
        self.zhat[:] = z + self.Phi_f @ self.theta - self.u_f

    def _project(self, z) -> None:
        clipped = np.clip(self.theta, self._th_lo, self._th_hi)
        if np.array_equal(clipped, self.theta):
            return
        self.theta[:] = clipped
        self.u[:] = self.Phi @ self.theta
        self.zhat[:] = z + self.Phi_f @ self.theta - self.u_f
        self.n_projected += 1

    # -- gains ----------------------------------------------------------
    def gains(self, theta=None) -> dict:
        """Gain matrices {"Kp", "Ki", "Kd"} of theta (default: the current one).

        Shapes (lu, lz), or (nsteps, lu, lz) for a history such as ``res.theta``.
        """
        return self.regressor.gains(self.theta if theta is None else theta)

    def theta_of(self, Kp=None, Ki=None, Kd=None) -> np.ndarray:
        """theta for given gains (scalars or (lu, lz) arrays), e.g. for `theta0` or bounds."""
        return self.regressor.theta_of(Kp, Ki, Kd)


def _sat_weight(owner, Rsat, lu):
    """sqrt of the per-channel saturation weights, or None when all are zero."""
    rule = f"a nonnegative scalar or an array of shape ({lu},)"
    arr = as_real_array(owner, "Rsat", Rsat, finite=False, rule=rule)
    try:
        w = np.broadcast_to(arr, (lu,)).copy()
    except ValueError:
        raise fail(owner, "Rsat", rule, Rsat) from None
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise fail(owner, "Rsat", "nonnegative and finite", Rsat)
    return np.sqrt(w) if np.any(w > 0) else None


def _bounds(owner, name, value, n):
    """(low, high) -> two arrays of shape (n,), or (None, None) (see `simulate.check_limits`)."""
    from ...simulate import check_limits
    lims = check_limits(owner, name, value, n)
    return (None, None) if lims is None else lims
