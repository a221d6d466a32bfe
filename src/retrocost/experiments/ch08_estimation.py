"""Chapter VIII: adaptive state estimation with an unknown harmonic input, against Kalman filters.

Each experiment simulates a system driven by an unknown harmonic input (plus
random process and sensor noise), then estimates its states with the
adaptive state estimator (`AdaptiveStateEstimator`, no covariances needed)
and with filterpy's KF or EKF and UKF on the same data, with the true noise
covariances and with mistuned ones (`_estimation.py`). The example titles
are the dissertation's (ch. VIII table of contents and captions of Figs. 8.2-8.17);
systems, inputs, noise levels and estimator settings are reconstructed
(docs/ch08-state-estimation.md).
"""

from __future__ import annotations

import numpy as np

from ..core.model_copy import LinearModelCopy
from ..methods.estimation import AdaptiveStateEstimator
from ..plotting import new_figure
from ..systems import PlanarLinkage, VanDerPol, dual_smd
from ..systems.linkage import LINKAGE_DT
from ..systems.spring_mass import SMD_DT, SMD_STIFFNESS
from ..systems.vanderpol import VDP_DT
from . import Check, Context, Outcome, experiment
from ._estimation import Scenario, compare, harmonic, simulate_truth
from .checks import library

DOCS_PAGE = "ch08-state-estimation.md"

# Reconstructed settings (the dissertation gives only the example titles).
SMD_INPUT = (1.0, 0.7)          # unknown force on m1: amplitude N, frequency rad/s
SMD_SIGMA_U = 0.02              # N, process noise: random forces on both masses
SMD_SIGMA_Y = 0.01              # m, sensor noise
SMD_SIGMA_X0 = 0.5              # spread of the true initial state
SMD_MODEL_K1 = 1.3              # model-error case: the model's k1 is 30% too stiff
LINK_INPUT = (0.5, 0.5)         # unknown base torque: amplitude N m, frequency rad/s
LINK_SIGMA_U = 0.01             # N m, torque noise at both joints
LINK_SIGMA_Y = 0.005            # m, tip sensor noise
LINK_SIGMA_X0 = 0.2
LINK_SUBSTEPS_TRUE, LINK_SUBSTEPS_MODEL = 8, 4
VDP_INPUT = (0.5, 1.3)          # unknown force: amplitude, frequency rad/s
VDP_SIGMA_U = 0.02
VDP_SIGMA_Y = 0.01
VDP_X0_TRUE = (-1.0, 1.5)
VDP_X0_GUESS = (0.5, 0.0)
VDP_P0 = 1.0
VDP_SUBSTEPS_TRUE, VDP_SUBSTEPS_MODEL = 4, 2

# Estimator settings (reconstructed; docs/ch08-state-estimation.md). nc >= 2 per harmonic
# lets the regressor hold the input's internal model; G_f is the model's first nf Markov
# parameters (of the linearization at rest for the nonlinear models).
SMD_ASE = dict(nc=6, nf=20, Rtheta=1.0, Ru=0.03)
LINK_ASE = dict(nc=6, nf=20, Rtheta=1.0, Ru=0.1)
VDP_ASE = dict(nc=4, nf=10, Rtheta=1.0, Ru=0.01, lam=0.99)


def _linear_scenario(ctx: Context, title, truth, model_sys, input_, sigma_u, sigma_y,
                     sigma_x0, n, unmeasured, names):
    """Truth x+ = A x + B [w + n1, n2], y = C x + e; the model knows A, B, C (or wrong ones)."""
    rng = ctx.rng
    A, B, C = (np.asarray(M, dtype=float) for M in (truth.A, truth.B, truth.C))
    nx, nu = B.shape
    w = harmonic(n, truth.dt, input_[0], input_[1])
    u = sigma_u * rng.standard_normal((n, nu))
    u[:, 0] += w
    x0 = sigma_x0 * rng.standard_normal(nx)
    X, Y = simulate_truth(lambda x, uk: A @ x + B @ uk, lambda x: C @ x, x0, u, sigma_y, rng)
    model = LinearModelCopy(model_sys, v_inputs=[0], w_inputs=[])
    Bm = np.asarray(model_sys.B, dtype=float)
    return Scenario(title=title, x=X, y=Y, w=w, model=model,
                    Q=sigma_u ** 2 * Bm @ Bm.T, R=np.atleast_2d(sigma_y ** 2),
                    Qw=0.5 * input_[0] ** 2 * np.outer(Bm[:, 0], Bm[:, 0]),
                    x0=np.zeros(nx), P0=sigma_x0 ** 2 * np.eye(nx), unmeasured=unmeasured,
                    linear=True, dt=float(truth.dt), state_names=names)


def _nonlinear_scenario(ctx: Context, title, plant, dt, input_, sigma_u, sigma_y, x0_true,
                        x0_guess, P0, substeps, n, unmeasured):
    """Truth: RK4 with `substeps[0]` steps per sample; model copy: `substeps[1]`."""
    rng = ctx.rng
    w = harmonic(n, dt, input_[0], input_[1])
    u = sigma_u * rng.standard_normal((n, plant.nu))
    u[:, 0] += w
    X, Y = simulate_truth(lambda x, uk: plant.step(x, uk, dt, substeps[0]),
                          lambda x: plant.output(0.0, x), x0_true, u, sigma_y, rng)
    model = plant.model_copy(dt, substeps[1], v_inputs=(0,))
    noise_model = plant.model_copy(dt, substeps[1], v_inputs=tuple(range(plant.nu)))
    Bd = noise_model.linearization(np.zeros(plant.nx), np.zeros(plant.nu))[1]
    return Scenario(title=title, x=X, y=Y, w=w, model=model,
                    Q=sigma_u ** 2 * Bd @ Bd.T, R=np.atleast_2d(sigma_y ** 2),
                    Qw=0.5 * input_[0] ** 2 * np.outer(Bd[:, 0], Bd[:, 0]),
                    x0=np.asarray(x0_guess, dtype=float), P0=P0 * np.eye(plant.nx),
                    unmeasured=unmeasured, linear=False, dt=dt,
                    state_names=list(plant.state_names))


def _outcome(sc: Scenario, ase, notes: str, extra_figures=None) -> Outcome:
    metrics, figures, est, tables = compare(sc, ase)
    if extra_figures:
        figures.update(extra_figures(sc, est))
    sub = ase.subsystem
    settings = (f"ASE: nc={ase.nc}, G_f = first {sub.nf} Markov parameters, Rtheta={ase.Rtheta}, "
                f"Ru={ase.Ru}, lam={ase.lam} (ltheta={sub.ltheta})")
    return Outcome(metrics, figures, tables=tables,
                   notes=f"{settings}. {notes} Kalman filters: true Q, R; Q/100 and R x100 "
                         f"(mistuned); true Q, R plus the unknown input as white noise (inputq).")


def _ase_checks(rmse, rmse_q, ol, ol_q, kal, kal_q, measured: str, kalman: str = "KF"):
    """RMSE of the unmeasured states, and against the open loop and the Kalman filter."""
    return [
        Check("rmse_ase", "<=", rmse, target_quick=rmse_q, source=library(
            f"RMSE of the unmeasured states, last 50 %; measured {measured}")),
        Check("rmse_ase_over_openloop", "<=", ol, target_quick=ol_q, source=library(
            "the correction removes most of the open-loop model's error")),
        Check("rmse_ase_over_kalman", "<=", kal, target_quick=kal_q, source=library(
            f"against the {kalman} with the true Q, R, not told the input"))]


_SMD_NAMES = ["q1", "q2", "q1dot", "q2dot"]


@experiment("ase-smd-mp", chapter="VIII",
            title="ASE vs KF/UKF, dual spring-mass-damper, minimum-phase measurement",
            source="dissertation ch. VIII Example 1 (title, Fig. 8.2); numbers reconstructed",
            checks=_ase_checks(0.09, 0.09, 0.06, 0.06, 0.3, 0.3, "0.035 full, 0.036 quick"))
def ase_smd_mp(ctx: Context) -> Outcome:
    sys = dual_smd("mp")
    n = ctx.nsteps(4000, quick=1600)
    sc = _linear_scenario(ctx, "dual SMD, y = q1 (MP)", sys, sys, SMD_INPUT, SMD_SIGMA_U,
                          SMD_SIGMA_Y, SMD_SIGMA_X0, n, (1, 2, 3), _SMD_NAMES)
    ase = AdaptiveStateEstimator(sc.model, **SMD_ASE)
    return _outcome(sc, ase, f"Unknown force {SMD_INPUT[0]} sin({SMD_INPUT[1]} t) N on m1, "
                             f"dt = {SMD_DT} s; RMSE over q2, q1', q2'.")


@experiment("ase-smd-nmp", chapter="VIII",
            title="ASE vs KF/UKF, dual spring-mass-damper, nonminimum-phase measurement",
            source="dissertation ch. VIII Example 2 (title); numbers reconstructed",
            checks=_ase_checks(0.08, 0.13, 0.06, 0.1, 0.2, 0.3, "0.027 full, 0.054 quick"))
def ase_smd_nmp(ctx: Context) -> Outcome:
    sys = dual_smd("nmp")
    n = ctx.nsteps(4000, quick=1600)
    sc = _linear_scenario(ctx, "dual SMD, y = q1 - 2 q2 (NMP)", sys, sys, SMD_INPUT,
                          SMD_SIGMA_U, SMD_SIGMA_Y, SMD_SIGMA_X0, n, (0, 1, 2, 3), _SMD_NAMES)
    ase = AdaptiveStateEstimator(sc.model, **SMD_ASE)
    return _outcome(sc, ase, f"Unknown force {SMD_INPUT[0]} sin({SMD_INPUT[1]} t) N on m1, "
                             f"dt = {SMD_DT} s; no state is measured directly, RMSE over all.")


@experiment("ase-model-error", chapter="VIII",
            title="ASE vs KF/UKF, dual SMD with a wrong stiffness in the model",
            source="reconstructed (the dissertation's claim: the ASE tolerates model error)",
            checks=_ase_checks(0.12, 0.15, 0.08, 0.1, 0.45, 0.5, "0.038 full, 0.055 quick"))
def ase_model_error(ctx: Context) -> Outcome:
    truth = dual_smd("mp")
    wrong = dual_smd("mp", stiffness=(SMD_MODEL_K1 * SMD_STIFFNESS[0], SMD_STIFFNESS[1]))
    n = ctx.nsteps(4000, quick=1600)
    sc = _linear_scenario(ctx, f"dual SMD, model k1 x{SMD_MODEL_K1}", truth, wrong, SMD_INPUT,
                          SMD_SIGMA_U, SMD_SIGMA_Y, SMD_SIGMA_X0, n, (1, 2, 3), _SMD_NAMES)
    ase = AdaptiveStateEstimator(sc.model, **SMD_ASE)
    return _outcome(sc, ase, f"Every estimator uses k1 = {SMD_MODEL_K1 * SMD_STIFFNESS[0]} N/m "
                             f"(true {SMD_STIFFNESS[0]}); otherwise as ase-smd-mp.")


_LINK_UNMEASURED = (0, 1, 2, 3)     # only the tip displacement is measured


@experiment("ase-linkage-linear", chapter="VIII",
            title="ASE vs KF/UKF, linearized planar linkage (NMP tip measurement)",
            source="dissertation ch. VIII Examples 3-4 (titles, Fig. 8.5); numbers reconstructed",
            checks=_ase_checks(0.04, 0.04, 0.07, 0.08, 0.3, 0.35, "0.013 full, 0.014 quick"))
def ase_linkage_linear(ctx: Context) -> Outcome:
    link = PlanarLinkage()
    sys = link.linear_model(LINKAGE_DT)
    n = ctx.nsteps(4000, quick=1600)
    sc = _linear_scenario(ctx, "linearized planar linkage", sys, sys, LINK_INPUT, LINK_SIGMA_U,
                          LINK_SIGMA_Y, LINK_SIGMA_X0, n, _LINK_UNMEASURED,
                          list(link.state_names))
    ase = AdaptiveStateEstimator(sc.model, **LINK_ASE)
    return _outcome(sc, ase, f"Unknown base torque {LINK_INPUT[0]} sin({LINK_INPUT[1]} t) N m, "
                             f"dt = {LINKAGE_DT} s; only the tip displacement is measured.")


@experiment("ase-linkage-nonlinear", chapter="VIII",
            title="ASE vs EKF/UKF, nonlinear planar linkage",
            source="dissertation ch. VIII Example 5 (title, Figs. 8.10-8.11); numbers reconstructed",
            checks=_ase_checks(0.04, 0.05, 0.08, 0.1, 0.33, 0.4, "0.014 full, 0.019 quick",
                               "EKF"))
def ase_linkage_nonlinear(ctx: Context) -> Outcome:
    link = PlanarLinkage()
    n = ctx.nsteps(4000, quick=1600)
    sc = _nonlinear_scenario(ctx, "nonlinear planar linkage", link, LINKAGE_DT, LINK_INPUT,
                             LINK_SIGMA_U, LINK_SIGMA_Y,
                             LINK_SIGMA_X0 * ctx.rng.standard_normal(4), np.zeros(4),
                             LINK_SIGMA_X0 ** 2, (LINK_SUBSTEPS_TRUE, LINK_SUBSTEPS_MODEL), n,
                             _LINK_UNMEASURED)
    ase = AdaptiveStateEstimator(sc.model, **LINK_ASE)
    return _outcome(sc, ase, f"Unknown base torque {LINK_INPUT[0]} sin({LINK_INPUT[1]} t) "
                             f"N m; G_f from the linearization at rest; dt = {LINKAGE_DT} s.")


def _phase_portrait(sc: Scenario, est: dict):
    """x2 against x1: truth, ASE and UKF over the last 50% (Fig. 8.12)."""
    fig, ax = new_figure(1, 1, width=5.0, height_per_row=4.5)
    h = sc.x.shape[0] // 2
    ax.plot(sc.x[h:, 0], sc.x[h:, 1], lw=1.5, alpha=0.5, label="true")
    ax.plot(est["ase"][h:, 0], est["ase"][h:, 1], "--", lw=0.8, label="ASE")
    ax.plot(est["ukf"][h:, 0], est["ukf"][h:, 1], ":", lw=0.8, label="UKF")
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title("Van der Pol: phase portrait (last 50%)")
    return {"phase_portrait": fig}


@experiment("ase-vanderpol", chapter="VIII",
            title="ASE vs EKF/UKF, forced Van der Pol oscillator",
            source="dissertation ch. VIII Examples 6-7 (titles, Figs. 8.12-8.17); numbers reconstructed",
            checks=_ase_checks(0.25, 0.25, 0.15, 0.2, 0.8, 0.8, "0.104 full, 0.102 quick",
                               "EKF"))
def ase_vanderpol(ctx: Context) -> Outcome:
    vdp = VanDerPol()
    n = ctx.nsteps(4000, quick=2000)
    sc = _nonlinear_scenario(ctx, "Van der Pol", vdp, VDP_DT, VDP_INPUT, VDP_SIGMA_U,
                             VDP_SIGMA_Y, np.array(VDP_X0_TRUE), np.array(VDP_X0_GUESS), VDP_P0,
                             (VDP_SUBSTEPS_TRUE, VDP_SUBSTEPS_MODEL), n, (1,))
    ase = AdaptiveStateEstimator(sc.model, **VDP_ASE, x0=np.array(VDP_X0_GUESS))
    return _outcome(sc, ase, f"Unknown force {VDP_INPUT[0]} sin({VDP_INPUT[1]} t), mu = {vdp.mu}, "
                             f"dt = {VDP_DT} s; y = x1, RMSE over x2.", _phase_portrait)
