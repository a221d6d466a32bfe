"""Chapters IV-V, nonlinear models: retrospective cost refinement of several physical parameters.

The dissertation text treats static parameter estimation by retrospective cost
(section 5.5.2 title) on linear examples only; these two nonlinear twin
experiments, with several unknown parameters and measurement noise at 40 dB SNR,
are reconstructed (docs/ch04-model-refinement.md):

- `mr-duffing-parameters`: a Duffing oscillator with unknown damping, linear and
  cubic stiffness, position measured;
- `mr-tanks-parameters`: two cascaded tanks with square-root outflows and four
  unknown flow coefficients, both levels measured.

Each runs `ModelRefinement(structure="parameter")` with its defaults for the
target filter (the model's own parameter sensitivity along its trajectory, no
hand-made G_f), started from wrong estimates (`theta0`) inside bounds, and the
batch output-error fit (`output_error_fit`, exact Jacobian) on the same data,
from the same start and bounds, as the baseline.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from ..methods.identification import ModelRefinement, output_error_fit
from ..plotting import new_figure
from ..systems.parameter_plants import (DUFFING_VALUES, TANKS_VALUES, cascaded_tanks, duffing,
                                        tanks_steady_state)
from . import Check, Context, Outcome, experiment
from .checks import library

DOCS_PAGE = "ch04-model-refinement.md"

# --- settings (reconstructed; docs/ch04-model-refinement.md) ----------------------
SNR_DB = 40.0                 # measurement noise: std = std(y) 10^(-SNR/20), per output
STEPS = (20000, 5000)         # (full, quick) samples of identification data
VALIDATION_STEPS = 3000       # fresh data for the free-run validation errors
DUFFING_TRUE = np.array([DUFFING_VALUES["c"], DUFFING_VALUES["k"], DUFFING_VALUES["a"]])
DUFFING_NAMES = ("damping c (N s/m)", "linear stiffness k (N/m)", "cubic stiffness a (N/m$^3$)")
DUFFING_START = np.array([0.15, 1.5, 0.3])        # theta0: 50 % off each
DUFFING_BOUNDS = ([0.01, 0.1, 0.01], [2.0, 5.0, 5.0])
DUFFING_RTHETA = 1.0
DUFFING_FORCE = (0.8, 0.4)    # force F = 0.4 / (1 - 0.8 q^-1) white noise (N): pole, gain
TANKS_TRUE = np.array([TANKS_VALUES[k] for k in ("k1", "k2", "k3", "k4")])
TANKS_NAMES = ("pump $k_1$ (cm/(V s))", "outflow 1 $k_2$ (cm$^{0.5}$/s)",
               "inflow 2 $k_3$ (cm$^{0.5}$/s)", "outflow 2 $k_4$ (cm$^{0.5}$/s)")
TANKS_START = TANKS_TRUE * np.array([1.3, 0.7, 1.3, 0.7])   # theta0: 30 % off each
TANKS_BOUNDS = (1e-3, 0.2)
TANKS_RTHETA = 0.1
TANKS_PUMP = (2.0, 8.0, 30)   # pump voltage: uniform random levels (V), held 30 samples (120 s)


def _rms(e) -> float:
    return float(np.sqrt(np.mean(np.square(e))))


def _rel_error(theta, truth) -> np.ndarray:
    return np.abs(np.asarray(theta, dtype=float) - truth) / np.abs(truth)


def _noisy(y, rng):
    """y plus white noise at SNR_DB (std of each output times 10^(-SNR/20))."""
    return y + np.std(y, axis=0) * 10 ** (-SNR_DB / 20) * rng.standard_normal(y.shape)


def _duffing_force(n, rng):
    pole, gain = DUFFING_FORCE
    return lfilter([gain], [1.0, -pole], rng.standard_normal(n))[:, None]


def _tanks_pump(n, rng):
    lo, hi, hold = TANKS_PUMP
    return np.repeat(rng.uniform(lo, hi, n // hold + 1), hold)[:n, None]


def _refine(mr: ModelRefinement, truth, names, y, w, wv, yv, dt, title, xv0=None):
    """Online run, batch baseline, metrics and the estimates figure of one plant."""
    res = mr.run(y, w)
    oe = output_error_fit(mr, y, w)
    est = res.estimates
    err = _rel_error(est[-1], truth)
    err_t = _rel_error(est, truth).max(axis=1)
    m = {"param_rel_error_max": float(err.max()),
         "param_rel_error_max_oe": float(_rel_error(oe.theta, truth).max()),
         "param_rel_error_max_start": float(_rel_error(mr.initial_estimates, truth).max()),
         "online_vs_oe_rel_max": float(_rel_error(est[-1], oe.theta).max()),
         "seconds_to_5pct": float(dt * (np.flatnonzero(err_t > 0.05)[-1] + 1)
                                  if np.any(err_t > 0.05) else 0.0),
         "oe_nfev": oe.nfev, "diverged_at": -1 if res.diverged_at is None else res.diverged_at}
    for i, e in enumerate(err):
        m[f"param_rel_error_{i + 1}"] = float(e)
    m["y_rms_error_initial"] = _rms(mr.predict(wv, mr.initial_estimates, x0=xv0) - yv)
    m["y_rms_error_refined"] = _rms(mr.predict(wv, est[-1], x0=xv0) - yv)
    m["y_rms_error_refined_oe"] = _rms(mr.predict(wv, oe.theta, x0=xv0) - yv)
    t = np.arange(res.time.shape[0]) * dt
    fig, axes = new_figure(len(truth) + 1, 1, height_per_row=1.8)
    for i, ax in enumerate(axes[:-1]):
        ax.plot(t, est[:, i], lw=1.0, label="RCMR estimate")
        ax.axhline(truth[i], color="k", ls="--", lw=0.8, label="truth")
        ax.axhline(oe.theta[i], color="tab:red", ls=":", lw=1.0, label="batch output-error fit")
        ax.set_ylabel(names[i], fontsize="small")
        # the scale of the convergence (the start-up transient may leave it, up to the bounds)
        lo = min(0.5 * truth[i], mr.initial_estimates[i])
        hi = max(1.5 * truth[i], mr.initial_estimates[i])
        ax.set_ylim(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize="small", loc="upper right", ncol=3)
    axes[0].set_title(title)
    axes[-1].semilogy(t, np.maximum(err_t, 1e-6), lw=1.0, label="largest relative error")
    axes[-1].axhline(0.02, color="gray", ls=":", lw=0.8, label="2 %")
    axes[-1].set_ylabel("rel. error")
    axes[-1].set_xlabel("t (s)")
    axes[-1].legend(fontsize="small", loc="upper right")
    axes[-1].grid(True, alpha=0.3, which="both")
    return m, {"estimates": fig}


@experiment("mr-duffing-parameters", chapter="V",
            title="refinement of three Duffing parameters (damping, linear and cubic stiffness), "
                  "40 dB SNR",
            source="section 5.5.2 title (retrospective cost parameter estimation); plant, "
                   "excitation and settings reconstructed",
            checks=[
                Check("param_rel_error_max", "<=", 0.02, target_quick=0.04, source=library(
                    "largest relative error of the three at the end; measured 0.0040 full, "
                    "0.015 quick")),
                Check("param_rel_error_max_oe", "<=", 0.001, target_quick=0.003, source=library(
                    "the batch output-error fit on the same data; measured 0.00038 full, "
                    "0.0010 quick")),
                Check("y_rms_error_refined", "<=", 0.002, target_quick=0.008, unit="m",
                      source=library("free run on fresh data; measured 0.00068 full, 0.0028 "
                                     "quick; initial model 0.49"))])
def mr_duffing_parameters(ctx: Context) -> Outcome:
    n = ctx.nsteps(*STEPS)
    dt = DUFFING_VALUES["dt"]
    w = _duffing_force(n, ctx.rng)
    wv = _duffing_force(VALIDATION_STEPS, ctx.rng)
    truth_model = ModelRefinement(duffing(), structure="parameter", theta0=DUFFING_TRUE)
    y = _noisy(truth_model.predict(w, DUFFING_TRUE), ctx.rng)
    yv = truth_model.predict(wv, DUFFING_TRUE)          # noise-free validation output
    mr = ModelRefinement(duffing(), structure="parameter", theta0=DUFFING_START,
                         Rtheta=DUFFING_RTHETA, theta_limits=DUFFING_BOUNDS)
    m, figs = _refine(mr, DUFFING_TRUE, DUFFING_NAMES, y, w, wv, yv, dt,
                      "Duffing oscillator: parameter estimates (40 dB SNR)")
    notes = (f"{n} samples ({n * dt:.0f} s) of filtered random force; position measured with "
             f"white noise at {SNR_DB:.0f} dB SNR; start theta0 = {DUFFING_START.tolist()} "
             f"(truth {DUFFING_TRUE.tolist()}); G_f from the model's own sensitivity (default "
             "target filter); the batch output-error fit starts from the same theta0 within "
             "the same bounds.")
    return Outcome(m, figs, notes)


@experiment("mr-tanks-parameters", chapter="V",
            title="refinement of four flow coefficients of two cascaded tanks, 40 dB SNR",
            source="section 5.5.2 title (retrospective cost parameter estimation); plant "
                   "(cascaded-tanks form), excitation and settings reconstructed",
            checks=[
                Check("param_rel_error_max", "<=", 0.02, target_quick=0.025, source=library(
                    "largest relative error of the four at the end; measured 0.0016 full, "
                    "0.0085 quick")),
                Check("param_rel_error_max_oe", "<=", 0.001, source=library(
                    "the batch output-error fit on the same data; measured 0.00023 full, "
                    "0.00028 quick")),
                Check("y_rms_error_refined", "<=", 0.006, target_quick=0.03, unit="cm",
                      source=library("free run on fresh data; measured 0.0022 full, 0.010 "
                                     "quick; initial model 67"))])
def mr_tanks_parameters(ctx: Context) -> Outcome:
    n = ctx.nsteps(*STEPS)
    dt = TANKS_VALUES["dt"]
    w = _tanks_pump(n, ctx.rng)
    wv = _tanks_pump(VALIDATION_STEPS, ctx.rng)
    x0 = tanks_steady_state(float(w[0, 0]))
    xv0 = tanks_steady_state(float(wv[0, 0]))
    truth_model = ModelRefinement(cascaded_tanks(), structure="parameter", theta0=TANKS_TRUE,
                                  x0=x0)
    y = _noisy(truth_model.predict(w, TANKS_TRUE), ctx.rng)
    yv = truth_model.predict(wv, TANKS_TRUE, x0=xv0)
    mr = ModelRefinement(cascaded_tanks(), structure="parameter", theta0=TANKS_START, x0=x0,
                         Rtheta=TANKS_RTHETA, theta_limits=TANKS_BOUNDS)
    m, figs = _refine(mr, TANKS_TRUE, TANKS_NAMES, y, w, wv, yv, dt,
                      "cascaded tanks: flow-coefficient estimates (40 dB SNR)", xv0=xv0)
    notes = (f"{n} samples ({n * dt / 3600:.1f} h) of random pump levels in "
             f"[{TANKS_PUMP[0]}, {TANKS_PUMP[1]}] V held {TANKS_PUMP[2] * dt:.0f} s; both "
             f"levels measured with white noise at {SNR_DB:.0f} dB SNR; start theta0 = "
             f"{np.round(TANKS_START, 4).tolist()} (truth {TANKS_TRUE.tolist()}); initial "
             "state the steady state of the first pump level (known); G_f from the model's "
             "own sensitivity; the batch output-error fit starts from the same theta0 within "
             "the same bounds.")
    return Outcome(m, figs, notes)
