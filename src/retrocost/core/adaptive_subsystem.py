"""The retrospective-cost engine: an adaptive subsystem v(k) = Phi(k) theta(k).

Every method of the library (RCAC, adaptive PID, input reconstruction, model
refinement, state estimation) is this engine with a particular regressor,
target filter and meaning of z. See DESIGN.md and docs/ch09-rcac.md.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .._validation import (as_finite_vector, as_weight, check_int, check_lam, check_real, fail)
from ._kernels import all_finite, dense_engine_step, engine_update
from .base import StepSignals, StreamingBase
from .regressors import DenseRegressor, Regressor
from .target_filter import TargetFilter, as_target_filter

__all__ = ["AdaptiveSubsystem", "weight_factor", "FORGETTING"]

#: Forgetting schemes of the engine (`AdaptiveSubsystem`, ``forgetting=``).
FORGETTING = ("constant", "bounded")


def weight_factor(W: np.ndarray, *, tol: float = 1e-14) -> np.ndarray:
    """A matrix S with S' S = W for a symmetric PSD W, dropping null directions.

    Returns shape (rank, n): Cholesky's upper factor when W is definite,
    otherwise the scaled eigenvectors of the nonzero eigenvalues.
    """
    n = W.shape[0]
    if n == 0 or not np.any(W):
        return np.zeros((0, n))
    try:
        return np.ascontiguousarray(sla.cholesky(W, lower=False))
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(W)
        keep = w > tol * max(1.0, w.max())
        return np.ascontiguousarray(np.sqrt(w[keep])[:, None] * V[:, keep].T)


class AdaptiveSubsystem(StepSignals, StreamingBase):
    """Adaptive subsystem tuned by the one-step retrospective cost.

    Output v(k) = Phi(k) theta(k); theta minimizes, exactly and recursively,

    J_k(theta) = sum_i lam^(k-i) [zhat_i' Rz zhat_i + (Phi(i-1) theta)' Ru (Phi(i-1) theta)]
                 + lam^k (theta - theta0)' Rtheta (theta - theta0),

    zhat_i(theta) = z(i) + Phi_f(i) theta - u_f(i), Phi_f = G_f Phi, u_f = G_f u
    (ALGORITHMS.md, "RCAC, the one-step form"). Steps are counted from 1; step i
    uses Phi(i-1), the regressor of the most recent output, and signals before
    the first step are zero.

    Parameters
    ----------
    regressor : Regressor
        Builds phi(k) and Phi(k); its sizes fix lu, ly, lz and ltheta.
    Nf : array_like or TargetFilter
        FIR target filter, numerators of shape (nf, lz, lu) (see `TargetFilter`).
    Rtheta : float or ndarray (ltheta, ltheta)
        Prior weight, P(0) = Rtheta^-1; symmetric positive definite.
    Rz : float or ndarray (lz, lz)
        Performance weight; symmetric positive definite.
    Ru : float or ndarray (lu, lu)
        Output (control) weight; symmetric positive semidefinite.
    lam : float
        Forgetting factor in (0, 1].
    hold : int
        Number of initial steps without an update (J_k then starts at step hold+1).
    theta0 : array_like (ltheta,), optional
        Prior mean and initial theta (zeros by default).
    forgetting : {"constant", "bounded"}
        "constant" (default): every update discounts the past by `lam`.
        "bounded": trace-bounded variable-rate forgetting; update k uses
        lam_k = the smallest value in [lam, 1] with trace(P / lam_k) <= trace_max,
        so P stays bounded without excitation (no covariance windup) and
        theta is still the exact minimizer of J_k with the weights
        lam^(k-i) replaced by lam_(i+1) ... lam_k (docs/performance.md).
    trace_max : float, optional
        Bound on trace(P) for ``forgetting="bounded"`` (default trace(Rtheta^-1),
        i.e. P never grows past its initial size). Only with "bounded".

    Attributes
    ----------
    theta : ndarray, shape (ltheta,)
    P : ndarray, shape (ltheta, ltheta)
        Inverse of the Hessian of J_k / 2, kept exactly symmetric.
    Phi : ndarray, shape (lu, ltheta)
        Regressor that produced the last output.
    u : ndarray, shape (lu,)
        Last output Phi theta (the internal, unsaturated value).
    Phi_f, u_f, zhat : ndarray
        Filtered regressor (lz, ltheta), filtered output (lz,) and retrospective
        performance (lz,) of the last step, zhat evaluated at the updated theta.
    k : int
        Number of steps taken.
    lam_k : float
        Forgetting factor applied by the last step (1.0 before the first
        update and for steps without an update).
    """

    _state_attrs = ("theta", "P", "Phi", "u", "Phi_f", "u_f", "zhat", "k", "lam_k",
                    "_Phi_hist", "_ua_hist")
    _state_children = ("regressor",)
    _psd_state = ("P",)

    def __init__(self, regressor: Regressor, Nf, *, Rtheta=1.0, Rz=1.0, Ru=0.0,
                 lam=1.0, hold=0, theta0=None, forgetting="constant", trace_max=None):
        self.regressor = regressor
        self.Nf = Nf
        self.Rtheta = Rtheta
        self.Rz = Rz
        self.Ru = Ru
        self.lam = lam
        self.hold = hold
        self.theta0 = theta0
        self.forgetting = forgetting
        self.trace_max = trace_max
        self._setup_engine()
        self.reset()

    # -- settings -------------------------------------------------------
    @property
    def _owner(self) -> str:
        return type(self).__name__

    def _setup_engine(self) -> None:
        """Validate the engine settings and derive the constant arrays."""
        owner = self._owner
        reg = self.regressor
        if not isinstance(reg, Regressor):
            raise fail(owner, "regressor", "a retrocost Regressor", type(reg).__name__)
        self.target_filter: TargetFilter = as_target_filter(self.Nf, owner)
        tf = self.target_filter
        if (tf.lz, tf.lu) != (reg.lz, reg.lu):
            raise fail(owner, "Nf", f"of shape (nf, lz, lu) = (nf, {reg.lz}, {reg.lu})",
                       f"shape {tf.Nf.shape}")
        self.lz, self.lu, self.ly = reg.lz, reg.lu, reg.ly
        self.ltheta = reg.ltheta
        self.nf = tf.nf
        self._lam = check_lam(owner, self.lam)
        check_int(owner, "hold", self.hold, minimum=0)
        Rtheta = as_weight(owner, "Rtheta", self.Rtheta, self.ltheta, definite=True)
        Rz = as_weight(owner, "Rz", self.Rz, self.lz, definite=True)
        Ru = as_weight(owner, "Ru", self.Ru, self.lu, definite=False)
        if self.theta0 is None:
            self._theta0 = np.zeros(self.ltheta)
        else:
            self._theta0 = as_finite_vector(owner, "theta0", self.theta0, self.ltheta).copy()
        cho = sla.cho_factor(Rtheta)
        P0 = sla.cho_solve(cho, np.eye(self.ltheta))
        self._P0 = 0.5 * (P0 + P0.T)
        forgetting = getattr(self, "forgetting", "constant")
        trace_max = getattr(self, "trace_max", None)
        if not isinstance(forgetting, str) or forgetting not in FORGETTING:
            raise fail(owner, "forgetting", "one of " + ", ".join(map(repr, FORGETTING)),
                       forgetting)
        if forgetting == "constant":
            if trace_max is not None:
                raise fail(owner, "trace_max", 'None unless forgetting="bounded"', trace_max)
            self._trace_max = 0.0
        elif trace_max is None:
            self._trace_max = float(np.trace(self._P0))
        else:
            self._trace_max = check_real(owner, "trace_max", trace_max, low=0.0, low_open=True)
        self._Sz = weight_factor(Rz)
        self._Su = weight_factor(Ru)
        self._Nf = tf.Nf
        self._S = np.ascontiguousarray(reg.S)
        nrows = self._Sz.shape[0] + self._Su.shape[0]
        self._X = np.zeros((nrows, self.ltheta))
        self._t = np.zeros(nrows)
        self._g = np.zeros(self.ltheta)
        # the fused kernel replaces regressor.advance for the dense regressor
        self._dense = (isinstance(reg, DenseRegressor)
                       and type(reg).advance is DenseRegressor.advance)
        self._zbuf = np.zeros(self.lz)
        self._ybuf = np.zeros(self.ly)
        self._uabuf = np.zeros(self.lu)

    # -- state ----------------------------------------------------------
    def reset(self) -> None:
        """Return to the initial state: theta = theta0, P = Rtheta^-1, zero history."""
        self.regressor.reset()
        self.theta = self._theta0.copy()
        self.P = self._P0.copy()
        self.Phi = np.zeros((self.lu, self.ltheta))
        self.u = np.zeros(self.lu)
        self.Phi_f = np.zeros((self.lz, self.ltheta))
        self.u_f = np.zeros(self.lz)
        self.zhat = np.zeros(self.lz)
        self.k = 0
        self.lam_k = 1.0
        self._Phi_hist = np.zeros((self.nf, self.lu, self.ltheta))
        self._ua_hist = np.zeros((self.nf, self.lu))

    # -- one sample -----------------------------------------------------
    def step(self, z, y=None, u_applied=None) -> np.ndarray:
        """Advance one sample: update theta with z(k), then return v(k) = Phi(k) theta.

        Parameters
        ----------
        z : array_like, shape (lz,)
            Performance z(k).
        y : array_like, shape (ly,), optional
            Measurement for the regressor (defaults to z; required if ly != lz).
        u_applied : array_like, shape (lu,), optional
            Output actually applied at k-1 (e.g. saturated); used in u_f. The
            regressor keeps the internal value. Defaults to the last output.

        Returns
        -------
        u : ndarray, shape (lu,)
        """
        z, y, ua = self._read_signals(z, y, u_applied)
        if self._dense:
            reg = self.regressor
            status, lam_k = dense_engine_step(
                reg.uh, reg.yh, reg.g, reg.phi, reg.k0, reg.integrator, z, y, ua,
                self.theta, self.P, self._Phi_hist, self._ua_hist, self.Phi, self._Nf,
                self._Sz, self._Su, self._S, self._lam, self._trace_max, self.k >= self.hold,
                self.Phi_f, self.u_f, self.zhat, self._X, self._t, self._g, self.u)
            if status:
                raise self._not_finite(z, y, ua)
        else:
            if not (all_finite(z) and all_finite(y) and all_finite(ua)):
                raise self._not_finite(z, y, ua)
            phi = self.regressor.advance(self.u, y, z)
            lam_k = engine_update(self.theta, self.P, self._Phi_hist, self._ua_hist, self.Phi,
                                  ua, self._Nf, self._Sz, self._Su, z, phi, self._S, self._lam,
                                  self._trace_max, self.k >= self.hold, self.Phi_f, self.u_f,
                                  self.zhat, self._X, self._t, self._g, self.u)
        self.lam_k = lam_k
        self.k += 1
        return self.u.copy()

