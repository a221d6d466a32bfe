"""Closed-loop simulation of a linear plant with a retrocost controller."""

from __future__ import annotations

import numpy as np

from ._validation import fail
from .core._fastpath import as_c, engine_kernel_ready, engine_stop, run_engine_loop
from ._layout import is_response, response_arrays
from .core.lti import as_discrete_ss
from .errors import DivergenceError
from .results import SimulationResult

__all__ = ["simulate", "as_signal"]


def as_signal(owner: str, name: str, value, nsteps: int | None, width: int) -> np.ndarray:
    """Return a signal as a float array of shape (nsteps, width).

    Accepts shape (nsteps,) when width == 1, or (nsteps, width), or a
    python-control `TimeResponseData` (its outputs, transposed from
    python-control's (signal, time) layout). With ``nsteps=None`` the length
    is taken from `value`.
    """
    if is_response(value):
        value = response_arrays(owner, name, value)[1]
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and width == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] != width or (nsteps is not None and arr.shape[0] != nsteps):
        want = f"({'nsteps' if nsteps is None else nsteps}, {width})"
        raise fail(owner, name, f"an array of shape {want}" + (" or (nsteps,)" if width == 1 else ""),
                   f"shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise fail(owner, name, "finite (no NaN or inf)", arr)
    return arr


def simulate(sys, controller, r, x0=None, *, w=None, Bw=None, v=None, u_limits=None,
             reset=True, fast=None) -> SimulationResult:
    """Run a discrete-time plant in closed loop with a retrocost controller.

    At each sample k: y(k) = C x(k) + v(k), z(k) = y(k) - r(k),
    u(k) = controller.step(z(k)), x(k+1) = A x(k) + B sat(u(k)) + Bw w(k).

    Parameters
    ----------
    sys : control.LTI or tuple (A, B, C, D)
        Discrete-time plant from u to y, strictly proper (D = 0).
    controller : RCAC or any object with ``step(z, ...)`` and ``reset()``
        Reset at the start (unless ``reset=False``); its settings are not changed.
    r : array_like, shape (nsteps,) or (nsteps, lz), or TimeResponseData
        Command; its length sets the number of samples. Use zeros for pure
        disturbance rejection. Signals are (time, signal); a python-control
        `TimeResponseData` (signal, time) gives its outputs, transposed (its
        ``time`` is not used: row k is sample k). The same holds for `w`
        and `v`.
    x0 : array_like, shape (nstates,), optional
        Initial state (zero by default).
    w : array_like, shape (nsteps,) or (nsteps, lw), optional
        Disturbance entering the state through `Bw`.
    Bw : array_like, shape (nstates, lw), optional
        Disturbance input matrix (defaults to B, an input disturbance).
    v : array_like, shape (nsteps, lz), optional
        Measurement noise added to y.
    u_limits : tuple (low, high), optional
        Actuator saturation; the saturated control is applied to the plant and
        passed back to the controller as ``u_applied`` at the next step.
    reset : bool
        Reset the controller first (default True).
    fast : bool, optional
        None (default): run the whole record in one compiled kernel
        (`core._kernels.closed_loop_run`) when the controller is an
        `AdaptiveSubsystem` with a `DenseRegressor` (RCAC and the engine with a
        dense regressor) sized to the plant, else the streaming loop. True:
        require the kernel. False: always the streaming loop. Both give the
        same result to rounding (tests/test_fastpath.py) and leave the
        controller in the same state.

    Returns
    -------
    res : SimulationResult
        Arrays indexed (time, signal): ``res.z``, ``res.u`` (commanded),
        ``res.u_applied``, ``res.y``, ``res.r``, ``res.x`` and ``res.theta``
        (when the controller has one); ``res.time`` in seconds (samples when
        the plant's dt is True). ``res.plot()`` draws z, u and theta,
        ``res.to_pandas()`` gives a DataFrame.

    Raises
    ------
    ValueError
        If `sys` is continuous time or has D != 0, or the sizes do not fit.

    Examples
    --------
    >>> G = ct.ss([[0.3, 0.2], [0.1, 0.6]], [[0], [1]], [[1, 0]], 0, dt=1)
    >>> ctl = rc.RCAC(2, rc.markov_parameters(G, 2), integrator=True)
    >>> res = rc.simulate(G, ctl, r=np.ones(500))
    >>> res.z.shape
    (500, 1)
    """
    owner = "simulate"
    ss = as_discrete_ss(sys, owner)
    if np.any(ss.D):
        raise fail(owner, "sys", "strictly proper (D = 0)", ss.D)
    B = ss.B
    n, m, p = ss.nstates, ss.ninputs, ss.noutputs
    R = as_signal(owner, "r", r, None, p)
    nsteps = R.shape[0]
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1).copy()
    if x.shape != (n,):
        raise fail(owner, "x0", f"an array of shape ({n},)", f"shape {x.shape}")
    W = None
    if w is not None:
        Bw_arr = B if Bw is None else np.atleast_2d(np.asarray(Bw, dtype=float))
        if Bw_arr.shape[0] != n:
            Bw_arr = Bw_arr.T if Bw_arr.shape[1] == n else Bw_arr
        if Bw_arr.shape[0] != n:
            raise fail(owner, "Bw", f"an array with {n} rows", f"shape {Bw_arr.shape}")
        W = as_signal(owner, "w", w, nsteps, Bw_arr.shape[1])
    V = None if v is None else as_signal(owner, "v", v, nsteps, p)
    if u_limits is not None:
        lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), (m,)) for b in u_limits)
        if np.any(lo > hi):
            raise fail(owner, "u_limits", "(low, high) with low <= high", u_limits)
    if fast is not None and not isinstance(fast, (bool, np.bool_)):
        raise fail(owner, "fast", "None, True or False", fast)
    use_kernel = False
    if fast is None or fast:
        use_kernel = (engine_kernel_ready(controller) and controller.lz == p
                      and controller.lu == m and controller.ly == p)
        if fast and not use_kernel:
            raise fail(owner, "fast", "False or None for this controller (the whole-run kernel "
                       "needs an AdaptiveSubsystem with a DenseRegressor sized to the plant)",
                       fast)
    if reset:
        controller.reset()
    if use_kernel:
        return _simulate_kernel(ss, controller, R, x, W, Bw_arr if W is not None else None, V,
                                None if u_limits is None else (lo, hi))

    res, done, error = _simulate_stream(ss, controller, R, x, W, Bw_arr if W is not None else None,
                                        V, None if u_limits is None else (lo, hi))
    if error is not None:
        raise error
    return res


def _simulate_stream(ss, controller, R, x, W, Bw, V, limits):
    """The streaming loop; returns (result, samples done, the step's ValueError or None).

    A ValueError of ``controller.step`` (a non-finite signal) ends the loop; the
    rows from that sample on are left NaN.
    """
    A, B, C = ss.A, ss.B, ss.C
    n, m, p = ss.nstates, ss.ninputs, ss.noutputs
    nsteps = R.shape[0]
    has_theta = hasattr(controller, "theta")
    Y = np.full((nsteps, p), np.nan)
    Z = np.full((nsteps, p), np.nan)
    U = np.full((nsteps, m), np.nan)
    Ua = np.full((nsteps, m), np.nan)
    X = np.full((nsteps, n), np.nan)
    TH = np.full((nsteps, np.size(controller.theta)), np.nan) if has_theta else None
    ua_prev = None
    error = None
    for k in range(nsteps):
        y = C @ x
        if V is not None:
            y = y + V[k]
        z = y - R[k]
        try:
            if limits is None:
                u = controller.step(z)
                ua = u
            else:
                u = (controller.step(z, u_applied=ua_prev) if ua_prev is not None
                     else controller.step(z))
                ua = np.clip(u, *limits)
                ua_prev = ua
        except (ValueError, DivergenceError) as exc:
            error = exc
            break
        X[k] = x
        x = A @ x + B @ ua
        if W is not None:
            x = x + Bw @ W[k]
        Y[k], Z[k], U[k], Ua[k] = y, z, u, ua
        if has_theta:
            TH[k] = controller.theta
    else:
        k = nsteps
    res = SimulationResult(time=np.arange(nsteps) * ss.dt, r=R, y=Y, z=Z, u=U,
                           u_applied=Ua, x=X, theta=TH)
    return res, k, error


def _simulate_kernel(ss, controller, R, x, W, Bw, V, limits) -> SimulationResult:
    """`simulate` through `closed_loop_run` (same arithmetic per step as the loop)."""
    n, m, p = ss.nstates, ss.ninputs, ss.noutputs
    nsteps = R.shape[0]
    A, B, C = as_c(ss.A), as_c(ss.B), as_c(ss.C)
    Bw_k = np.zeros((n, 0)) if Bw is None else as_c(Bw)
    W_k = np.zeros((0, Bw_k.shape[1])) if W is None else as_c(W)
    V_k = np.zeros((0, p)) if V is None else as_c(V)
    lo, hi = (np.zeros(m), np.zeros(m)) if limits is None else (as_c(limits[0]), as_c(limits[1]))
    x = as_c(x).copy()
    ua_prev = np.zeros(m)
    done, status, rec = run_engine_loop(controller, A, B, C, Bw_k, W_k, V_k, as_c(R), x, lo,
                                        hi, limits is not None, ua_prev, False)
    engine_stop(controller, status)
    if done < nsteps:
        # a non-finite z or u: let the streaming step raise its own error
        y = C @ x + (V[done] if V is not None else 0.0)
        z = y - R[done]
        if limits is not None and done > 0:
            controller.step(z, u_applied=ua_prev)
        else:
            controller.step(z)
        raise fail("simulate", "sys", "a plant whose closed loop stays finite",
                   f"a non-finite signal at sample {done}")
    return SimulationResult(time=np.arange(nsteps) * ss.dt, r=R, y=rec["y"], z=rec["z"],
                            u=rec["u"], u_applied=rec["u_applied"], x=rec["x"],
                            theta=rec["theta"])
