"""Structure recovery: `rc.identify` on random systems of each structure it offers.

For each structure, a Monte Carlo over random systems of that structure
(`systems.random_block`: stable blocks of orders 1-4, maps of five kinds —
polynomial, tanh saturation, dead zone, diode-like exponential, asymmetric
slopes), each identified with the defaults from one record (filtered Gaussian
noise) noise-free and with output noise at 40 dB SNR, and scored on a fresh test
input of the same class (free run from rest, like the truth): the relative test
RMS error against the noise-free test output, and, at 40 dB, the test RMS error
against the noisy test output in units of the noise RMS (1 for a perfect model).

Full form: 20 systems per structure (``--runs``), 4000 estimation samples; quick
form: 2 systems, 1500 samples. The targets are the library's own criteria
(reconstructed): noise-free median < 1e-3 and 90th percentile < 1e-2, at 40 dB a
median within 1.3 times the noise. Where a structure does not reach them the
checks fail and the docs say so.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from matplotlib.ticker import MaxNLocator

from ..methods.identification.measured.identify import identify
from ..plotting import new_figure
from ..systems.random_block import random_input, random_system
from . import Check, Context, Outcome, Table, experiment
from .checks import library

DOCS_PAGE = "measured-data.md"

#: Systems per structure (full, quick), estimation samples (full, quick), test samples.
RUNS = (20, 2)
SAMPLES = (4000, 1500)
TEST_SAMPLES = 2000
#: Output noise of the noisy records: 40 dB SNR.
SNR_DB = 40.0


def _one(structure, seed, n, snr_db):
    """Identify one random system; (relative test RMS, test RMS / noise RMS, row)."""
    rng = np.random.default_rng(seed)
    sysm = random_system(structure, rng)
    u = random_input(rng, n)
    y0 = sysm.simulate(u)
    sigma = 0.0 if snr_db is None else float(np.std(y0)) * 10 ** (-snr_db / 20)
    y = y0 + sigma * rng.standard_normal(n)
    ut = random_input(rng, TEST_SAMPLES)
    yt0 = sysm.simulate(ut)
    yt = yt0 + sigma * rng.standard_normal(ut.size)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = identify(u, y, structure, progress=False)
    secs = time.perf_counter() - t0
    with np.errstate(over="ignore", invalid="ignore"):
        yh = m.simulate(ut)[:, 0]
    err = yh - yt0
    rel = float(np.sqrt(np.mean(err ** 2)) / np.std(yt0)) if np.all(np.isfinite(err)) else 1e3
    ratio = float(np.sqrt(np.mean((yh - yt) ** 2)) / sigma) if sigma > 0 else float("nan")
    ratio = ratio if np.isfinite(ratio) else 1e3
    kept = any("linear model is returned" in str(w.message) for w in caught)
    row = [seed, sysm.description, "noise-free" if snr_db is None else f"{snr_db:.0f} dB",
           m.summary, rel, ratio if sigma > 0 else "", "yes" if kept else "", secs]
    return min(rel, 1e3), min(ratio, 1e3), row


def _run(ctx: Context, structure: str) -> Outcome:
    runs = int(ctx.option("runs", RUNS[1] if ctx.quick else RUNS[0]))
    n = SAMPLES[1] if ctx.quick else SAMPLES[0]
    rel0, ratio40, rows = [], [], []
    total = 2 * runs
    for i in range(runs):
        seed = ctx.seed * 1000 + i
        r, _, row = _one(structure, seed, n, None)
        rel0.append(r)
        rows.append(row)
        ctx.report_progress(len(rows), total)
        _, q, row = _one(structure, seed, n, SNR_DB)
        ratio40.append(q)
        rows.append(row)
        ctx.report_progress(len(rows), total)
    rel0, ratio40 = np.array(rel0), np.array(ratio40)
    metrics = {"median_rel_rms_noise_free": float(np.median(rel0)),
               "p90_rel_rms_noise_free": float(np.percentile(rel0, 90)),
               "worst_rel_rms_noise_free": float(rel0.max()),
               "median_noise_ratio_40db": float(np.median(ratio40)),
               "p90_noise_ratio_40db": float(np.percentile(ratio40, 90)),
               "systems": float(runs), "estimation_samples": float(n),
               "fit_seconds_mean": float(np.mean([r[-1] for r in rows]))}
    fig, axes = new_figure(1, 2, height_per_row=3.8, sharex=False)
    axes = np.ravel(axes)
    k = np.arange(runs)
    axes[0].semilogy(k, np.maximum(rel0, 1e-16), "o", label="noise-free")
    axes[0].axhline(1e-3, color="k", ls="--", lw=0.8, label="median target 1e-3")
    axes[0].axhline(1e-2, color="k", ls=":", lw=0.8, label="90th percentile target 1e-2")
    axes[0].set_xlabel("random system")
    axes[0].set_ylabel("relative test RMS error")
    axes[1].plot(k, ratio40, "s", color="tab:orange", label="40 dB SNR")
    axes[1].axhline(1.0, color="0.5", lw=0.8, label="noise level")
    axes[1].axhline(1.3, color="k", ls="--", lw=0.8, label="target 1.3")
    axes[1].set_xlabel("random system")
    axes[1].set_ylabel("test RMS error / noise RMS")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        # below the axes: inside, it covers points (the exact fits sit at the floor)
        ax.legend(fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))      # systems are numbered
    axes[0].set_title(f"{structure}: recovery of random systems")
    table = Table(["seed", "system", "record", "identified", "relative test RMS",
                   "test RMS / noise RMS", "linear kept", "fit (s)"], rows,
                  title=f"{structure}: every system", per_run=True)
    notes = (f"{runs} random {structure} systems, {n} estimation samples each, defaults; "
             f"noise-free median relative test RMS {metrics['median_rel_rms_noise_free']:.2e} "
             f"(90th percentile {metrics['p90_rel_rms_noise_free']:.2e}); at 40 dB the median "
             f"test error is {metrics['median_noise_ratio_40db']:.2f} times the noise RMS.")
    return Outcome(metrics=metrics, figures={"recovery": fig}, notes=notes,
                   tables={"systems": table},
                   captions={"recovery": "Relative free-run test error of each random system "
                             "identified noise-free (left) and test error in units of the noise "
                             "at 40 dB SNR (right)."})


_SRC = library("structure-recovery targets of the identify pipeline; full form: the "
               "targets the pipeline is held to (what was measured: docs/measured-data.md); "
               "quick form (2 systems): about 3 times the measured quick values, a "
               "regression guard")
#: Quick-form targets per structure (median, 90th percentile noise-free; 40 dB median),
#: about 3 times the values measured on the two quick systems.
#: (measured quick values when the guards were set: linear ~1e-15, 1.0; Hammerstein
#: 0.064, 0.098, 6.6 (two dead zones); Wiener 9.0e-3, 1.1e-2, 1.34; Wiener-Hammerstein
#: 0.028, 0.041, 2.9; feedback 1.2e-3, 1.2e-3, 1.08. Measured now: linear 5e-16, 7e-16,
#: 1.00; Hammerstein 4.2e-6, 6.9e-6, 1.00; Wiener 7.9e-7, 1.4e-6, 1.00; Wiener-Hammerstein
#: 1.7e-7, 3.0e-7, 1.00; feedback 4.5e-4, 8.1e-4, 1.01, with the nonlinear order screening
#: trying the orders below the BLA's: the dead-zone feedback system of seed 1, second
#: order with a 4th-order BLA, had been identified at order 4, 6.2e-3; now order 3, 6e-8.)
QUICK_TARGETS = {"linear": (1e-9, 1e-9, 1.3), "hammerstein": (0.2, 0.3, 20.0),
                 "wiener": (0.03, 0.035, 2.0), "wiener-hammerstein": (0.08, 0.12, 6.0),
                 "feedback": (0.004, 0.004, 1.3)}


def _checks(structure):
    m, p, q = QUICK_TARGETS[structure]
    return [Check("median_rel_rms_noise_free", "<", 1e-3, target_quick=m, unit="relative",
                  source=_SRC),
            Check("p90_rel_rms_noise_free", "<", 1e-2, target_quick=p, unit="relative",
                  source=_SRC),
            Check("median_noise_ratio_40db", "<=", 1.3, target_quick=q, unit="noise RMS",
                  source=_SRC)]


@experiment("recovery-linear", chapter="XII", title="structure recovery: random linear systems",
            source="reconstructed (library criterion)", options=("runs",),
            checks=_checks("linear"))
def recovery_linear(ctx: Context) -> Outcome:
    return _run(ctx, "linear")


@experiment("recovery-hammerstein", chapter="XII",
            title="structure recovery: random Hammerstein systems",
            source="reconstructed (library criterion)", options=("runs",),
            checks=_checks("hammerstein"))
def recovery_hammerstein(ctx: Context) -> Outcome:
    return _run(ctx, "hammerstein")


@experiment("recovery-wiener", chapter="XII", title="structure recovery: random Wiener systems",
            source="reconstructed (library criterion)", options=("runs",),
            checks=_checks("wiener"))
def recovery_wiener(ctx: Context) -> Outcome:
    return _run(ctx, "wiener")


@experiment("recovery-wiener-hammerstein", chapter="XII",
            title="structure recovery: random Wiener-Hammerstein systems",
            source="reconstructed (library criterion)", options=("runs",),
            checks=_checks("wiener-hammerstein"))
def recovery_wiener_hammerstein(ctx: Context) -> Outcome:
    return _run(ctx, "wiener-hammerstein")


@experiment("recovery-feedback", chapter="XII",
            title="structure recovery: random feedback (Duffing-type) systems",
            source="reconstructed (library criterion)", options=("runs",),
            checks=_checks("feedback"))
def recovery_feedback(ctx: Context) -> Outcome:
    return _run(ctx, "feedback")
