"""Adaptive state estimation (dissertation ch. VIII, Fig. 8.1).

A copy of the known model runs beside the system. Where the system is driven
by an unknown (harmonic) input, the copy is driven instead by a correction
input v(k) from the retrospective-cost engine, which drives the output
residual z(k) = yhat(k) - y(k) to zero; v then reconstructs the unknown input
and the copy's state is the estimate of every state, measured or not
(ch. I, Fig. 1.2: state estimation is model refinement whose model states
mean the system's states). No noise covariances are needed.

This is `CorrectedModel` (the loop) with `RCAC` (the engine, dense regressor)
as its subsystem; the class only chooses G_f and exposes the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._layout import time_label
from ..._validation import as_finite_vector, check_bool, check_int, check_size, fail
from ...core.base import StreamingBase
from ...core.model_copy import NonlinearModelCopy, as_model_copy
from ...plotting import new_figure, plot_signals
from ..control.rcac import RCAC
from ..corrected_model import CorrectedModel, CorrectedModelResult, CorrectedModelView

__all__ = ["AdaptiveStateEstimator", "StateEstimateResult"]


class AdaptiveStateEstimator(CorrectedModelView, StreamingBase):
    """Adaptive state estimator: a model copy corrected by retrospective cost.

    At each sample k, with measurement y(k) and known input w(k):

        yhat(k) = h(xhat(k), w(k)),  z(k) = yhat(k) - y(k),
        v(k) = Phi(k) theta(k)  (RCAC engine, theta minimizing the retrospective cost of z),
        xhat(k+1) = f(xhat(k), v(k), w(k)).

    The correction v enters the model where the unknown input enters the
    system (the adaptive channels of the model copy), so once z is driven to
    zero v reconstructs that input and xhat(k) estimates the state x(k).

    Parameters
    ----------
    model : LinearModelCopy, NonlinearModelCopy, control.LTI or (A, B, C, D)
        The known model. For a linear system every input is a correction
        channel unless a `LinearModelCopy` splits them (``v_inputs`` where the
        unknown input enters, ``w_inputs`` for known inputs). A nonlinear model
        is a `NonlinearModelCopy` x(k+1) = f(x, v, w), y = h(x, w).
    nc : int
        Order of the adaptive subsystem (RCAC regressor: nc past v and nc
        past z). A harmonic with h frequencies needs nc >= 2 h.
    Nf : array_like (nf, ny, nv), scalar or 1-D (SISO), optional
        Target filter numerators G_f = N_1 q^-1 + ... : a guess of the first
        Markov parameters of the model from v to y (with any nonminimum-phase
        zeros). By default the first `nf` Markov parameters of the model, or
        of its linearization at `linearize_at` for a nonlinear model.
    nf : int
        Number of Markov parameters when `Nf` is not given.
    linearize_at : array_like (nx,), optional
        State at which a nonlinear model is linearized for G_f (default: the
        origin).
    Rtheta, Rz, Ru, lam, hold, theta0, integrator
        Settings of the engine, as in `RCAC` (Ru weighs the correction, lam is
        the forgetting factor).
    x0 : array_like (nx,), optional
        Initial state estimate (zeros by default).
    v_limits : tuple (low, high), optional
        Bounds on the correction (see `CorrectedModel`).

    Attributes
    ----------
    xhat : ndarray (nx,)
        State estimate xhat(k+1) after the last step: the prediction of the
        next state from the measurements up to y(k).
    v : ndarray (nv,)
        Correction (the reconstructed unknown input) of the last step.
    yhat, z : ndarray (ny,)
        Model output and residual of the last step.
    theta : ndarray (ltheta,)
        Engine parameters.
    Nf_used : ndarray (nf, ny, nv)
        The target filter numerators in use.
    corrected : CorrectedModel
        The loop (model copy and engine); ``corrected.subsystem`` is the `RCAC`.
    k : int
        Number of steps taken.

    Examples
    --------
    >>> sys = rc.systems.dual_smd("mp")                 # forces on both masses, y = q1
    >>> model = rc.core.LinearModelCopy(sys, v_inputs=[0], w_inputs=[])
    >>> ase = rc.AdaptiveStateEstimator(model, nc=4, nf=20)
    >>> xhat = ase.step(y=[0.1])                         # xhat(k+1), all four states
    >>> xhat.shape
    (4,)
    """

    _state_children = ("corrected",)

    def __init__(self, model, nc, Nf=None, *, nf=2, linearize_at=None, Rtheta=1.0, Rz=1.0,
                 Ru=0.0, lam=1.0, hold=0, theta0=None, integrator=False, x0=None,
                 v_limits=None):
        owner = type(self).__name__
        self.model = model
        self.nc = nc
        self.Nf = Nf
        self.nf = nf
        self.linearize_at = linearize_at
        self.Rtheta = Rtheta
        self.Rz = Rz
        self.Ru = Ru
        self.lam = lam
        self.hold = hold
        self.theta0 = theta0
        self.integrator = integrator
        self.x0 = x0
        self.v_limits = v_limits
        copy_ = as_model_copy(model, owner)
        check_int(owner, "nc", nc, minimum=1)
        check_bool(owner, "integrator", integrator)
        at = (None if linearize_at is None
              else as_finite_vector(owner, "linearize_at", linearize_at, copy_.nx))
        from ..control.rcac import check_rcac_size
        check_rcac_size(owner, nc, copy_.nv, copy_.ny, copy_.ny, bool(integrator))
        if Nf is None:
            n = check_int(owner, "nf", nf, minimum=1)
            check_size(owner, "nf", 8.0 * n * (copy_.ny * copy_.nv + copy_.nx), nf,
                       what=f"{n} Markov parameters")
            if isinstance(copy_, NonlinearModelCopy):
                Nf_used = copy_.markov_parameters(n, x=at)
            else:
                Nf_used = copy_.markov_parameters(n)
            if not np.any(Nf_used):
                raise fail(owner, "Nf", "given: the model's first Markov parameters are all "
                           "zero (raise `nf` past the relative degree)", Nf_used)
        else:
            Nf_used = Nf
        subsystem = RCAC(nc, Nf_used, lz=copy_.ny, lu=copy_.nv, integrator=integrator,
                         Rtheta=Rtheta, Rz=Rz, Ru=Ru, lam=lam, hold=hold, theta0=theta0)
        self.Nf_used = subsystem.target_filter.Nf
        self.corrected = CorrectedModel(copy_, subsystem, x0=x0, v_limits=v_limits)
        self.reset()

    # -- sizes and readable state -----------------------------------------
    @property
    def nx(self) -> int:
        return self.corrected.nx


    @property
    def k(self) -> int:
        return self.corrected.k

    # -- protocol -----------------------------------------------------------
    def reset(self) -> None:
        """State estimate back to x0, engine reset."""
        self.corrected.reset()

    def step(self, y, w=None) -> np.ndarray:
        """One sample: take y(k) (and the known input w(k)); return xhat(k+1).

        Parameters
        ----------
        y : array_like (ny,)
            Measurement y(k).
        w : array_like (nw,), optional
            Known input w(k) (required when the model has known inputs).

        Returns
        -------
        xhat : ndarray (nx,)
            The state estimate for the next sample (a copy).
        """
        self.corrected.step(y, w)
        return self.corrected.xhat.copy()

    def run(self, y, w=None, *, reset: bool = True) -> "StateEstimateResult":
        """Estimate the states along a whole record.

        Parameters
        ----------
        y : array_like (nsteps, ny), or TimeResponseData
            Measurements, (time, signal); a python-control `TimeResponseData`
            gives its outputs (and its inputs as `w`, see `CorrectedModel.run`).
        w : array_like (nsteps, nw), optional
            Known inputs.
        reset : bool
            Start from the initial state (default True).

        Returns
        -------
        res : StateEstimateResult
            ``res.xhat[k]`` is the estimate of x(k) (from y up to k-1), ``res.v``
            the reconstructed input, ``res.z`` the residual; ``res.time`` in
            seconds when the model has a sample time.
        """
        r = self.corrected.run(y, w, reset=reset)
        return StateEstimateResult(**{f: getattr(r, f) for f in r.__dataclass_fields__})


@dataclass
class StateEstimateResult(CorrectedModelResult):
    """Arrays of an `AdaptiveStateEstimator.run`, indexed (time, signal).

    Attributes
    ----------
    time : ndarray (nsteps,)
    y, yhat, z : ndarray (nsteps, ny)
        Measurement, model output and residual.
    v : ndarray (nsteps, nv)
        Correction input (the reconstructed unknown input).
    xhat : ndarray (nsteps, nx)
        ``xhat[k]``: the estimate of x(k), from the measurements before k.
    theta : ndarray (nsteps, ltheta)

    Methods
    -------
    errors(x_true)
        xhat - x, shape (nsteps, nx).
    plot(title=None, x_true=None, v_true=None, state_names=None)
        One panel per state (with its truth if given), then v.

    Examples
    --------
    >>> import numpy as np, control as ct, retrocost as rc
    >>> from retrocost.core.model_copy import LinearModelCopy
    >>> G = ct.ss([[0.9, 0.1], [0.0, 0.8]], [[0.0], [1.0]], [[1.0, 0.0]], 0, dt=1)
    >>> w = np.sin(0.2 * np.arange(800))                   # the unknown input
    >>> out = ct.forced_response(G, T=np.arange(800), U=w, return_x=True)
    >>> ase = rc.AdaptiveStateEstimator(LinearModelCopy(G, v_inputs=[0], w_inputs=[]), nc=4,
    ...                                 nf=4)
    >>> res = ase.run(out.outputs.reshape(-1, 1))
    >>> res.xhat.shape, res.v.shape                         # xhat[k] estimates x(k)
    ((800, 2), (800, 1))
    >>> res.errors(out.states.T).shape                      # xhat - x
    (800, 2)
    """

    def errors(self, x_true) -> np.ndarray:
        """Estimation errors xhat - x, shape (nsteps, nx)."""
        return self.xhat - np.asarray(x_true, dtype=float)

    def plot(self, *, title: str | None = None, x_true=None, v_true=None, state_names=None):
        """One row per state (estimate, and truth if given), then v (and its truth)."""
        nx = self.xhat.shape[1]
        fig, axes = new_figure(nx + 1, 1, height_per_row=1.6)
        t = self.time
        names = state_names or [f"x{i + 1}" for i in range(nx)]
        for i in range(nx):
            if x_true is not None:
                plot_signals(axes[i], t, np.asarray(x_true)[:, i], label="true", lw=1.0)
            plot_signals(axes[i], t, self.xhat[:, i], label="estimate", ylabel=names[i],
                         style="--", lw=0.9)
        if v_true is not None:
            plot_signals(axes[nx], t, v_true, label="unknown input", lw=1.0, alpha=0.6)
        plot_signals(axes[nx], t, self.v, label="v", ylabel="input", style="--", lw=0.9)
        axes[-1].set_xlabel(time_label(t))
        if title:
            axes[0].set_title(title)
        return fig
