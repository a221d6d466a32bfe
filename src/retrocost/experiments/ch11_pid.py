"""Chapter XI: adaptive PID (RCAC with a PID regressor) against fixed PIDs.

Every case runs three controllers on the same plant and command: the adaptive
PID (`AdaptivePID`, G_f = the first Markov parameter of the nominal model), a
fixed PID tuned from the nominal model by `tune_pid_ise` (minimum step ISE with
peak sensitivity Ms <= 2) and the same fixed PID with back-calculation
anti-windup. Plants, commands and settings are reconstructed; see
docs/ch11-adaptive-pid.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import systems
from ..core.lti import as_discrete_ss, markov_parameters
from ..methods.control import AdaptivePID, FixedPID, pid_max_sensitivity, tune_pid_ise
from ..plotting import legend_outside, new_figure, rms_tail, time_axis
from ..results import SimulationResult
from ..simulate import simulate
from . import Check, Context, Outcome, experiment
from .checks import library

DOCS_PAGE = "ch11-adaptive-pid.md"
from ._common import step_response_metrics, steps

# "in most cases, a single Markov parameter is sufficient" (dissertation, ch. I outline of ch. XI)
NF_MARKOV = 1
MS_BOUND = 2.0            # robustness bound of the baseline tuning (Astrom-Hagglund range 1.4..2)
SETTLING_BAND = 0.02      # settling within 2% of the step size
# Gain bounds from the sign of H1 alone (the information G_f already carries): with z = y - r
# and H1 > 0 every gain of a negative-feedback PID is <= 0; the projection keeps them there.
SIGN_BOUNDS = (-np.inf, 0.0)
METHOD_LABEL = {"adaptive": "adaptive PID", "adaptive_nosat": "adaptive PID, Rsat = 0",
                "adaptive_diag": "adaptive PID, diagonal", "pid": "fixed PID (Ms <= 2)",
                "pid_aw": "fixed PID + anti-windup"}
METHOD_STYLE = {"adaptive": ("-", 1.1), "adaptive_nosat": ("-", 0.8), "adaptive_diag": ("-", 0.8),
                "pid": ("--", 0.9), "pid_aw": (":", 1.1)}


@dataclass
class _Case:
    """A plant (or a sequence of plants), a command and the adaptive settings."""

    plants: list                    # plants[i] acts from sample switch[i-1] on
    r: np.ndarray                   # (nsteps, lz)
    adaptive: dict                  # name -> AdaptivePID
    switch: list = field(default_factory=list)
    u_limits: tuple | None = None
    title: str = ""


def _run(case: _Case, ctl) -> SimulationResult:
    """`simulate` over the plant sequence, the state carried across each switch."""
    bounds = [0] + list(case.switch) + [case.r.shape[0]]
    parts, x0 = [], None
    for i, plant in enumerate(case.plants):
        seg = slice(bounds[i], bounds[i + 1])
        res = simulate(plant, ctl, case.r[seg], x0=x0, u_limits=case.u_limits, reset=(i == 0))
        ss = as_discrete_ss(plant)
        x0 = ss.A @ res.x[-1] + ss.B @ res.u_applied[-1]
        parts.append(res)
    if len(parts) == 1:
        return parts[0]
    cat = {f: np.concatenate([getattr(p, f) for p in parts])
           for f in ("r", "y", "z", "u", "u_applied", "x")}
    theta = None if parts[0].theta is None else np.concatenate([p.theta for p in parts])
    return SimulationResult(time=np.arange(case.r.shape[0]) * parts[0].time[1], theta=theta,
                            **cat)


def _baselines(model, u_limits):
    g = tune_pid_ise(model, max_sensitivity=MS_BOUND)
    lz = as_discrete_ss(model).noutputs
    kw = dict(lz=lz, u_limits=u_limits)
    return g, {"pid": FixedPID(g["Kp"], g["Ki"], g["Kd"], **kw),
               "pid_aw": FixedPID(g["Kp"], g["Ki"], g["Kd"], anti_windup=True, **kw)}


def _compare(case: _Case) -> Outcome:
    gains, fixed = _baselines(case.plants[0], case.u_limits)
    controllers = {**case.adaptive, **fixed}
    results = {name: _run(case, ctl) for name, ctl in controllers.items()}
    r_size = float(np.abs(case.r).max())
    after = case.switch[-1] if case.switch else 0
    metrics = {}
    for name, res in results.items():
        m = step_response_metrics(res.y, res.r, band=SETTLING_BAND)
        metrics[f"z_rms_tail_{name}"] = rms_tail(res.z)
        metrics[f"z_rms_tail_rel_{name}"] = rms_tail(res.z) / r_size
        metrics[f"overshoot_percent_{name}"] = m["overshoot_percent"]
        metrics[f"settling_steps_{name}"] = m["settling_steps"]
        metrics[f"u_max_{name}"] = float(np.abs(res.u).max())
        ml = step_response_metrics(res.y, res.r, band=SETTLING_BAND, start=1)
        metrics[f"overshoot_percent_later_{name}"] = ml["overshoot_percent"]
        if case.u_limits is not None:
            metrics[f"sat_fraction_{name}"] = float(np.mean(np.any(res.u != res.u_applied,
                                                                   axis=1)))
        if case.switch:
            ma = step_response_metrics(res.y, res.r, band=SETTLING_BAND, start=after)
            metrics[f"overshoot_percent_after_{name}"] = ma["overshoot_percent"]
            metrics[f"settling_steps_after_{name}"] = ma["settling_steps"]
        if name.startswith("adaptive"):
            metrics[f"n_projected_{name}"] = controllers[name].n_projected
    lz = case.r.shape[1]
    for term in ("Kp", "Ki", "Kd"):
        for (a, b), v in np.ndenumerate(gains[term]):
            if lz == 1 or a == b:
                metrics[f"pid_{term}" + ("" if lz == 1 else f"_{a + 1}")] = float(v)
    metrics["pid_Ms"] = gains["Ms"]
    metrics["pid_step_ise"] = gains["ise"]
    if case.switch:      # robustness of the fixed gains on the plant after the (last) change
        metrics["pid_Ms_after_change"] = pid_max_sensitivity(case.plants[-1], gains["Kp"],
                                                             gains["Ki"], gains["Kd"])
    adaptive_name, adaptive = next(iter(case.adaptive.items()))
    if lz == 1:
        metrics["pid_aw_Kt"] = float(fixed["pid_aw"].Kt[0])
        for term, K in adaptive.gains().items():
            metrics[f"adaptive_{term}_final"] = float(K[0, 0])
        if case.switch:
            before = adaptive.gains(results[adaptive_name].theta[after - 1])
            for term, K in before.items():
                metrics[f"adaptive_{term}_before_change"] = float(K[0, 0])
    notes = (f"{case.title}. Adaptive: " + "; ".join(f"{n} = {c!r}" for n, c in
                                                      case.adaptive.items())
             + f". Fixed PID (tune_pid_ise, Ms <= {MS_BOUND}): Kp = {_fmt(gains['Kp'])}, "
               f"Ki = {_fmt(gains['Ki'])}, Kd = {_fmt(gains['Kd'])}, Ms = {gains['Ms']:.3g}; "
               f"anti-windup tracking gain Kt = {_fmt(fixed['pid_aw'].Kt)}.")
    figures = {"responses": _response_figure(results, case),
               "gains": _gain_figure(results, case, adaptive, gains)}
    return Outcome(metrics, figures, notes)


def _fmt(a) -> str:
    a = np.asarray(a)
    return f"{float(a.ravel()[0]):.4g}" if a.size == 1 else np.array2string(a, precision=4)


def _response_figure(results, case: _Case):
    lz = case.r.shape[1]
    panels = ["y"] + ["u"] + (["ua"] if case.u_limits is not None else [])
    fig, axes = new_figure(len(panels) * lz, 1, width=8.0, height_per_row=1.9)
    axes = np.atleast_1d(axes)
    any_res = next(iter(results.values()))
    t, xlabel = time_axis(case.r.shape[0], _dt(case.plants[0]))
    for j in range(lz):
        sub = "" if lz == 1 else f"$_{j + 1}$"
        row = {p: axes[len(panels) * j + i] for i, p in enumerate(panels)}
        row["y"].plot(t, any_res.r[:, j], color="k", lw=0.8, label="command r")
        for name, res in results.items():
            style, lw = METHOD_STYLE.get(name, ("-", 0.9))
            label = METHOD_LABEL.get(name, name)
            row["y"].plot(t, res.y[:, j], style, lw=lw, label=label)
            row["u"].plot(t, res.u[:, j], style, lw=lw, label=label)
            if "ua" in row:
                row["ua"].plot(t, res.u_applied[:, j], style, lw=lw, label=label)
        row["y"].set_ylabel(f"(a) r{sub}, y{sub}")
        row["u"].set_ylabel(r"(b) u = $\theta\phi$" + sub + "\n(before saturation)")
        if "ua" in row:
            row["ua"].set_ylabel(f"(c) applied sat(u){sub}")
            lo, hi = (np.broadcast_to(b, (lz,))[j] for b in case.u_limits)
            for ax in (row["u"], row["ua"]):
                ax.axhline(lo, color="r", lw=0.6, ls="--", label="saturation limits")
                ax.axhline(hi, color="r", lw=0.6, ls="--")
            span = hi - lo
            row["u"].set_ylim(lo - 1.5 * span, hi + 1.5 * span)
        for ax in row.values():
            ax.grid(True, alpha=0.3)
            for s in case.switch:
                ax.axvline(t[s], color="0.4", lw=0.8, ls="-.")

        ymax = 1.6 * float(np.abs(any_res.r[:, j]).max())
        row["y"].set_ylim(-ymax, ymax)
    handles, labels = axes[0].get_legend_handles_labels()
    for h, lab in zip(*axes[1].get_legend_handles_labels()):
        if lab == "saturation limits":
            handles.append(h)
            labels.append(lab)
            break
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4),
               fontsize="small", frameon=False)
    axes[0].set_title(case.title, fontsize="medium")
    axes[-1].set_xlabel(xlabel)
    return fig


def _gain_figure(results, case: _Case, adaptive: AdaptivePID, gains):
    """The adaptive gains over the run, each on its own scale, with the fixed PID's gain.

    The fixed gain is drawn as a dashed line when it lies within a few times the range
    of the adaptive trace; otherwise (the adaptive gains can be 100x smaller) its
    value is written in the panel, so the adaptive trace stays readable.
    """
    name = next(iter(case.adaptive))
    K = adaptive.gains(results[name].theta)
    fig, axes = new_figure(len(K), 1, width=8.0, height_per_row=1.8)
    axes = np.atleast_1d(axes)
    t, xlabel = time_axis(case.r.shape[0], _dt(case.plants[0]))
    for ax, (term, hist) in zip(axes, K.items()):
        lu, lz = hist.shape[1:]
        traces = []
        for a in range(lu):
            for b in range(lz):
                if adaptive.structure == "diagonal" and a != b:
                    continue
                lab = term if lu * lz == 1 else f"{term}[{a + 1},{b + 1}]"
                ax.plot(t, hist[:, a, b], lw=1.1, color=f"C{(a * lz + b) % 10}",
                        label=f"{lab} adaptive")
                traces.append(hist[:, a, b])
        lo, hi = float(np.min(traces)), float(np.max(traces))
        span = max(hi - lo, 1e-3 * max(abs(lo), abs(hi)), 1e-12)
        off = []
        for a in range(min(lu, lz)):
            g = float(gains[term][a, a])
            lab = f"{term}{'' if lz == 1 else f'[{a + 1},{a + 1}]'} fixed PID"
            if lo - 3 * span <= g <= hi + 3 * span:
                ax.axhline(g, ls="--", lw=0.9, color=f"C{(a * lz + a) % 10}", label=lab)
            else:
                off.append(f"{lab} = {g:.3g}")
        if off:
            ax.text(0.99, 0.05, "off scale: " + "; ".join(off), transform=ax.transAxes,
                    ha="right", fontsize="x-small", color="0.3")
        for s in case.switch:
            ax.axvline(t[s], color="0.4", lw=0.8, ls="-.")
        ax.set_ylabel(term)
        ax.grid(True, alpha=0.3)
        legend_outside(ax, fontsize="x-small")
    axes[0].set_title(f"{case.title}: PID gains ({name}: {adaptive.structure} structure)",
                      fontsize="medium")
    axes[-1].set_xlabel(xlabel)
    return fig


def _dt(plant):
    """The plant's sample time in seconds, or None when it is not given."""
    dt = getattr(as_discrete_ss(plant), "dt", None)
    return None if dt is True or dt in (None, 0, 1) else float(dt)


# -- the four cases -------------------------------------------------------------------------

PID_SISO_LEVELS = [1.0, -0.5, 2.0]
PID_SISO_RTHETA = 1e3            # slow, safe adaptation on the lightly damped plant
PID_NU = 1.0                     # z / (1 + nu |z|) in every case


@experiment("pid-siso", chapter="XI",
            title="adaptive PID vs fixed PIDs, lightly damped plant, steps",
            source="reconstructed (dissertation ch. XI: adaptive PID for setpoint tracking)",
            checks=[
                Check("z_rms_tail_rel_adaptive", "<=", 1e-7, target_quick=8e-5, source=library(
                    "tail RMS of z over the command; measured 3.8e-8 full, 2.6e-5 quick")),
                Check("overshoot_percent_adaptive", "<=", 2.0, unit="%", source=library(
                    "worst step overshoot; measured 5e-4 (the tuned fixed PID: 16 %)")),
                Check("settling_steps_adaptive", "<=", 300, unit="samples", source=library(
                    "worst 2 % settling; measured 149-155"))])
def pid_siso(ctx: Context) -> Outcome:
    G = systems.lightly_damped()
    n = ctx.nsteps(3000, quick=1500)
    ctl = AdaptivePID(markov_parameters(G, NF_MARKOV), Rtheta=PID_SISO_RTHETA, nu=PID_NU,
                      gain_bounds=SIGN_BOUNDS)
    return _compare(_Case([G], steps(n, PID_SISO_LEVELS), {"adaptive": ctl},
                          title="pid-siso: lightly damped plant (zeta = 0.1), G_f = H1"))


PID_SAT_LIMIT = 1.0              # |u| <= 1; steady controls are 0.5, 0.5, 0.75
PID_SAT_LEVELS = [1.0, -1.0, 1.5]
PID_SAT_RTHETA = 1.0
PID_SAT_RSAT = 100.0


@experiment("pid-saturation", chapter="XI", title="adaptive PID under actuator saturation (windup)",
            source="reconstructed (after dissertation Fig. 11.3: integrator with windup)",
            checks=[
                Check("overshoot_percent_adaptive", "<=", 20.0, unit="%", source=library(
                    "no windup: measured 10.1 (fixed PID without anti-windup: 29 %)")),
                Check("u_max_adaptive", "<=", 2.0, source=library(
                    "the internal control stays near the limit 1; measured 1.19 (fixed PID: 15)")),
                Check("z_rms_tail_rel_adaptive", "<=", 1e-8, target_quick=3e-5, source=library(
                    "tail RMS of z over the command; measured 3.0e-9 full, 1.0e-5 quick"))])
def pid_saturation(ctx: Context) -> Outcome:
    G = systems.slow_lag()
    n = ctx.nsteps(3000, quick=1500)
    H = markov_parameters(G, NF_MARKOV)
    lim = (-PID_SAT_LIMIT, PID_SAT_LIMIT)
    adaptive = {
        "adaptive": AdaptivePID(H, Rtheta=PID_SAT_RTHETA, nu=PID_NU, Rsat=PID_SAT_RSAT,
                                u_limits=lim, gain_bounds=SIGN_BOUNDS),
        "adaptive_nosat": AdaptivePID(H, Rtheta=PID_SAT_RTHETA, nu=PID_NU, u_limits=lim,
                                      gain_bounds=SIGN_BOUNDS),
    }
    return _compare(_Case([G], steps(n, PID_SAT_LEVELS), adaptive, u_limits=lim,
                          title=f"pid-saturation: slow lag 0.1/(q - 0.95), |u| <= {PID_SAT_LIMIT}"))


PID_MIMO_LEVELS = [[1.0, -0.5], [-1.0, 1.0], [0.5, 0.5]]
PID_MIMO_RTHETA = 100.0
PID_MIMO_LIMIT = 1.1             # steady |u| <= 1.083 for these commands


@experiment("pid-mimo", chapter="XI", title="adaptive MIMO PID, 2x2 coupled plant, saturation",
            source="plant of the public laboratory code; case after dissertation Figs. 11.6-11.11",
            checks=[
                Check("z_rms_tail_rel_adaptive", "<=", 1e-10, source=library(
                    "exact following at the end: measured 2e-16 full, 3e-12 quick")),
                Check("overshoot_percent_adaptive_diag", "<=", 2.0, unit="%", source=library(
                    "decentralized gains; measured 0.014")),
                Check("overshoot_percent_adaptive", "<=", 45.0, unit="%", source=library(
                    "full gain matrices overshoot more; measured 30.8 (fixed PID: 6 %)")),
                Check("settling_steps_adaptive", "<=", 100, unit="samples", source=library(
                    "worst 2 % settling; measured 42-44"))])
def pid_mimo(ctx: Context) -> Outcome:
    G = systems.mimo_2x2()
    n = ctx.nsteps(3000, quick=1500)
    H = markov_parameters(G, NF_MARKOV)
    lim = (-PID_MIMO_LIMIT, PID_MIMO_LIMIT)
    adaptive = {
        # full structure: the off-diagonal gains may take either sign
        "adaptive": AdaptivePID(H, Rtheta=PID_MIMO_RTHETA, nu=PID_NU, Rsat=PID_SAT_RSAT,
                                u_limits=lim),
        "adaptive_diag": AdaptivePID(H, structure="diagonal", Rtheta=PID_MIMO_RTHETA, nu=PID_NU,
                                     Rsat=PID_SAT_RSAT, u_limits=lim, gain_bounds=SIGN_BOUNDS),
    }
    return _compare(_Case([G], steps(n, PID_MIMO_LEVELS, 2), adaptive, u_limits=lim,
                          title=f"pid-mimo: 2x2 coupled plant, |u_i| <= {PID_MIMO_LIMIT}"))


PID_CHANGE_LEVELS = [1.0, -0.5, 1.0, -0.5]
PID_CHANGE_AFTER = dict(b=0.15, pole=0.9)   # H1 x1.5, pole 0.95 -> 0.9 (DC gain 2 -> 1.5)
PID_CHANGE_RTHETA = 1.0
PID_CHANGE_LAM = 0.9995                     # forgetting, so the gains can re-adapt


@experiment("pid-plant-change", chapter="XI",
            title="adaptive PID, plant gain and pole change mid-run",
            source="reconstructed",
            checks=[
                Check("overshoot_percent_after_adaptive", "<=", 10.0, unit="%", source=library(
                    "after the plant change; measured 3.0 full, 4.5 quick (fixed PID: 60 %)")),
                Check("settling_steps_after_adaptive", "<=", 60, unit="samples", source=library(
                    "after the change; measured 23 full, 28 quick")),
                Check("z_rms_tail_rel_adaptive", "<=", 5e-8, target_quick=8e-6, source=library(
                    "tail RMS of z over the command; measured 1.7e-8 full, 2.5e-6 quick"))])
def pid_plant_change(ctx: Context) -> Outcome:
    G1 = systems.slow_lag()
    G2 = systems.slow_lag(**PID_CHANGE_AFTER)
    n = ctx.nsteps(4000, quick=2000)
    ctl = AdaptivePID(markov_parameters(G1, NF_MARKOV), Rtheta=PID_CHANGE_RTHETA,
                      lam=PID_CHANGE_LAM, nu=PID_NU, gain_bounds=SIGN_BOUNDS)
    return _compare(_Case([G1, G2], steps(n, PID_CHANGE_LEVELS), {"adaptive": ctl},
                          switch=[n // 2],
                          title="pid-plant-change: 0.1/(q - 0.95) -> 0.15/(q - 0.9) at mid-run"))
