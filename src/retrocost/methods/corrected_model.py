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

from .._divergence import (blank_from, divergence_error, first_divergence, is_diverged,
                           run_bound, warn_diverged)
from .._layout import ResultFrame, response_records, time_axis, time_label
from .._validation import as_finite_vector, check_bool, fail, fail_type
from ..core._fastpath import as_c, engine_kernel_ready, engine_stop, run_engine_loop
from ..core.adaptive_subsystem import AdaptiveSubsystem
from ..core.base import StreamingBase
from ..errors import DivergenceError
from ..core.model_copy import LinearModelCopy, as_model_copy
from ..plotting import legend_outside, new_figure, plot_signals, plot_theta
from ..simulate import as_signal, check_fast, check_limits

__all__ = ["CorrectedModel", "CorrectedModelResult", "CorrectedModelView", "read_records"]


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
        A linear map given as an object with arrays ``C0`` (ly, nx) and ``D0``
        (ly, nw), y0 = C0 xhat + D0 w (e.g. model refinement's
        `LinearOutputMap`), runs in the whole-run kernel of `run` as well.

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
        self._limits = check_limits(owner, "v_limits", v_limits, self._model.nv)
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
        w = self._read_w(owner, w)
        sub = self.subsystem
        yr = (None if regressor_y is None
              else as_finite_vector(owner, "regressor_y", regressor_y, sub.ly))
        # everything is checked; from here on only the object's own numbers can fail
        k = self.k
        with np.errstate(over="ignore", invalid="ignore"):
            yhat = _model_vector(m.output(self.xhat, w), m.ny, owner, "the model's output h")
            if is_diverged(yhat):
                raise divergence_error(owner, "the model output yhat", k)
            z = yhat - y
            if is_diverged(z):
                raise divergence_error(owner, "the residual z = yhat - y", k)
            if yr is None and self.regressor_signal is not None:
                yr = _model_vector(self.regressor_signal(self.xhat, w), sub.ly, owner,
                                   "`regressor_signal`")
                if is_diverged(yr):
                    raise divergence_error(owner, "the regressor signal", k)
            if self._limits is None:
                v = sub.step(z, y=yr)
            else:
                v = np.clip(sub.step(z, y=yr, u_applied=self.v if self.k else None),
                            *self._limits)
            if is_diverged(v):
                raise divergence_error(owner, "the adaptive signal v", k)
            x_next = _model_vector(m.advance(self.xhat, v, w), m.nx, owner,
                                   "the model's update f")
            if is_diverged(x_next):
                raise divergence_error(owner, "the model state xhat", k)
        self.xhat = x_next
        self.yhat, self.z, self.v = yhat, z, np.array(v, dtype=float)
        self.k += 1
        return self.v.copy()

    def _read_w(self, owner, w):
        m = self._model
        if m.nw:
            if w is None:
                raise fail_type(owner, "w", f"given each step (the model has {m.nw} known inputs)",
                           None)
            return as_finite_vector(owner, "w", w, m.nw)
        if w is not None and np.size(w):
            raise fail(owner, "w", "None (the model has no known inputs)", w)
        return None

    def run(self, y, w=None, *, regressor_y=None, reset: bool = True,
            fast=None) -> "CorrectedModelResult":
        """Step through a whole record; y (nsteps, ny), w (nsteps, nw).

        Records are (time, signal). `y` may be a python-control
        `TimeResponseData` (signal, time): its outputs are the measurement and,
        when `w` is not given, its inputs the known inputs (see
        `retrocost._layout.response_records`). `regressor_y` (nsteps,
        subsystem.ly), optional, gives each step's ``regressor_y`` (see
        `step`). The result's ``time`` is in seconds when the model has a dt.

        With a `LinearModelCopy`, no (or a linear) `regressor_signal` and an
        `AdaptiveSubsystem` whose regressor the kernels advance (e.g. `RCAC`)
        the record (and `regressor_y`, if given) runs in one compiled kernel
        (`core._kernels.closed_loop_run`), with the same result to rounding and
        the same final state as the streaming loop; ``fast=False`` forces the
        loop, ``fast=True`` requires the kernel.

        Records are checked before anything changes (real, finite, of the
        right shape). A run whose model state, signals or theta diverge stops
        there: ``res.diverged_at`` names the sample, the rows from it on are
        NaN and a `DivergenceWarning` is issued.
        """
        owner = type(self).__name__
        Y, W = read_records(owner, self._model, y, w)
        n = Y.shape[0]
        R = (None if regressor_y is None
             else as_signal(owner, "regressor_y", regressor_y, n, self.subsystem.ly))
        check_fast(owner, fast)
        reset = check_bool(owner, "reset", reset)
        use_kernel = False
        if fast is None or fast:
            use_kernel = self.kernel_ready(Y, W, R)
            if fast and not use_kernel:
                raise fail(owner, "fast",
                           "False or None here (the kernel needs a LinearModelCopy, an "
                           "AdaptiveSubsystem with a DenseRegressor and finite records of the "
                           "right shape)", fast)
        if reset:
            self.reset()
        bound = run_bound(Y, W, R, self.xhat)
        if use_kernel:
            out = self._run_kernel(Y, W, bound, R)
        else:
            out = self._run_stream(Y, W, R, bound)
        if out.diverged_at is not None:
            warn_diverged(owner, out.diverged_at, bound, "the model copy's signals or state")
        return out

    def _run_stream(self, Y, W, R, bound) -> "CorrectedModelResult":
        """The streaming loop of `run`; stops at the first diverged sample."""
        n = Y.shape[0]
        out = CorrectedModelResult.empty(n, self._model.ny, self._model.nv, self._model.nx,
                                         self.subsystem.ltheta, dt=self.dt)
        out.y[:] = Y
        diverged = None
        for k in range(n):
            out.xhat[k] = self.xhat
            wk = None if W is None else W[k]
            try:
                out.v[k] = (self.step(Y[k], wk) if R is None
                            else self.step(Y[k], wk, regressor_y=R[k]))
            except DivergenceError:
                diverged = k
                break
            out.yhat[k], out.z[k] = self.yhat, self.z
            out.theta[k] = self.subsystem.theta
            if first_divergence(out.xhat[k:k + 1], out.yhat[k:k + 1], out.v[k:k + 1],
                                out.theta[k:k + 1], bound=bound) is not None:
                diverged = k
                break
        blank_from(diverged, out.yhat, out.z, out.v, out.xhat, out.theta)
        out.diverged_at = diverged
        return out

    def kernel_ready(self, Y=None, W=None, R=None) -> bool:
        """True if `run` can use the whole-run kernel (for records Y, W, regressor_y R)."""
        m = self._model
        sub = self.subsystem
        rs = getattr(self, "regressor_signal", None)
        if (type(self).step is not CorrectedModel.step or not isinstance(m, LinearModelCopy)
                or (rs is not None and (R is not None or _linear_map(rs, sub.ly, m) is None))
                or not engine_kernel_ready(sub)):
            return False
        if R is None and rs is None and sub.ly != m.ny:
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

    def _run_kernel(self, Y, W, bound, R=None) -> "CorrectedModelResult":
        """`run` through `closed_loop_run`; `R` the regressor_y record (or None)."""
        m = self._model
        A, Bv, C, Bw = self.kernel_plant()
        W_k, V_k, R_k = self.kernel_signals(Y, W)
        lo, hi = self._limits if self._limits is not None else (np.zeros(m.nv), np.zeros(m.nv))
        x = as_c(self.xhat).copy()
        ua_prev = as_c(self.v).copy()
        rmap = (None if self.regressor_signal is None
                else _linear_map(self.regressor_signal, self.subsystem.ly, m))
        done, status, rec = run_engine_loop(
            self.subsystem, A, Bv, C, Bw, W_k, V_k, R_k, x, as_c(lo), as_c(hi),
            self._limits is not None, ua_prev, self.k > 0, Yr=None if R is None else as_c(R),
            Cr=None if rmap is None else rmap[0], Dr=None if rmap is None else rmap[1])
        self.k += done
        self.xhat = x
        if done:
            self.yhat, self.z = rec["y"][done - 1].copy(), rec["z"][done - 1].copy()
            self.v = ua_prev.copy()
        try:
            engine_stop(self.subsystem, status)   # the engine diverged: marked, as when streaming
        except DivergenceError:
            pass
        return _kernel_result(Y, rec, done, bound, self.dt)


def _linear_map(signal, ly, model):
    """(C0, D0) of a regressor signal y0 = C0 x + D0 w given as arrays, else None."""
    C0, D0 = getattr(signal, "C0", None), getattr(signal, "D0", None)
    if not (isinstance(C0, np.ndarray) and isinstance(D0, np.ndarray)):
        return None
    if C0.shape != (ly, model.nx) or D0.shape not in ((ly, model.nw), (ly, 0)):
        return None
    return as_c(C0), as_c(D0 if model.nw else np.zeros((ly, 0)))


def _kernel_result(Y, rec, done, bound, dt=None) -> "CorrectedModelResult":
    """The kernel's records as a result, NaN from the first diverged sample on.

    The kernel stops at a non-finite signal (`done` < nsteps); a recorded row
    beyond `bound` before that is the divergence as well (as in `_run_stream`).
    """
    n = Y.shape[0]
    k = first_divergence(rec["x"], rec["y"], rec["u_applied"], rec["theta"], stop=done,
                         bound=bound)
    diverged = k if k is not None else (done if done < n else None)
    blank_from(diverged, rec["y"], rec["z"], rec["u_applied"], rec["x"], rec["theta"])
    return CorrectedModelResult(time_axis(n, dt), Y.copy(), rec["y"], rec["z"],
                                rec["u_applied"], rec["x"], rec["theta"], diverged)


def read_records(owner: str, model, y, w):
    """Measurement and known-input records of a whole run, checked: (Y (n, ny), W (n, nw) or None).

    `model` is the model copy (its ny and nw); w is required when the model
    has known inputs and refused when it has none. `y` may be a python-control
    `TimeResponseData` (see `retrocost._layout.response_records`): its outputs,
    and its inputs as `w` when `w` is not given.
    """
    y, w = response_records(owner, model, y, w)
    Y = as_signal(owner, "y", y, None, model.ny)
    W = None
    if model.nw:
        if w is None:
            raise fail_type(owner, "w", f"given (the model has {model.nw} known inputs)", None)
        W = as_signal(owner, "w", w, Y.shape[0], model.nw)
    elif w is not None and np.size(w):
        raise fail(owner, "w", "None (the model has no known inputs)", f"shape {np.shape(w)}")
    return Y, W


def _model_vector(value, size, owner, what) -> np.ndarray:
    """A model copy's output as a new float vector of `size` (a clear error otherwise)."""
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != (size,):
        raise fail(owner, "model", f"a model whose {what} returns {size} real value(s)",
                   value if arr is None else f"shape {np.shape(value)}")
    return arr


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
    diverged_at : int or None
        First sample at which the model copy's state or signals (or theta)
        became non-finite or exceeded the run's bound
        (`retrocost._divergence.run_bound`); None if the run did not diverge.
        Rows from that sample on are NaN.

    Methods
    -------
    plot(title=None, v_true=None)
        Figure of y and yhat, z, v (with its truth if given) and theta.

    Examples
    --------
    >>> import numpy as np, control as ct, retrocost as rc
    >>> G = ct.ss([[0.5]], [[1.0]], [[1.0]], 0, dt=1)
    >>> u = np.sin(0.3 * np.arange(400))
    >>> y = ct.forced_response(G, T=np.arange(400), U=u).outputs.reshape(-1, 1)
    >>> res = rc.InputReconstructor(G, 4, nf=2).corrected.run(y)   # the shared loop
    >>> res.yhat.shape, res.v.shape
    ((400, 1), (400, 1))
    >>> bool(np.sqrt(np.mean(res.z[-80:] ** 2)) < 0.05)
    True
    """

    time: np.ndarray
    y: np.ndarray
    yhat: np.ndarray
    z: np.ndarray
    v: np.ndarray
    xhat: np.ndarray
    theta: np.ndarray
    diverged_at: int | None = None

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
        plot_theta(axes[3], t, self.theta)
        for ax in axes[:3]:                    # the same width as the theta panel
            legend_outside(ax, fontsize="x-small")
        axes[-1].set_xlabel(time_label(t))
        if title:
            axes[0].set_title(title)
        return fig
