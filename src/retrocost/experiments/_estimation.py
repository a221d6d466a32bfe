"""Pieces of the chapter VIII comparisons: truth data, Kalman baselines, metrics, figures.

The baselines are filterpy's (>= 2.0) `KalmanFilter`, `ExtendedKalmanFilter`
and `UnscentedKalmanFilter`, run on exactly the data the adaptive estimator
sees. None of them is told the unknown harmonic input (the setting of ch.
VIII): the "known" variants get the true covariances of the random process
and sensor noise, the "mistuned" ones covariances off by the factors below,
and the "inputq" ones additionally model the unknown input as white process
noise of its true power (the best a Kalman filter can do without knowing the
input's form). A filter's estimate of x(k) is its posterior x(k|k); the
adaptive estimator's is its prediction xhat(k) from the data before k.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from filterpy.kalman import (ExtendedKalmanFilter, KalmanFilter, MerweScaledSigmaPoints,
                             UnscentedKalmanFilter)

from ..plotting import legend_outside, log_ylim, moving_rms, new_figure, rms_tail, time_axis

__all__ = ["MISTUNE_Q", "MISTUNE_R", "TAIL", "Scenario", "harmonic", "simulate_truth",
           "run_kf", "run_ekf", "run_ukf", "run_openloop", "compare", "rmse_unmeasured"]

MISTUNE_Q = 1e-2    # mistuned filters: Q 100x too small ...
MISTUNE_R = 1e2     # ... and R 100x too large: the filter over-trusts its model
TAIL = 0.5          # RMSEs over the last 50% of the run (issue 5)
UKF_ALPHA, UKF_BETA, UKF_KAPPA = 1.0, 2.0, 0.0   # sigma points: plain unscented transform


def harmonic(n: int, dt: float, amplitudes, freqs, phases=None) -> np.ndarray:
    """sum_i a_i sin(omega_i t + phi_i) at t = k dt, shape (n,); omega in rad/s."""
    t = np.arange(n) * dt
    a = np.atleast_1d(np.asarray(amplitudes, dtype=float))
    om = np.atleast_1d(np.asarray(freqs, dtype=float))
    ph = np.zeros_like(a) if phases is None else np.atleast_1d(np.asarray(phases, dtype=float))
    return np.sin(np.outer(t, om) + ph) @ a


def simulate_truth(step: Callable, output: Callable, x0, u, sigma_y, rng):
    """x(k+1) = step(x(k), u(k)), y(k) = output(x(k)) + sensor noise.

    `u` (n, nu) holds every input the system receives (the unknown input and
    the process noise). Returns (x (n, nx), y (n, ny)), x[k] the state at k.
    """
    u = np.asarray(u, dtype=float)
    n = u.shape[0]
    x = np.asarray(x0, dtype=float).copy()
    y0 = np.atleast_1d(output(x))
    X = np.empty((n, x.size))
    Y = np.empty((n, y0.size))
    noise = rng.standard_normal((n, y0.size)) * np.asarray(sigma_y, dtype=float)
    for k in range(n):
        X[k] = x
        Y[k] = np.atleast_1d(output(x)) + noise[k]
        x = np.asarray(step(x, u[k]), dtype=float)
    return X, Y


# -- Kalman baselines (filterpy) ---------------------------------------------
def run_kf(F, H, Q, R, Y, x0, P0) -> np.ndarray:
    """filterpy `KalmanFilter` on x+ = F x, y = H x; returns x(k|k), shape (n, nx)."""
    nx, ny = F.shape[0], H.shape[0]
    kf = KalmanFilter(dim_x=nx, dim_z=ny)
    kf.F, kf.H, kf.Q, kf.R = F, H, Q, R
    kf.x = np.asarray(x0, dtype=float).reshape(nx, 1).copy()
    kf.P = np.asarray(P0, dtype=float).copy()
    X = np.empty((len(Y), nx))
    for k in range(len(Y)):
        if k:
            kf.predict()
        kf.update(Y[k])
        X[k] = kf.x[:, 0]
    return X


class _EKF(ExtendedKalmanFilter):
    """filterpy's EKF with a nonlinear state prediction x+ = f(x)."""

    def __init__(self, nx, ny, f):
        super().__init__(nx, ny)
        self._f = f

    def predict_x(self, u=0):
        self.x = self._f(self.x)


def run_ekf(model, Q, R, Y, x0, P0) -> np.ndarray:
    """filterpy `ExtendedKalmanFilter` on a `NonlinearModelCopy` with v = 0.

    F and H are the model's Jacobians at the current estimate (F from its
    `linearization`: analytic if given, otherwise central differences; H by
    central differences of the output map).
    """
    nx, ny = model.nx, model.ny
    zero = np.zeros(model.nv)
    ekf = _EKF(nx, ny, lambda x: model.advance(x, zero))
    ekf.Q, ekf.R = Q, R
    ekf.x = np.asarray(x0, dtype=float).copy()
    ekf.P = np.asarray(P0, dtype=float).copy()
    X = np.empty((len(Y), nx))
    for k in range(len(Y)):
        if k:
            ekf.F = model.linearization(ekf.x, zero)[0]
            ekf.predict()
        ekf.update(Y[k], lambda x: _output_jacobian(model, x), model.output)
        X[k] = ekf.x
    return X


def _output_jacobian(model, x, eps: float = 1e-6) -> np.ndarray:
    """dh/dx by central differences (the C of `model.linearization`, without A and B)."""
    C = np.empty((model.ny, model.nx))
    for i in range(model.nx):
        d = np.zeros(model.nx)
        d[i] = eps * max(1.0, abs(x[i]))
        C[:, i] = (model.output(x + d) - model.output(x - d)) / (2 * d[i])
    return C


def run_ukf(model, Q, R, Y, x0, P0, dt: float = 1.0) -> np.ndarray:
    """filterpy `UnscentedKalmanFilter` on a model copy with v = 0; returns x(k|k)."""
    nx, ny = model.nx, model.ny
    zero = np.zeros(model.nv)
    pts = MerweScaledSigmaPoints(nx, alpha=UKF_ALPHA, beta=UKF_BETA, kappa=UKF_KAPPA)
    ukf = UnscentedKalmanFilter(dim_x=nx, dim_z=ny, dt=dt, points=pts,
                                fx=lambda x, _dt: model.advance(x, zero),
                                hx=lambda x: model.output(x))
    ukf.Q, ukf.R = Q, R
    ukf.x = np.asarray(x0, dtype=float).copy()
    ukf.P = np.asarray(P0, dtype=float).copy()
    # the first update uses the prior's sigma points, which filterpy sets only in predict()
    ukf.sigmas_f = pts.sigma_points(ukf.x, ukf.P)
    X = np.empty((len(Y), nx))
    for k in range(len(Y)):
        if k:
            ukf.predict()
        ukf.update(Y[k])
        ukf.P = 0.5 * (ukf.P + ukf.P.T)
        X[k] = ukf.x
    return X


def run_openloop(model, x0, n: int) -> np.ndarray:
    """The model copy run with v = 0 from x0: xhat[k], shape (n, nx)."""
    zero = np.zeros(model.nv)
    x = np.asarray(x0, dtype=float).copy()
    X = np.empty((n, x.size))
    for k in range(n):
        X[k] = x
        x = model.advance(x, zero)
    return X


def rmse_unmeasured(X_est, X_true, unmeasured) -> float:
    """RMS error over the unmeasured states and the last `TAIL` of the run."""
    return rms_tail((np.asarray(X_est) - np.asarray(X_true))[:, list(unmeasured)], TAIL)


# -- one comparison ------------------------------------------------------------
@dataclass
class Scenario:
    """Everything a chapter VIII comparison needs.

    Attributes
    ----------
    title : str
    x, y : ndarray (n, nx), (n, ny)
        True states and measurements.
    w : ndarray (n,)
        The unknown input (shown, never given to an estimator).
    model : LinearModelCopy or NonlinearModelCopy
        What the estimators know (v on the unknown input's channel).
    Q, R : ndarray
        True covariances of the process noise (through the model's noise
        inputs) and of the sensor noise.
    Qw : ndarray (nx, nx)
        Covariance of the unknown input if it were white noise of its power.
    x0, P0 : ndarray
        Initial estimate and its covariance (the spread of the true x0).
    unmeasured : sequence of int
        States scored by the RMSE.
    linear : bool
        KF (linear) or EKF (nonlinear) as the Kalman baseline.
    dt : float
    state_names : list of str
    """

    title: str
    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    model: object
    Q: np.ndarray
    R: np.ndarray
    Qw: np.ndarray
    x0: np.ndarray
    P0: np.ndarray
    unmeasured: tuple
    linear: bool
    dt: float = 1.0
    state_names: list = field(default_factory=list)


def compare(sc: Scenario, ase, *, window: int = 150):
    """Run the adaptive estimator, the Kalman baselines and the open loop; metrics and figures.

    Returns (metrics, figures, estimates, tables) with metrics ``rmse_<method>``
    (methods ``ase``, ``kf``/``ekf`` and ``ukf`` with suffixes ``_mistuned``
    and ``_inputq``, and ``openloop``) plus ``rmse_ase_over_openloop``,
    ``rmse_ase_over_kalman`` (against the KF or EKF with the true Q, R),
    ``input_rmse_ase`` (reconstructed input vs the unknown input, same tail).
    """
    n = sc.y.shape[0]
    res = ase.run(sc.y)
    est = {"ase": res.xhat}
    kalman = "kf" if sc.linear else "ekf"
    tunings = {"": (sc.Q, sc.R), "_mistuned": (MISTUNE_Q * sc.Q, MISTUNE_R * sc.R),
               "_inputq": (sc.Q + sc.Qw, sc.R)}
    for suffix, (Q, R) in tunings.items():
        if sc.linear:
            A, _, C = sc.model.linearization()
            est["kf" + suffix] = run_kf(A, C, Q, R, sc.y, sc.x0, sc.P0)
        else:
            est["ekf" + suffix] = run_ekf(sc.model, Q, R, sc.y, sc.x0, sc.P0)
        est["ukf" + suffix] = run_ukf(sc.model, Q, R, sc.y, sc.x0, sc.P0, sc.dt)
    est["openloop"] = run_openloop(sc.model, sc.x0, n)
    metrics = {f"rmse_{name}": rmse_unmeasured(X, sc.x, sc.unmeasured) for name, X in est.items()}
    metrics["rmse_ase_over_openloop"] = metrics["rmse_ase"] / metrics["rmse_openloop"]
    metrics["rmse_ase_over_kalman"] = metrics["rmse_ase"] / metrics[f"rmse_{kalman}"]
    metrics["input_rmse_ase"] = rms_tail(res.v[:, 0] - sc.w, TAIL)
    metrics["residual_rms_ase"] = rms_tail(res.z, TAIL)
    figures = {
        "states": states_figure(sc, est, kalman, window),
        "errors": errors_figure(sc, est, kalman),
        "input": input_figure(sc, res, window),
    }
    return metrics, figures, est, {"rmse_table": rmse_table(sc, metrics, kalman)}


# -- figures -----------------------------------------------------------------
_NAMES = {"ase": "ASE (no covariances)", "kf": "KF, true Q, R", "ekf": "EKF, true Q, R",
          "ukf": "UKF, true Q, R", "_mistuned": ", Q/100, R x100", "_inputq": " + input as noise",
          "openloop": "open-loop model"}


def method_label(name: str) -> str:
    """'ekf_inputq' -> 'EKF, true Q, R + input as noise' (the legends' names)."""
    if name in ("ase", "openloop"):
        return _NAMES[name]
    base, _, suffix = name.partition("_")
    label = f"{base.upper()}, true Q, R"
    if suffix == "mistuned":
        label = f"{base.upper()}, Q/100, R x100 (mistuned)"
    elif suffix == "inputq":
        label = f"{base.upper()}, true Q, R + input as white noise"
    return label


def state_unit(name: str) -> str:
    """Unit of a state from its name: q* in m, theta* in rad, *dot per second, else none."""
    base = name[:-3] if name.endswith("dot") else name
    unit = "m" if base.startswith("q") else "rad" if base.startswith("theta") else ""
    if name.endswith("dot"):
        unit = f"{unit}/s" if unit else "1/s"
    return unit


def _time(sc: Scenario, n: int):
    return time_axis(n, sc.dt)


def states_figure(sc: Scenario, est: dict, kalman: str, window: int):
    """Each state over the last `window` samples: truth, ASE, the Kalman filter (known Q, R).

    The UKF is drawn only where it differs from the KF/EKF (for a linear model they
    coincide); the legend sits above the panels.
    """
    n, nx = sc.x.shape
    t, xlabel = _time(sc, n)
    k = np.arange(max(0, n - window), n)
    fig, axes = new_figure(nx, 1, height_per_row=1.6)
    axes = np.atleast_1d(axes)
    names = sc.state_names or [f"x{i + 1}" for i in range(nx)]
    same = np.allclose(est["ukf"][k], est[kalman][k], rtol=1e-6, atol=1e-9)
    for i in range(nx):
        ax = axes[i]
        ax.plot(t[k], sc.x[k, i], "k-", lw=1.8, alpha=0.45, label="true state")
        ax.plot(t[k], est["ase"][k, i], "C1--", lw=1.1, label=method_label("ase"))
        ax.plot(t[k], est[kalman][k, i], "C0:", lw=1.3,
                label=method_label(kalman) + (" (= UKF)" if same else ""))
        if not same:
            ax.plot(t[k], est["ukf"][k, i], "C2-.", lw=0.9, label=method_label("ukf"))
        unit = state_unit(names[i])
        ax.set_ylabel(names[i] + (f" ({unit})" if unit else "")
                      + ("" if i in sc.unmeasured else "\n(measured)"))
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize="small",
               frameon=False)
    fig.suptitle(sc.title + ": states and estimates, end of the run", fontsize="medium")
    axes[-1].set_xlabel(xlabel)
    return fig


def errors_figure(sc: Scenario, est: dict, kalman: str):
    """epsilon_k = ||x(k) - xhat(k)|| over the unmeasured states: moving RMS, log scale."""
    fig, ax = new_figure(1, 1, width=7.5, height_per_row=3.4)
    idx = list(sc.unmeasured)
    n = sc.x.shape[0]
    t, xlabel = _time(sc, n)
    w = max(5, n // 40)
    curves = []
    styles = {"openloop": ("0.5", "-", 1.0), kalman + "_mistuned": ("C3", ":", 1.3),
              kalman: ("C0", "-.", 1.2), kalman + "_inputq": ("C2", "--", 1.2),
              "ase": ("C1", "-", 1.8)}
    for name, (color, ls, lw) in styles.items():
        e = np.linalg.norm(est[name][:, idx] - sc.x[:, idx], axis=1)
        r = moving_rms(e, w)
        curves.append(r)
        ax.semilogy(t, np.maximum(r, 1e-12), color=color, ls=ls, lw=lw, label=method_label(name))
    log_ylim(ax, *curves, skip=w)
    ax.set_ylabel(r"$\epsilon_k$, RMS over " + f"{w} samples")
    ax.set_xlabel(xlabel)
    ax.grid(True, alpha=0.3, which="both")
    legend_outside(ax, fontsize="x-small")
    ax.set_title(sc.title + ": error of the unmeasured states", fontsize="medium")
    return fig


def input_figure(sc: Scenario, res, window: int):
    """Unknown input and its reconstruction v (whole run and end), and the residual z."""
    n = sc.y.shape[0]
    t, xlabel = _time(sc, n)
    fig, axes = new_figure(3, 1, height_per_row=1.9, sharex=False)
    axes[0].plot(t, sc.w, "k-", lw=1.0, alpha=0.5, label="unknown input")
    axes[0].plot(t, res.v[:, 0], "C1--", lw=0.8, label="v (ASE)")
    axes[0].set_ylabel("input")
    axes[0].grid(True, alpha=0.3)
    legend_outside(axes[0], fontsize="x-small")
    k = np.arange(max(0, n - window), n)
    axes[1].plot(t[k], sc.w[k], "k-", lw=1.6, alpha=0.5, label="unknown input")
    axes[1].plot(t[k], res.v[k, 0], "C1--", lw=1.1, label="v (ASE)")
    axes[1].set_ylabel("input (end)")
    axes[1].grid(True, alpha=0.3)
    legend_outside(axes[1], fontsize="x-small")
    w = max(5, n // 40)
    axes[2].plot(t, np.asarray(res.z).reshape(n, -1)[:, 0], lw=0.4, color="0.65", label="z")
    axes[2].plot(t, moving_rms(res.z, w), "C0", lw=1.3, label=f"RMS of z over {w} samples")
    axes[2].set_ylabel(r"$z = \hat y - y$")
    axes[2].grid(True, alpha=0.3)
    legend_outside(axes[2], fontsize="x-small")
    for ax in axes:
        ax.set_xlabel(xlabel)
    fig.suptitle(sc.title + ": input reconstruction", fontsize="medium")
    return fig


def rmse_table(sc: Scenario, metrics: dict, kalman: str):
    """Table of every RMSE (unmeasured states, last 50%) and its ratio to the open loop."""
    from . import Table
    ol = metrics["rmse_openloop"]
    about = {"ase": "no covariances", "": "true Q, R", "_mistuned": "Q/100, R x100",
             "_inputq": "true Q, R + input as noise", "openloop": "model, no correction"}
    rows = [["ASE", about["ase"], metrics["rmse_ase"], metrics["rmse_ase"] / ol]]
    for base in (kalman, "ukf"):
        for suffix in ("", "_mistuned", "_inputq"):
            v = metrics[f"rmse_{base}{suffix}"]
            rows.append([base.upper(), about[suffix], v, v / ol])
    rows.append(["open loop", about["openloop"], ol, 1.0])
    return Table(["method", "covariances", "RMSE", "RMSE / open loop"], rows,
                 title=sc.title + ": RMSE of the unmeasured states, last 50% of the run")
