"""Chapter IX: RCAC, one-step form (command following) and two-step form (caption cases).

The one-step cases use the standard plants of the public laboratory code; the
two-step cases take H~ and eta0 from the captions of Figs. 9.3-9.7 and
reconstruct the plants and disturbances (docs/ch09-rcac.md).
"""

from __future__ import annotations

import numpy as np

from .. import systems
from ..core.lti import markov_parameters
from ..methods.control import RCAC, TwoStepRCAC
from ..simulate import simulate
from . import Check, Context, Outcome, experiment
from .checks import library

DOCS_PAGE = "ch09-rcac.md"
from ._common import ZeroController, control_figure, control_metrics, steps

# Two-step caption settings (dissertation, list of figures, Figs. 9.3-9.7).
ETA0_NMP = 75.0           # Figs. 9.4, 9.5, 9.6: eta0 = 75
HTILDE_NMP_ALT = -1.3420  # Fig. 9.5: H~ = -1.3420
DIST_AMPLITUDE = 0.05     # reconstructed: eta(k) = eta0 z'z scales with |z|^2
DIST_FREQ = 2.5           # rad/sample, reconstructed


def _command_case(ctx: Context, name: str, plant, ctl, levels, title: str) -> Outcome:
    n = ctx.nsteps(3000, quick=1200)
    lz = plant.noutputs
    r = steps(n, levels, lz)
    res = simulate(plant, ctl, r)
    r_size = float(np.abs(r[-1]).max())
    metrics = control_metrics(res, r_size=r_size)
    fig = control_figure(res, title=title)
    fig_log = control_figure(res, title=title + " (|z|, log scale)", logz=True)
    return Outcome(metrics, {"z_u_theta": fig, "z_log": fig_log},
                   notes=f"{ctl!r}; command steps {levels}.")


@experiment("rcac-siso-mp", chapter="IX", title="one-step RCAC, SISO minimum phase, steps",
            source="plant of the public laboratory code",
            checks=[Check("z_rms_tail_rel", "<=", 1e-12, source=library(
                "exact command following: the tail error is rounding (measured 2e-16)"))])
def rcac_siso_mp(ctx: Context) -> Outcome:
    G = systems.mp_siso()
    ctl = RCAC(4, markov_parameters(G, 2), integrator=True, Rtheta=1.0)
    return _command_case(ctx, "rcac-siso-mp", G, ctl, [1.0, -0.5, 2.0],
                         "RCAC, SISO MP (relative degree 2), G_f = H2 q^-2")


@experiment("rcac-siso-nmp", chapter="IX", title="one-step RCAC, SISO NMP, zero carried in G_f",
            source="plant of the public laboratory code",
            checks=[Check("z_rms_tail_rel", "<=", 3e-3, target_quick=2.5e-3, source=library(
                "tail RMS of z over the command; measured 1.1e-3 full, 8.2e-4 quick"))])
def rcac_siso_nmp(ctx: Context) -> Outcome:
    G = systems.nmp_siso()
    ctl = RCAC(4, [1.0, -1.2], Rtheta=100.0)
    return _command_case(ctx, "rcac-siso-nmp", G, ctl, [1.0, -0.5, 2.0],
                         "RCAC, SISO NMP (zero at 1.2), G_f = q^-1 - 1.2 q^-2")


@experiment("rcac-mimo", chapter="IX", title="one-step RCAC, 2x2, control weighting and forgetting",
            source="plant of the public laboratory code",
            checks=[Check("z_rms_tail_rel", "<=", 2.5e-3, target_quick=1e-3, source=library(
                "Ru > 0 leaves a small offset; measured 9.4e-4 full, 3.0e-4 quick"))])
def rcac_mimo(ctx: Context) -> Outcome:
    G = systems.mimo_2x2()
    ctl = RCAC(2, markov_parameters(G, 1), integrator=True, Ru=0.01, lam=0.999)
    return _command_case(ctx, "rcac-mimo", G, ctl, [[1.0, -0.5], [-1.0, 1.0], [0.5, 0.5]],
                         "RCAC, 2x2, G_f = H1 q^-1, Ru = 0.01, lam = 0.999")


def _disturbance_case(ctx: Context, plant, ctl, title: str, channels: int = 1) -> Outcome:
    n = ctx.nsteps(6000, quick=2500)
    k = np.arange(n)
    w = DIST_AMPLITUDE * np.column_stack(
        [np.sin(DIST_FREQ * k), np.cos(0.7 * DIST_FREQ * k)][:channels])
    Bw = plant.B[:, :channels]
    r = np.zeros((n, plant.noutputs))
    res = simulate(plant, ctl, r, w=w, Bw=Bw)
    ol = simulate(plant, ZeroController(plant.ninputs), r, w=w, Bw=Bw)
    metrics = control_metrics(res, open_loop=ol)
    figs = {"z_u_theta": control_figure(res, title=title, w=w, open_loop=ol),
            "z_log": control_figure(res, title=title + " (|z|, log scale)", w=w, logz=True)}
    return Outcome(metrics, figs, notes=f"{ctl!r}; disturbance {DIST_AMPLITUDE} x harmonic at "
                                        f"{DIST_FREQ} rad/sample through the input matrix.")


@experiment("rcac2-mp", chapter="IX", title="two-step RCAC, SISO MP, H~ = H1, eta0 = 0",
            source="caption of Fig. 9.3; plant reconstructed",
            checks=[Check("z_reduction", "<=", 4e-4, target_quick=1.2e-3, source=library(
                "tail RMS of z over the open loop's; measured 1.2e-4 full, 4.2e-4 quick"))])
def rcac2_mp(ctx: Context) -> Outcome:
    G = systems.mp_siso_rd1()
    H1 = markov_parameters(G, 1)
    ctl = TwoStepRCAC(4, H1, eta0=0.0, Rtheta=1e-2)
    return _disturbance_case(ctx, G, ctl, "two-step RCAC, SISO MP, H~ = H1, eta0 = 0")


@experiment("rcac2-nmp-eta75", chapter="IX", title="two-step RCAC, SISO NMP, H~ = H1 = 1, eta0 = 75",
            source="caption of Fig. 9.4; plant of the public laboratory code",
            checks=[Check("z_reduction", "<=", 1.2e-5, target_quick=7e-5, source=library(
                "tail RMS of z over the open loop's; measured 3.9e-6 full, 2.4e-5 quick"))])
def rcac2_nmp_eta75(ctx: Context) -> Outcome:
    G = systems.nmp_siso()
    ctl = TwoStepRCAC(4, markov_parameters(G, 1), eta0=ETA0_NMP, Rtheta=1e-2)
    return _disturbance_case(ctx, G, ctl, "two-step RCAC, SISO NMP, H~ = H1 = 1, eta0 = 75")


@experiment("rcac2-nmp-h1342", chapter="IX", title="two-step RCAC, SISO NMP, H~ = -1.3420, eta0 = 75",
            source="caption of Fig. 9.5; plant of the public laboratory code",
            checks=[Check("z_reduction", "<=", 3e-9, target_quick=1.5e-5, source=library(
                "tail RMS of z over the open loop's; measured 8.9e-10 full, 5.1e-6 quick"))])
def rcac2_nmp_h1342(ctx: Context) -> Outcome:
    G = systems.nmp_siso()
    ctl = TwoStepRCAC(4, HTILDE_NMP_ALT, eta0=ETA0_NMP, Rtheta=1e-2)
    return _disturbance_case(ctx, G, ctl, "two-step RCAC, SISO NMP, H~ = -1.3420, eta0 = 75")


@experiment("rcac2-mimo-2x2", chapter="IX", title="two-step RCAC, 2x2 NMP, H~ = [H3; H2; H1], eta0 = 75",
            source="caption of Fig. 9.6; plant reconstructed",
            checks=[Check("z_reduction", "<=", 2e-4, target_quick=6e-4, source=library(
                "tail RMS of z over the open loop's; measured 6.6e-5 full, 2.1e-4 quick"))])
def rcac2_mimo_2x2(ctx: Context) -> Outcome:
    G = systems.dist_2x2_nmp()
    H = markov_parameters(G, 3)
    ctl = TwoStepRCAC(8, [H[2], H[1], H[0]], delays=[3, 2, 1], stack="performance",
                      eta0=ETA0_NMP, Rtheta=1e-2)
    return _disturbance_case(ctx, G, ctl, "two-step RCAC, 2x2 NMP, H~ = [H3; H2; H1], eta0 = 75",
                             channels=2)


@experiment("rcac2-mimo-1x2", chapter="IX", title="two-step RCAC, 1x2 NMP, H~ = [H2; H1], eta0 = 0",
            source="caption of Fig. 9.7; plant reconstructed",
            checks=[Check("z_reduction", "<=", 5e-6, target_quick=2.7e-5, source=library(
                "tail RMS of z over the open loop's; measured 1.7e-6 full, 9.0e-6 quick"))])
def rcac2_mimo_1x2(ctx: Context) -> Outcome:
    G = systems.dist_1x2_nmp()
    H = markov_parameters(G, 2)
    ctl = TwoStepRCAC(4, [H[1], H[0]], delays=[2, 1], stack="performance", eta0=0.0,
                      Rtheta=1e-2)
    return _disturbance_case(ctx, G, ctl, "two-step RCAC, 1x2 NMP, H~ = [H2; H1], eta0 = 0")
