"""A model copy corrected by an adaptive subsystem: the loop every estimator shares.

Dissertation ch. I, Figs. 1.1, 1.2 and 1.5: the known model runs beside the
system; an adaptive subsystem (the retrospective-cost engine) drives it with
v(k) so that the residual z(k) = yhat(k) - y(k) goes to zero. What v and the
model state mean is what distinguishes the methods:

- input reconstruction: v is the estimate of the unknown input;
- state estimation: xhat is the state estimate, v a correction input;
- model refinement: v is the output of the unknown subsystem.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._layout import ResultFrame, response_records, time_axis, time_label
from .._validation import as_finite_vector, fail
from ..core._fastpath import as_c, engine_kernel_ready, engine_stop, run_engine_loop
from ..core.adaptive_subsystem import AdaptiveSubsystem
from ..core.base import StreamingBase
from ..core.model_copy import LinearModelCopy, as_model_copy
from ..plotting import new_figure, plot_signals

__all__ = ["CorrectedModel", "CorrectedModelResult", "CorrectedModelView"]


class CorrectedModel(StreamingBase):
    """Known model driven by an adaptive subsystem to follow a measurement.

    At each sample k, with measurement y(k) and known input w(k):
    yhat(k) = h(xhat(k), w(k)); z(k) = yhat(k) - y(k); v(k) = subsystem.step(z(k));
    xhat(k+1) = f(xhat(k), v(k), w(k)).

    Parameters
    ----------
    model : LinearModelCopy, NonlinearModelCopy, control.LTI or (A, B, C, D)
        The known model; a linear system's inputs are all adaptive channels
        unless a `LinearModelCopy` says otherwise.
    subsystem : AdaptiveSubsystem
        The engine (e.g. `RCAC`), with lz = model.ny and lu = model.nv. Its
        G_f should carry the Markov parameters of the model from v to yhat.
    x0 : array_like (nx,), optional
        Initial model state (zeros by default).
    v_limits : tuple (low, high), optional
        Bounds on the signal applied to the model (physical limits of an
        estimated parameter, actuator limits). The clipped value drives the model
        and is passed to the subsystem as ``u_applied``, so u_f uses it; the
        regressor keeps the unclipped value.
    regressor_signal : callable (xhat, w) -> array (ly,), optional
        A model signal passed to the subsystem as its regressor input ``y``
        (``subsystem.step(z, y=...)``), evaluated on the model state before its
        update. Model refinement uses it for the model's signal that drives the
        unknown subsystem. By default the regressor sees z (``y`` not passed).

    Attributes
    ----------
    xhat : ndarray (nx,)
        Model state x(k+1) after the last step.
    yhat, z : ndarray (ny,)
        Model output and residual of the last step.
    v : ndarray (nv,)
        Last adaptive signal, as applied (clipped when `v_limits` is set).
    k : int
    """

    _state_attrs = ("xhat", "yhat", "z", "v", "k")
    _state_children = ("subsystem",)

    def __init__(self, model, subsystem, *, x0=None, v_limits=None, regressor_signal=None):
        owner = type(self).__name__
        self.model = model
        self.subsystem = subsystem
        self.x0 = x0
        self.v_limits = v_limits
        self.regressor_signal = regressor_signal
        if regressor_signal is not None and not callable(regressor_signal):
            raise fail(owner, "regressor_signal", "a callable (xhat, w) -> array or None",
                       type(regressor_signal).__name__)
        self._model = as_model_copy(model, owner)
        if not isinstance(subsystem, AdaptiveSubsystem):
            raise fail(owner, "subsystem", "a retrocost AdaptiveSubsystem (e.g. RCAC)",
                       type(subsystem).__name__)
        if (subsystem.lz, subsystem.lu) != (self._model.ny, self._model.nv):
            raise fail(owner, "subsystem",
                       f"sized lz={self._model.ny}, lu={self._model.nv} to fit the model",
                       f"lz={subsystem.lz}, lu={subsystem.lu}")
        self._x0 = (np.zeros(self._model.nx) if x0 is None
                    else as_finite_vector(owner, "x0", x0, self._model.nx).copy())
        self._limits = None
        if v_limits is not None:
            try:
                lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), (self._model.nv,)).copy()
                          for b in v_limits)
            except (TypeError, ValueError):
                raise fail(owner, "v_limits", "a pair (low, high)", v_limits) from None
            if np.any(lo > hi) or np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
                raise fail(owner, "v_limits", "(low, high) with low <= high", v_limits)
            self._limits = (lo, hi)
        self.reset()

    @property
    def nx(self) -> int:
        return self._model.nx

    @property
    def dt(self):
        """Sample time of the model in seconds (None when it has none)."""
        return getattr(self._model, "dt", None)

    def reset(self) -> None:
        """Model state back to x0, subsystem reset."""
        self.subsystem.reset()
        self.xhat = self._x0.copy()
        self.yhat = self._model.output(self.xhat, None if not self._model.nw else
                                       np.zeros(self._model.nw))
        self.z = np.zeros(self._model.ny)
        self.v = np.zeros(self._model.nv)
        self.k = 0

    def step(self, y, w=None, *, regressor_y=None) -> np.ndarray:
        """One sample: residual, adaptive update, model update; returns v(k).

        Parameters
        ----------
        y : array_like (ny,)
            Measurement y(k).
        w : array_like (nw,), optional
            Known input w(k) of the model (required when the model has one).
        regressor_y : array_like (subsystem.ly,), optional
            The signal the subsystem's regressor stores this step (its ``y``);
            overrides the constructor's `regressor_signal`. Input reconstruction
            with a delay passes the newest measurement here.
        """
        owner = type(self).__name__
        m = self._model
        y = as_finite_vector(owner, "y", y, m.ny)
        if m.nw:
            if w is None:
                raise fail(owner, "w", f"given each step (the model has {m.nw} known inputs)", None)
            w = as_finite_vector(owner, "w", w, m.nw)
        yhat = m.output(self.xhat, w)
        z = yhat - y
        if regressor_y is not None:
            yr = regressor_y
        elif self.regressor_signal is not None:
            yr = self.regressor_signal(self.xhat, w)
        else:
            yr = None
        if self._limits is None:
            v = self.subsystem.step(z, y=yr)
        else:
            v = np.clip(self.subsystem.step(z, y=yr, u_applied=self.v if self.k else None),
                        *self._limits)
        self.xhat = m.advance(self.xhat, v, w)
        self.yhat, self.z, self.v = yhat, z, v
        self.k += 1
        return v.copy()

    def run(self, y, w=None, *, regressor_y=None, reset: bool = True,
            fast=None) -> "CorrectedModelResult":
        """Step through a whole record; y (nsteps, ny), w (nsteps, nw).

        Records are (time, signal). `y` may be a python-control
        `TimeResponseData` (signal, time): its outputs are the measurement and,
        when `w` is not given, its inputs the known inputs (see
        `retrocost._layout.response_records`). `regressor_y` (nsteps,
        subsystem.ly), optional, gives each step's ``regressor_y`` (see
        `step`). The result's ``time`` is in seconds when the model has a dt.

        With a `LinearModelCopy`, no `regressor_signal` and an `AdaptiveSubsystem`
        with a `DenseRegressor` (e.g. `RCAC`) the record (and `regressor_y`, if
        given) runs in one compiled kernel (`core._kernels.closed_loop_run`),
        with the same result to rounding and the same final state as the
        streaming loop; ``fast=False`` forces the loop, ``fast=True`` requires
        the kernel.
        """
        y, w = response_records(type(self).__name__, self._model, y, w)
        Y = np.asarray(y, dtype=float).reshape(len(y), -1)
        W = None if w is None else np.asarray(w, dtype=float).reshape(len(w), -1)
        R = (None if regressor_y is None
             else np.asarray(regressor_y, dtype=float).reshape(len(regressor_y), -1))
        if R is not None and R.shape[0] != Y.shape[0]:
            raise fail(type(self).__name__, "regressor_y",
                       f"an array with one row per sample ({Y.shape[0]})", f"shape {R.shape}")
        if fast is not None and not isinstance(fast, (bool, np.bool_)):
            raise fail(type(self).__name__, "fast", "None, True or False", fast)
        use_kernel = False
        if fast is None or fast:
            use_kernel = self.kernel_ready(Y, W, R)
            if fast and not use_kernel:
                raise fail(type(self).__name__, "fast",
                           "False or None here (the kernel needs a LinearModelCopy, an "
                           "AdaptiveSubsystem with a DenseRegressor and finite records of the "
                           "right shape)", fast)
        if reset:
            self.reset()
        if use_kernel:
            return self._run_kernel(Y, W, R)
        n = Y.shape[0]
        out = CorrectedModelResult.empty(n, self._model.ny, self._model.nv, self._model.nx,
                                         self.subsystem.ltheta, dt=self.dt)
        for k in range(n):
            out.xhat[k] = self.xhat
            wk = None if W is None else W[k]
            out.v[k] = (self.step(Y[k], wk) if R is None
                        else self.step(Y[k], wk, regressor_y=R[k]))
            out.y[k], out.yhat[k], out.z[k] = Y[k], self.yhat, self.z
            out.theta[k] = self.subsystem.theta
        return out

    def kernel_ready(self, Y=None, W=None, R=None) -> bool:
        """True if `run` can use the whole-run kernel (for records Y, W, regressor_y R if given)."""
        m = self._model
        sub = self.subsystem
        if (type(self).step is not CorrectedModel.step or not isinstance(m, LinearModelCopy)
                or getattr(self, "regressor_signal", None) is not None
                or not engine_kernel_ready(sub)):
            return False
        if R is None and sub.ly != m.ny:
            return False
        if R is not None and (Y is None or R.shape != (Y.shape[0], sub.ly)
                              or not np.all(np.isfinite(R))):
            return False
        if Y is not None:
            if Y.ndim != 2 or Y.shape[1] != m.ny or not np.all(np.isfinite(Y)):
                return False
            if m.nw and (W is None or W.shape != (Y.shape[0], m.nw)
                         or not np.all(np.isfinite(W))):
                return False
        return True

    def kernel_plant(self):
        """(A, Bv, C, Bw) of the model as C-contiguous arrays, for the kernels."""
        m = self._model
        Bw = as_c(m.Bw) if m.nw else np.zeros((m.nx, 0))
        return as_c(m.A), as_c(m.Bv), as_c(m.C), Bw

    def kernel_signals(self, Y, W):
        """(W, V, R) of the kernel for records Y, W: V = Dw w (the output offset), R = y."""
        m = self._model
        if m.nw:
            return as_c(W), as_c(W @ m.Dw.T), as_c(Y)
        return np.zeros((0, 0)), np.zeros((0, m.ny)), as_c(Y)

    def _run_kernel(self, Y, W, R=None) -> "CorrectedModelResult":
        """`run` through `closed_loop_run`; `R` the regressor_y record (or None)."""
        m = self._model
        A, Bv, C, Bw = self.kernel_plant()
        W_k, V_k, R_k = self.kernel_signals(Y, W)
        lo, hi = self._limits if self._limits is not None else (np.zeros(m.nv), np.zeros(m.nv))
        x = as_c(self.xhat).copy()
        ua_prev = as_c(self.v).copy()
        done, status, rec = run_engine_loop(self.subsystem, A, Bv, C, Bw, W_k, V_k, R_k, x,
                                            as_c(lo), as_c(hi), self._limits is not None,
                                            ua_prev, self.k > 0,
                                            Yr=None if R is None else as_c(R))
        n = Y.shape[0]
        self.k += done
        self.xhat = x
        if done:
            self.yhat, self.z = rec["y"][done - 1].copy(), rec["z"][done - 1].copy()
            self.v = ua_prev.copy()
        engine_stop(self.subsystem, status)
        if done < n:
            # the loop became non-finite: the streaming step raises its own error
            self.step(Y[done], None if W is None else W[done],
                      regressor_y=None if R is None else R[done])
            raise fail(type(self).__name__, "y", "a record the model copy can follow",
                       f"a non-finite signal at sample {done}")
        return CorrectedModelResult(time_axis(n, self.dt), Y.copy(), rec["y"], rec["z"],
                                    rec["u_applied"], rec["x"], rec["theta"])


class CorrectedModelView:
    """Read-only views of the `CorrectedModel` a method composes.

    Methods built on the shared loop (input reconstruction, state estimation,
    model refinement) keep it in the attribute named by ``_loop_attr``
    ("corrected" by default) and expose its engine and signals under these names.
    """

    _loop_attr = "corrected"

    @property
    def _loop(self) -> CorrectedModel:
        return getattr(self, self._loop_attr)

    @property
    def subsystem(self):
        """The engine (an `AdaptiveSubsystem`, e.g. `RCAC`)."""
        return self._loop.subsystem

    @property
    def xhat(self) -> np.ndarray:
        """Model-copy state after the last step, (nx,)."""
        return self._loop.xhat

    @property
    def yhat(self) -> np.ndarray:
        """Model-copy output of the last step, (ny,)."""
        return self._loop.yhat

    @property
    def z(self) -> np.ndarray:
        """Residual yhat - y of the last step, (ny,)."""
        return self._loop.z

    @property
    def v(self) -> np.ndarray:
        """The adaptive signal applied to the model copy in the last step, (nv,)."""
        return self._loop.v

    @property
    def theta(self) -> np.ndarray:
        """The engine's parameters, (ltheta,)."""
        return self._loop.subsystem.theta


@dataclass
class CorrectedModelResult(ResultFrame):
    """Arrays of a `CorrectedModel.run`, indexed (time, signal).

    Attributes
    ----------
    time : ndarray (nsteps,)
        In seconds when the model has a sample time, else in samples.
    y, yhat, z : ndarray (nsteps, ny)
        Measurement, model output and residual.
    v : ndarray (nsteps, nv)
        Adaptive signal.
    xhat : ndarray (nsteps, nx)
        Model state at each sample (before its update).
    theta : ndarray (nsteps, ltheta)
    """

    time: np.ndarray
    y: np.ndarray
    yhat: np.ndarray
    z: np.ndarray
    v: np.ndarray
    xhat: np.ndarray
    theta: np.ndarray

    @classmethod
    def empty(cls, n, ny, nv, nx, lt, dt=None):
        return cls(time_axis(n, dt), np.zeros((n, ny)), np.zeros((n, ny)),
                   np.zeros((n, ny)), np.zeros((n, nv)), np.zeros((n, nx)), np.zeros((n, lt)))

    def plot(self, *, title: str | None = None, v_true=None):
        """y and yhat, the residual z, the adaptive signal v (with its truth if given), theta."""
        fig, axes = new_figure(4, 1, height_per_row=1.8)
        t = self.time
        plot_signals(axes[0], t, self.y, label="y", ylabel="output")
        plot_signals(axes[0], t, self.yhat, label=r"$\hat y$", style="--")
        plot_signals(axes[1], t, self.z, label="z", ylabel="z")
        if v_true is not None:
            plot_signals(axes[2], t, v_true, label="true", style="-", alpha=0.5)
        plot_signals(axes[2], t, self.v, label="v", ylabel="v", style="--")
        plot_signals(axes[3], t, self.theta, label=r"$\theta$", ylabel=r"$\theta$",
                     legend=False, lw=0.8)
        axes[-1].set_xlabel(time_label(t))
        if title:
            axes[0].set_title(title)
        return fig
