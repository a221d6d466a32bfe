"""Chapter X: seeker-guided pitch-plane missile, three-loop autopilot augmented by RCAC.

The dissertation text gives chapter X only by its outline and captions (Figs. 10.1-10.9,
Tables 10.1-10.4): autopilot vs RCAC with nominal aerodynamics, an
"oscillation penalty" in the RCAC cost, Cz perturbed by an affine map, Cm
off-nominal, 50-run Monte Carlo medians with noise on the pitch-rate sensor.
Every number below is reconstructed (docs/ch10-missile.md); the airframe
constants are the benchmark's (ALGORITHMS.md).
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..core.lti import as_discrete_ss
from ..methods.control.augmentation import RCACAugmentation
from ..montecarlo import dask_client, monte_carlo
from ..plotting import new_figure, plot_signals, plot_theta
from ..systems.missile import (G0, EngagementGeometry, FinActuator, PitchMissile,
                               ProportionalNavigation, ThreeLoopAutopilot, linear_closed_loop,
                               plot_engagements, simulate_engagement)
from . import Check, Context, Outcome, Table, experiment
from .checks import library

DOCS_PAGE = "ch10-missile.md"

# -- the design point and the loops (reconstructed) ------------------------
TRIM_MACH = 3.0            # benchmark Mach number
TRIM_ALTITUDE = 6096.0     # m (20 000 ft, the benchmark's altitude)
DT = 0.005                 # s: autopilot (and RK4) rate 200 Hz
PN_GAIN = 4.0              # navigation ratio
T_MAX = 15.0               # s
# RCAC augmentation (reconstructed; docs/ch10-missile.md, "Tuning")
RCAC_NC = 4
RCAC_NF = 20               # Markov parameters in G_f: covers the NMP undershoot (~25 samples)
RCAC_RTHETA = 100.0
RCAC_RU = 100.0            # keeps u out of the autopilot integrator's null direction
RCAC_U_LIMIT = math.radians(10.0)
OSC_WEIGHT = 30.0          # the "oscillation penalty" (Figs. 10.4, 10.5, 10.7, 10.8)

# -- Table 10.1 (reconstructed): initial conditions and distributions ------
RANGE = (4000.0, 8000.0)           # m, uniform
LAUNCH_ANGLE_DEG = (-5.0, 5.0)     # deg, uniform (initial flight-path angle)
TARGET_ALT = (-500.0, 500.0)       # m above the missile, uniform
TARGET_SPEED = 300.0               # m/s, head-on
MANEUVER_TIME = (0.5, 4.0)         # s, uniform; sign of the maneuver +-1 equally likely
MANEUVER_G = 3.0                   # g, all scenarios
MANEUVER_G_HARD = 6.0              # g, scenario "maneuver"
Q_NOISE_DEG = 0.5                  # deg/s, white pitch-rate sensor noise (1 sigma)
CZ_SCALE = (0.7, 1.3)              # perturbed: Cz -> s Cz + b
CZ_BIAS = (-0.05, 0.05)
CM_SCALE = (0.7, 1.3)              # perturbed: each Cm term scaled independently
ACT_OMEGA = (35.0, 50.0)           # rad/s, actuator bandwidth loss (nominal 150)

SCENARIOS = ("nominal", "perturbed", "actuator", "maneuver")
CONTROLLERS = ("autopilot", "rcac")
QUICK_RUNS = 50                    # Fig. 10.9: "a Monte Carlo run of 50"
FULL_RUNS = 500
Q_NOISE_SWEEP_DEG = (0.0, 1.0, 2.0, 4.0, 8.0)   # Fig. 10.9, besides Q_NOISE_DEG of the main run
Q_NOISE_SWEEP_QUICK = (0.0, 4.0)


@dataclass(frozen=True)
class MissileSetup:
    """What every run needs; small and picklable (shipped to Dask workers)."""

    nominal: PitchMissile = field(default_factory=PitchMissile)
    guidance: ProportionalNavigation = field(
        default_factory=lambda: ProportionalNavigation(N=PN_GAIN))
    t_max: float = T_MAX


@lru_cache(maxsize=4)
def _design(setup: MissileSetup):
    """Autopilot gains and the nominal linear closed loop (cached per process)."""
    ap = ThreeLoopAutopilot.design(setup.nominal, mach=TRIM_MACH, altitude=TRIM_ALTITUDE,
                                   dt=DT)
    lin = setup.nominal.linearize(mach=TRIM_MACH, altitude=TRIM_ALTITUDE)
    cl = as_discrete_ss(linear_closed_loop(lin, ap))
    return ap.gains(), cl


def make_autopilot(setup: MissileSetup) -> ThreeLoopAutopilot:
    """A fresh autopilot with the design gains."""
    g, _ = _design(setup)
    return ThreeLoopAutopilot(*g, dt=DT)


def make_rcac(setup: MissileSetup, *, penalty: bool = True) -> RCACAugmentation:
    """RCAC augmentation with G_f from the nominal linearized closed loop."""
    _, cl = _design(setup)
    return RCACAugmentation(cl, nc=RCAC_NC, nf=RCAC_NF, follow="command", z_scale=1.0 / G0,
                            osc_weight=OSC_WEIGHT if penalty else 0.0, Rtheta=RCAC_RTHETA,
                            Ru=RCAC_RU, u_limit=RCAC_U_LIMIT)


def draw_case(rng: np.random.Generator) -> dict:
    """One draw of Table 10.1 (the same draw serves every scenario of a run)."""
    case = {
        "range": rng.uniform(*RANGE),
        "launch_angle": math.radians(rng.uniform(*LAUNCH_ANGLE_DEG)),
        "target_altitude": rng.uniform(*TARGET_ALT),
        "maneuver_time": rng.uniform(*MANEUVER_TIME),
        "maneuver_sign": 1.0 if rng.random() < 0.5 else -1.0,
        "cz_scale": rng.uniform(*CZ_SCALE),
        "cz_bias": rng.uniform(*CZ_BIAS),
        "cm_scale": rng.uniform(*CM_SCALE, size=5),
        "act_omega": rng.uniform(*ACT_OMEGA),
    }
    case["noise"] = rng.standard_normal(int(math.ceil(T_MAX / DT)) + 2)
    return case


def scenario_setup(setup: MissileSetup, case: dict, scenario: str):
    """(truth missile, geometry) of one scenario for one draw."""
    m = setup.nominal
    g = MANEUVER_G
    if scenario == "perturbed":
        m = m.with_changes(aero=m.aero.perturbed(cz_scale=case["cz_scale"],
                                                 cz_bias=case["cz_bias"],
                                                 cm_scale=case["cm_scale"]))
    elif scenario == "actuator":
        a = m.actuator
        m = m.with_changes(actuator=FinActuator(omega=case["act_omega"], zeta=a.zeta,
                                                rate_limit=a.rate_limit, limit=a.limit))
    elif scenario == "maneuver":
        g = MANEUVER_G_HARD
    elif scenario != "nominal":
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {SCENARIOS}")
    geo = EngagementGeometry(range=case["range"], altitude=TRIM_ALTITUDE, mach=TRIM_MACH,
                             launch_angle=case["launch_angle"],
                             target_altitude=case["target_altitude"], target_speed=TARGET_SPEED,
                             maneuver_g=case["maneuver_sign"] * g,
                             maneuver_time=case["maneuver_time"])
    return m, geo


def engage(setup: MissileSetup, case: dict, scenario: str, controller: str, *,
           q_noise_deg: float = Q_NOISE_DEG, penalty: bool = True, record_theta=False):
    """Fly one engagement of one draw, scenario and controller."""
    m, geo = scenario_setup(setup, case, scenario)
    aug = None
    if controller == "rcac":
        aug = make_rcac(setup, penalty=penalty)
    elif controller != "autopilot":
        raise ValueError(f"unknown controller {controller!r}")
    return simulate_engagement(m, make_autopilot(setup), setup.guidance, geo, augmentation=aug,
                               q_noise=math.radians(q_noise_deg) * case["noise"],
                               t_max=setup.t_max, record_theta=record_theta,
                               label="RCAC" if aug is not None else "autopilot")


def mc_run(index: int, seedseq, setup: MissileSetup, scenarios: tuple,
           q_noise_deg: float) -> np.ndarray:
    """One Monte Carlo run: miss distances, shape (len(scenarios), 2) [autopilot, rcac]."""
    case = draw_case(np.random.default_rng(seedseq))
    out = np.empty((len(scenarios), 2))
    for i, sc in enumerate(scenarios):
        for j, ctl in enumerate(CONTROLLERS):
            out[i, j] = engage(setup, case, sc, ctl, q_noise_deg=q_noise_deg).miss
    return out


def miss_stats(miss: np.ndarray) -> tuple[float, float]:
    """(median, 95th percentile) of miss distances."""
    return float(np.median(miss)), float(np.percentile(miss, 95))


# -- figures -------------------------------------------------------------
def cdf_figure(misses: dict, *, title: str):
    """Empirical CDFs of the miss distance, both controllers, one panel per scenario."""
    names = list(misses)
    ncol = 2 if len(names) > 1 else 1
    nrow = math.ceil(len(names) / ncol)
    fig, axes = new_figure(nrow, ncol, height_per_row=2.6, width=8.0, sharex=False)
    axes = np.atleast_1d(axes).ravel()
    for ax, name in zip(axes, names):
        for j, ctl in enumerate(CONTROLLERS):
            x = np.sort(misses[name][:, j])
            y = np.arange(1, x.size + 1) / x.size
            ax.step(np.maximum(x, 1e-4), y, where="post", label=ctl)
        ax.set_xscale("log")
        ax.set_title(name, fontsize="medium")
        ax.set_xlabel("miss distance (m)")
        ax.set_ylabel("fraction of runs")
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize="small", loc="lower right")
    for ax in axes[len(names):]:
        ax.axis("off")
    fig.suptitle(title)
    return fig


def tracking_figure(results, *, title: str):
    """Acceleration tracking: a_c and a_n (g), and the fin commands (deg)."""
    fig, axes = new_figure(2, 1, height_per_row=2.4)
    for res in results:
        lines = plot_signals(axes[0], res.time, res.a_n / G0, label=f"a_n {res.label}",
                             legend=False)
        axes[0].plot(res.time, res.a_c / G0, ":", color=lines[0].get_color(),
                     label=f"a_c {res.label}")
        plot_signals(axes[1], res.time, np.degrees(res.delta_c), label=f"fin {res.label}",
                     legend=False)
        if np.any(res.u):
            plot_signals(axes[1], res.time, np.degrees(res.u), label=f"u RCAC ({res.label})",
                         style="--", legend=False, lw=0.8)
    axes[0].set_ylabel("accel (g)")
    axes[0].legend(fontsize="x-small", ncol=2)
    axes[1].set_ylabel("fin (deg)")
    axes[1].legend(fontsize="x-small", ncol=2)
    axes[1].set_xlabel("t (s)")
    axes[0].set_title(title)
    return fig


def theta_figure(res, *, title: str):
    """RCAC parameters theta(k) along an engagement (largest labelled, the rest as a band).

    The last 2 % of the engagement (the end game, where the gains jump as the range
    closes) is left out of the vertical scale, so the adaptation is visible.
    """
    fig, ax = new_figure(1, 1, width=7.5, height_per_row=3.0)
    theta = np.asarray(res.theta)
    t = res.time[: len(theta)]
    plot_theta(ax, t, theta, ylabel=r"$\theta(k)$")
    body = theta[: max(1, int(0.98 * len(theta)))]
    lo, hi = float(np.min(body)), float(np.max(body))
    pad = 0.1 * max(hi - lo, 1e-9)
    if np.min(theta) < lo - pad or np.max(theta) > hi + pad:
        ax.set_ylim(lo - pad, hi + pad)
        ax.text(0.01, 0.03, "end game (last 2 %) off scale", transform=ax.transAxes,
                fontsize="x-small", color="0.35")
    ax.set_xlabel("t (s)")
    ax.set_title(title, fontsize="medium")
    return fig


def fin_activity(res) -> float:
    """Total variation of the fin command, rad (oscillation measure)."""
    return float(np.sum(np.abs(np.diff(res.delta_c))))


# -- shared pieces of the three experiments --------------------------------
EXAMPLE_CASE = {"range": 6000.0, "launch_angle": math.radians(4.0), "target_altitude": 300.0,
                "maneuver_time": 2.5, "maneuver_sign": 1.0, "cz_scale": 0.7, "cz_bias": 0.05,
                "cm_scale": np.ones(5), "act_omega": 40.0}
"""The single engagement of Figs. 10.1-10.8 (reconstructed); Cz -> 0.7 Cz + 0.05 in 10.6-10.8."""


def _example_case():
    case = dict(EXAMPLE_CASE)
    case["noise"] = np.zeros(int(math.ceil(T_MAX / DT)) + 2)
    return case


def _nominal_run(index, seedseq, setup):
    """Misses [autopilot, RCAC, RCAC without penalty] of one draw, nominal scenario."""
    case = draw_case(np.random.default_rng(seedseq))
    return np.array([engage(setup, case, "nominal", "autopilot").miss,
                     engage(setup, case, "nominal", "rcac").miss,
                     engage(setup, case, "nominal", "rcac", penalty=False).miss])


@experiment("missile-nominal", chapter="X",
            title="missile, nominal aero: autopilot vs RCAC, with/without oscillation penalty",
            source="captions of Figs. 10.1-10.5, Table 10.2; settings reconstructed",
            options=("runs",),
            checks=[
                Check("miss_rcac", "<=", 0.07, unit="m", source=library(
                    "the single engagement of Figs. 10.1-10.5; measured 0.022 (autopilot 0.32)")),
                Check("miss_median_rcac", "<=", 0.08, unit="m", source=library(
                    "median over the runs of Table 10.2; measured 0.030 (100 runs), 0.026 (quick, 20)")),
                Check("miss_median_rcac_over_autopilot", "<=", 0.6, source=library(
                    "the augmentation lowers the autopilot's median miss; measured 0.21, 0.30 quick")),
                Check("fin_tv_penalty_over_nopenalty", "<=", 0.95, source=library(
                    "the oscillation penalty of Figs. 10.4-10.5 lowers the fin activity; "
                    "measured 0.79"))])
def missile_nominal(ctx: Context) -> Outcome:
    setup = MissileSetup()
    case = _example_case()
    r_ap = engage(setup, case, "nominal", "autopilot", q_noise_deg=0.0)
    r_np = engage(setup, case, "nominal", "rcac", q_noise_deg=0.0, penalty=False,
                  record_theta=True)
    r_p = engage(setup, case, "nominal", "rcac", q_noise_deg=0.0, penalty=True,
                 record_theta=True)
    r_np.label, r_p.label = "RCAC, no penalty", "RCAC, penalty"
    runs = int(ctx.option("runs", 20 if ctx.quick else 100))
    res = monte_carlo(_nominal_run, runs, seed=ctx.seed, args=(setup,), chunk_size=1,
                      progress=ctx.report_progress)
    miss = np.array(res.results)                       # (runs, [AP, RCAC, RCAC no penalty])
    m = {"miss_autopilot": r_ap.miss, "miss_rcac": r_p.miss, "miss_rcac_nopenalty": r_np.miss,
         "fin_tv_autopilot": fin_activity(r_ap), "fin_tv_rcac": fin_activity(r_p),
         "fin_tv_rcac_nopenalty": fin_activity(r_np), "runs": runs}
    for j, key in enumerate(("autopilot", "rcac", "rcac_nopenalty")):
        m[f"miss_median_{key}"], m[f"miss_p95_{key}"] = miss_stats(miss[:, j])
    m["miss_median_rcac_over_autopilot"] = m["miss_median_rcac"] / m["miss_median_autopilot"]
    m["fin_tv_penalty_over_nopenalty"] = m["fin_tv_rcac"] / m["fin_tv_rcac_nopenalty"]
    tables = {
        "table10_2": Table(
            ["controller", "median miss (m)", "95th percentile (m)"],
            [[ctl, m[f"miss_median_{k}"], m[f"miss_p95_{k}"]]
             for ctl, k in (("autopilot", "autopilot"), ("RCAC, penalty", "rcac"),
                            ("RCAC, no penalty", "rcac_nopenalty"))],
            title=f"Table 10.2: nominal aerodynamics, {runs} runs"),
        "runs": Table(["run", "autopilot (m)", "RCAC, penalty (m)", "RCAC, no penalty (m)"],
                      [[i, *row] for i, row in enumerate(miss.tolist())],
                      title="miss distance of every run, nominal aerodynamics", per_run=True)}
    figs = {
        "fig10_1_autopilot": plot_engagements([r_ap], title="Fig. 10.1: autopilot, nominal aero"),
        "fig10_2_rcac_nopenalty": plot_engagements(
            [r_ap, r_np], title="Fig. 10.2: RCAC without the oscillation penalty"),
        "fig10_3_theta_nopenalty": theta_figure(r_np, title="Fig. 10.3: theta(k), no penalty"),
        "fig10_4_rcac_penalty": plot_engagements(
            [r_ap, r_p], title="Fig. 10.4: RCAC with the oscillation penalty"),
        "fig10_5_theta_penalty": theta_figure(r_p, title="Fig. 10.5: theta(k), with penalty"),
        "accel_tracking": tracking_figure([r_ap, r_np, r_p],
                                          title="acceleration tracking, nominal aero"),
    }
    return Outcome(m, figs, tables=tables, notes=(
        f"Single engagement: range {EXAMPLE_CASE['range']:.0f} m, launch angle 4 deg, target "
        f"+300 m pulling 3 g from t = 2.5 s, no sensor noise. Table: {runs} draws of Table "
        f"10.1 (q noise {Q_NOISE_DEG} deg/s), seed {ctx.seed}. Oscillation penalty weight "
        f"{OSC_WEIGHT} on the sample-to-sample change of q."))


PERTURBED_CZ = {"cz_low": (0.7, 0.0), "cz_low_bias": (0.7, 0.05), "cz_mild": (0.8, -0.05),
                "cz_high": (1.3, -0.05)}
"""Table 10.3 (reconstructed): name -> (s, b), Cz -> s Cz + b."""
PERTURBED_CM = {"cm_all_low": (0.7,) * 5, "cm_all_high": (1.3,) * 5,
                "cm_dm_low": (1.0, 1.0, 1.0, 0.7, 1.0),
                "cm_unstable": (1.3, 1.3, 1.3, 0.7, 1.0)}
"""Table 10.4 (reconstructed): name -> factors on (am, bm, cm, dm, em)."""


def _cm_label(cm) -> str:
    """'am,bm,cm x1.3; dm x0.7' for factors on (am, bm, cm, dm, em)."""
    groups: dict = {}
    for coef, f in zip(("am", "bm", "cm", "dm", "em"), cm):
        if f != 1.0:
            groups.setdefault(f, []).append(coef)
    return "; ".join(f"{','.join(c)} x{f:g}" for f, c in groups.items()) or "nominal"


def _perturbed_run(index, seedseq, setup, cases, q_noise_deg):
    """Misses (len(cases), 2) of one draw for each fixed perturbation."""
    case = draw_case(np.random.default_rng(seedseq))
    out = np.empty((len(cases), 2))
    for i, (cz, cm) in enumerate(cases):
        m = setup.nominal.with_changes(aero=setup.nominal.aero.perturbed(
            cz_scale=cz[0], cz_bias=cz[1], cm_scale=cm))
        _, geo = scenario_setup(setup, case, "nominal")
        for j, ctl in enumerate(CONTROLLERS):
            aug = make_rcac(setup) if ctl == "rcac" else None
            out[i, j] = simulate_engagement(
                m, make_autopilot(setup), setup.guidance, geo, augmentation=aug,
                q_noise=math.radians(q_noise_deg) * case["noise"], t_max=setup.t_max).miss
    return out


@experiment("missile-perturbed", chapter="X",
            title="missile, off-nominal Cz (affine) and Cm: autopilot vs RCAC",
            source="captions of Figs. 10.6-10.8, Tables 10.3-10.4; settings reconstructed",
            options=("runs",),
            checks=[
                Check("miss_rcac_example", "<=", 0.2, unit="m", source=library(
                    "the engagement of Figs. 10.6-10.8 (Cz -> 0.7 Cz + 0.05); measured 0.064 "
                    "(autopilot 0.94)")),
                Check("miss_median_rcac", "<=", 0.12, unit="m", source=library(
                    "median over every run and perturbation of Tables 10.3-10.4; measured "
                    "0.051 (100 runs), 0.046 (quick, 20)")),
                Check("miss_median_rcac_over_autopilot", "<=", 0.5, source=library(
                    "the augmentation lowers the median miss under off-nominal aerodynamics; "
                    "measured 0.17, 0.21 quick")),
                Check("miss_p95_rcac_over_autopilot", "<=", 0.8, source=library(
                    "and its 95th percentile; measured 0.64, 0.45 quick"))])
def missile_perturbed(ctx: Context) -> Outcome:
    setup = MissileSetup()
    case = _example_case()
    aero = setup.nominal.aero.perturbed(cz_scale=case["cz_scale"], cz_bias=case["cz_bias"])
    truth = setup.nominal.with_changes(aero=aero)
    _, geo = scenario_setup(setup, case, "nominal")
    sims = {}
    for ctl in CONTROLLERS:
        aug = make_rcac(setup) if ctl == "rcac" else None
        sims[ctl] = simulate_engagement(truth, make_autopilot(setup), setup.guidance, geo,
                                        augmentation=aug, t_max=setup.t_max,
                                        record_theta=True, label=ctl)
    r_nom = engage(setup, case, "nominal", "autopilot", q_noise_deg=0.0)
    r_nom.label = "autopilot, nominal aero"
    cases = [(cz, (1.0,) * 5) for cz in PERTURBED_CZ.values()] + \
            [((1.0, 0.0), cm) for cm in PERTURBED_CM.values()]
    names = list(PERTURBED_CZ) + list(PERTURBED_CM)
    runs = int(ctx.option("runs", 20 if ctx.quick else 100))
    res = monte_carlo(_perturbed_run, runs, seed=ctx.seed, chunk_size=1,
                      args=(setup, tuple(cases), Q_NOISE_DEG), progress=ctx.report_progress)
    miss = np.array(res.results)                       # (runs, ncases, 2)
    m = {"miss_autopilot_example": sims["autopilot"].miss, "miss_rcac_example": sims["rcac"].miss,
         "miss_autopilot_example_nominal_aero": r_nom.miss, "runs": runs}
    rows3, rows4 = [], []
    for i, name in enumerate(names):
        for j, ctl in enumerate(CONTROLLERS):
            m[f"miss_median_{ctl}_{name}"], m[f"miss_p95_{ctl}_{name}"] = \
                miss_stats(miss[:, i, j])
        cz, cm = cases[i]
        label = f"{cz[0]:g} Cz {cz[1]:+g}" if name in PERTURBED_CZ else _cm_label(cm)
        row = [label, m[f"miss_median_autopilot_{name}"], m[f"miss_median_rcac_{name}"],
               m[f"miss_p95_autopilot_{name}"], m[f"miss_p95_rcac_{name}"]]
        (rows3 if name in PERTURBED_CZ else rows4).append(row)
    allm = miss.reshape(-1, 2)
    for j, ctl in enumerate(CONTROLLERS):
        m[f"miss_median_{ctl}"], m[f"miss_p95_{ctl}"] = miss_stats(allm[:, j])
    m["miss_median_rcac_over_autopilot"] = m["miss_median_rcac"] / m["miss_median_autopilot"]
    m["miss_p95_rcac_over_autopilot"] = m["miss_p95_rcac"] / m["miss_p95_autopilot"]
    header = ["case", "median AP (m)", "median RCAC (m)", "p95 AP (m)", "p95 RCAC (m)"]
    figs = {
        "fig10_6_autopilot_cz": plot_engagements(
            [r_nom, sims["autopilot"]], title="Fig. 10.6: autopilot, Cz -> 0.7 Cz + 0.05"),
        "fig10_7_rcac_cz": plot_engagements(
            [sims["autopilot"], sims["rcac"]],
            title="Fig. 10.7: RCAC (oscillation penalty), Cz -> 0.7 Cz + 0.05"),
        "fig10_8_theta_cz": theta_figure(sims["rcac"], title="Fig. 10.8: theta(k), Cz perturbed"),
        "accel_tracking": tracking_figure([sims["autopilot"], sims["rcac"]],
                                          title="acceleration tracking, Cz -> 0.7 Cz + 0.05"),
        "cdf": cdf_figure({n: miss[:, i] for i, n in enumerate(names)},
                          title="miss distance CDFs, fixed perturbations"),
    }
    tables = {
        "table10_3_cz": Table(header, rows3, title=f"Table 10.3: off-nominal Cz, {runs} runs"),
        "table10_4_cm": Table(header, rows4, title=f"Table 10.4: off-nominal Cm, {runs} runs"),
        "runs": Table(["run"] + [f"{n} {c} (m)" for n in names for c in ("AP", "RCAC")],
                      [[i, *miss[i].ravel().tolist()] for i in range(runs)],
                      title="miss distance of every run and case", per_run=True)}
    return Outcome(m, figs, tables=tables, notes=(
        f"Example: Cz -> {case['cz_scale']} Cz + {case['cz_bias']}. Tables: {runs} draws of "
        f"Table 10.1 per case (seed {ctx.seed}); Cm factors on (am, bm, cm, dm, em). RCAC "
        "knows only the nominal linearized closed loop (G_f)."))


@experiment("missile-mc", chapter="X",
            title="missile Monte Carlo: miss distance of autopilot vs RCAC, four scenarios (Dask)",
            source="caption of Fig. 10.9, Table 10.1; distributions reconstructed",
            options=("runs", "workers", "scheduler"),
            checks=[
                Check("miss_median_rcac_perturbed", "<=", 0.1, unit="m", source=library(
                    "median miss under perturbed aerodynamics; measured 0.038 (200 runs), "
                    "0.032 (quick, 50 runs)")),
                Check("miss_median_ratio_perturbed", "<=", 0.5, source=library(
                    "RCAC over the autopilot, perturbed; measured 0.16, 0.18 quick")),
                Check("miss_p95_ratio_perturbed", "<=", 0.9, source=library(
                    "95th percentiles, perturbed; measured 0.62, 0.42 quick")),
                Check("miss_median_ratio_nominal", "<=", 0.6, source=library(
                    "nominal aerodynamics: the augmentation does not hurt, it helps; "
                    "measured 0.22, 0.23 quick")),
                Check("rcac_wins_perturbed", ">=", 0.7, source=library(
                    "fraction of runs in which RCAC misses less; measured 0.89, 0.86 quick"))])
def missile_mc(ctx: Context) -> Outcome:
    setup = MissileSetup()
    runs = int(ctx.option("runs", QUICK_RUNS if ctx.quick else FULL_RUNS))
    workers = ctx.option("workers")
    scheduler = ctx.option("scheduler")
    # warm the compiled kernels here before workers start (they share numba's cache)
    case0 = draw_case(np.random.default_rng(np.random.SeedSequence(ctx.seed, spawn_key=(0,))))
    samples = {sc: [engage(setup, case0, sc, ctl) for ctl in CONTROLLERS]
               for sc in ("nominal", "perturbed")}
    sweep = Q_NOISE_SWEEP_QUICK if ctx.quick else Q_NOISE_SWEEP_DEG
    total = runs * (1 + len(sweep))
    done_before = [0]

    def progress(done, _total):
        ctx.report_progress(done_before[0] + done, total)

    t0 = time.perf_counter()
    serial = workers == 1 and scheduler is None
    with (contextlib.nullcontext() if serial else
          dask_client(workers=workers, scheduler=scheduler)) as client:
        t_start = time.perf_counter() - t0
        chunk = 1 if serial else None             # serial: progress after every run
        res = monte_carlo(mc_run, runs, seed=ctx.seed, args=(setup, SCENARIOS, Q_NOISE_DEG),
                          client=client, progress=progress, chunk_size=chunk)
        done_before[0] = runs
        sweep_res = []
        for qn in sweep:
            r = monte_carlo(mc_run, runs, seed=ctx.seed, args=(setup, ("nominal",), float(qn)),
                            client=client, progress=progress, chunk_size=chunk)
            done_before[0] += runs
            sweep_res.append(np.array(r.results)[:, 0, :])
    miss = np.array(res.results)                       # (runs, nscen, 2)
    m = {"runs": runs, "workers": res.nworkers,
         "runs_per_second": runs * len(SCENARIOS) / res.seconds,
         "engagements_per_second": runs * len(SCENARIOS) * 2 / res.seconds,
         "seconds_mc": res.seconds, "seconds_cluster_start": t_start}
    rows = []
    for i, sc in enumerate(SCENARIOS):
        for j, ctl in enumerate(CONTROLLERS):
            m[f"miss_median_{ctl}_{sc}"], m[f"miss_p95_{ctl}_{sc}"] = miss_stats(miss[:, i, j])
        m[f"rcac_wins_{sc}"] = float(np.mean(miss[:, i, 1] < miss[:, i, 0]))
        m[f"miss_median_ratio_{sc}"] = (m[f"miss_median_rcac_{sc}"]
                                        / m[f"miss_median_autopilot_{sc}"])
        m[f"miss_p95_ratio_{sc}"] = m[f"miss_p95_rcac_{sc}"] / m[f"miss_p95_autopilot_{sc}"]
        rows.append([sc, m[f"miss_median_autopilot_{sc}"], m[f"miss_median_rcac_{sc}"],
                     m[f"miss_p95_autopilot_{sc}"], m[f"miss_p95_rcac_{sc}"],
                     m[f"rcac_wins_{sc}"]])
    levels = sorted(set(sweep) | {Q_NOISE_DEG})
    by_level = dict(zip(sweep, sweep_res))
    by_level[Q_NOISE_DEG] = miss[:, SCENARIOS.index("nominal")]
    med = np.array([[np.median(by_level[qn][:, j]) for j in range(2)] for qn in levels])
    for qn, (a, b) in zip(levels, med):
        key = f"{qn:g}".replace(".", "p")
        m[f"qnoise{key}_miss_median_autopilot"], m[f"qnoise{key}_miss_median_rcac"] = a, b
    fig9, ax = new_figure(1, 1, height_per_row=3.2)
    for j, ctl in enumerate(CONTROLLERS):
        ax.plot(levels, med[:, j], "o-", label=ctl)
    ax.set_xlabel("pitch-rate noise sigma (deg/s)")
    ax.set_ylabel(f"median miss of {runs} runs (m)")
    ax.set_title("Fig. 10.9: nominal aero, noise on the sensing of q")
    ax.grid(True, alpha=0.3)
    ax.legend()
    def u(lohi):
        return f"U({lohi[0]:g}, {lohi[1]:g})"

    t101 = Table(["quantity", "value / distribution", "unit, scenario"], [
        ["range", u(RANGE), "m"], ["launch angle", u(LAUNCH_ANGLE_DEG), "deg"],
        ["altitude", f"{TRIM_ALTITUDE:g}", "m"], ["Mach", f"{TRIM_MACH:g}", ""],
        ["target altitude", u(TARGET_ALT), "m above"], ["target speed", f"{TARGET_SPEED:g}", "m/s"],
        ["target step", f"+-{MANEUVER_G:g} ({MANEUVER_G_HARD:g}: maneuver)", "g"],
        ["maneuver time", u(MANEUVER_TIME), "s"],
        ["q noise (1 sigma)", f"{Q_NOISE_DEG:g}", "deg/s"],
        ["Cz -> s Cz + b", f"s {u(CZ_SCALE)}, b {u(CZ_BIAS)}", "perturbed"],
        ["am..em factors", u(CM_SCALE) + " each", "perturbed"],
        ["actuator omega", u(ACT_OMEGA) + " (nom. 150)", "rad/s"]],
        title="Table 10.1: Monte Carlo draws")
    tres = Table(["scenario", "median AP (m)", "median RCAC (m)", "p95 AP (m)", "p95 RCAC (m)",
                  "fraction of runs RCAC better"], rows, title=f"miss distance, {runs} runs")
    for res_ in samples["perturbed"]:
        res_.label += ", perturbed"
    figs = {
        "cdf_scenarios": cdf_figure({sc: miss[:, i] for i, sc in enumerate(SCENARIOS)},
                                    title=f"miss-distance CDFs, {runs} runs per scenario"),
        "fig10_9_qnoise": fig9,
        "trajectories": plot_engagements(samples["nominal"] + samples["perturbed"][1:],
                                         title="run 0: nominal (both) and perturbed (RCAC)"),
        "accel_tracking": tracking_figure(samples["perturbed"],
                                          title="run 0, perturbed aerodynamics"),
    }
    tables = {"table10_1": t101, "table_results": tres,
              "runs": Table(["run"] + [f"{sc} {c} (m)" for sc in SCENARIOS
                                       for c in ("AP", "RCAC")],
                            [[i, *miss[i].ravel().tolist()] for i in range(runs)],
                            title="miss distance of every run and scenario", per_run=True)}
    return Outcome(m, figs, tables=tables, notes=(
        f"{runs} runs x {len(SCENARIOS)} scenarios x 2 controllers on {res.backend} "
        f"({res.nworkers} worker(s)); run i uses SeedSequence({ctx.seed}, spawn_key=(i,)). "
        f"The q-noise sweep reuses the same draws."))
