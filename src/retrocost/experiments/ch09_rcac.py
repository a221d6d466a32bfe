"""Chapter IX: RCAC, one-step form (command following) and two-step form (caption cases).

The one-step cases use the standard plants of the public laboratory code; the
two-step cases take H~ and eta0 from the captions of Figs. 9.3-9.7 and
reconstruct the plants and disturbances (docs/ch09-rcac.md).

Each case is also run without a model (``<name>-idgf``): the same plant,
command or disturbance and controller settings, with the target filter (or
the two-step H~) identified online by `OnlineTargetFilter` from u and z.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .. import systems
from .._layout import time_label
from ..core.lti import markov_parameters
from ..core.online_target_filter import OnlineTargetFilter
from ..methods.control import RCAC, TwoStepRCAC
from ..plotting import new_figure
from ..simulate import simulate
from . import Check, Context, Outcome, experiment
from ._common import ZeroController, control_figure, control_metrics, steps

# Two-step caption settings (seed, list of figures, Figs. 9.3-9.7).
ETA0_NMP = 75.0           # Figs. 9.4, 9.5, 9.6: eta0 = 75
HTILDE_NMP_ALT = -1.3420  # Fig. 9.5: H~ = -1.3420
DIST_AMPLITUDE = 0.05     # reconstructed: eta(k) = eta0 z'z scales with |z|^2
DIST_FREQ = 2.5           # rad/sample, reconstructed

# The identified filter of every -idgf case (reconstructed: criterion of this library):
# ARX order 6 covers each plant (order <= 4 per output) plus one or two disturbance
# sinusoids; a +-0.1 dither for 200 samples, then 50 quiet samples, then G_f.
IDGF_ORDER = 6
IDGF_DITHER = 0.1
IDGF_PROBE = 200

_CRITERION = "reconstructed: criterion of this library"


@dataclass(frozen=True)
class Case:
    """One chapter IX case: plant, signals and the controller for a given G_f.

    `controller(Nf)` builds the controller with the target filter (one-step)
    or H~ (two-step) `Nf`; `known(G)` is the model-based choice; `nf` the
    number of taps (one-step) or blocks (two-step) an identified filter gives.
    """

    name: str
    plant: Callable
    controller: Callable
    known: Callable
    nf: int
    title: str
    levels: list | None = None        # command steps (command following)
    channels: int = 0                 # disturbance channels (disturbance rejection)
    sign: str = "markov"              # how the identified H~ takes its sign

    @property
    def two_step(self) -> bool:
        return self.levels is None


CASES = {c.name: c for c in [
    Case("rcac-siso-mp", systems.mp_siso,
         lambda Nf: RCAC(4, Nf, integrator=True, Rtheta=1.0),
         lambda G: markov_parameters(G, 2), 2,
         "RCAC, SISO MP (relative degree 2), G_f = H2 q^-2", levels=[1.0, -0.5, 2.0]),
    Case("rcac-siso-nmp", systems.nmp_siso, lambda Nf: RCAC(4, Nf, Rtheta=100.0),
         lambda G: [1.0, -1.2], 8,
         "RCAC, SISO NMP (zero at 1.2), G_f = q^-1 - 1.2 q^-2", levels=[1.0, -0.5, 2.0]),
    Case("rcac-mimo", systems.mimo_2x2,
         lambda Nf: RCAC(2, Nf, integrator=True, Ru=0.01, lam=0.999),
         lambda G: markov_parameters(G, 1), 1,
         "RCAC, 2x2, G_f = H1 q^-1, Ru = 0.01, lam = 0.999",
         levels=[[1.0, -0.5], [-1.0, 1.0], [0.5, 0.5]]),
    Case("rcac2-mp", systems.mp_siso_rd1,
         lambda H: TwoStepRCAC(4, H, eta0=0.0, Rtheta=1e-2),
         lambda G: markov_parameters(G, 1), 1,
         "two-step RCAC, SISO MP, H~ = H1, eta0 = 0", channels=1),
    Case("rcac2-nmp-eta75", systems.nmp_siso,
         lambda H: TwoStepRCAC(4, H, eta0=ETA0_NMP, Rtheta=1e-2),
         lambda G: markov_parameters(G, 1), 1,
         "two-step RCAC, SISO NMP, H~ = H1 = 1, eta0 = 75", channels=1),
    Case("rcac2-nmp-h1342", systems.nmp_siso,
         lambda H: TwoStepRCAC(4, H, eta0=ETA0_NMP, Rtheta=1e-2),
         lambda G: HTILDE_NMP_ALT, 1,
         "two-step RCAC, SISO NMP, H~ = -1.3420, eta0 = 75", channels=1, sign="dc"),
    Case("rcac2-mimo-2x2", systems.dist_2x2_nmp,
         lambda H: TwoStepRCAC(8, H, delays=[3, 2, 1], stack="performance", eta0=ETA0_NMP,
                               Rtheta=1e-2),
         lambda G: list(markov_parameters(G, 3)[::-1]), 3,
         "two-step RCAC, 2x2 NMP, H~ = [H3; H2; H1], eta0 = 75", channels=2),
    Case("rcac2-mimo-1x2", systems.dist_1x2_nmp,
         lambda H: TwoStepRCAC(4, H, delays=[2, 1], stack="performance", eta0=0.0,
                               Rtheta=1e-2),
         lambda G: list(markov_parameters(G, 2)[::-1]), 2,
         "two-step RCAC, 1x2 NMP, H~ = [H2; H1], eta0 = 0", channels=1),
]}


# -- running a case ---------------------------------------------------------------------
def _signals(ctx: Context, case: Case, G):
    """(r, w, Bw) of the case: command steps, or a harmonic disturbance through B."""
    if not case.two_step:
        return steps(ctx.nsteps(3000, quick=1200), case.levels, G.noutputs), None, None
    n = ctx.nsteps(6000, quick=2500)
    k = np.arange(n)
    w = DIST_AMPLITUDE * np.column_stack(
        [np.sin(DIST_FREQ * k), np.cos(0.7 * DIST_FREQ * k)][:case.channels])
    return np.zeros((n, G.noutputs)), w, G.B[:, :case.channels]


def _run(ctx: Context, case: Case, ctl):
    """Simulate the case with `ctl`; (result, metrics, signals, open loop or None)."""
    G = case.plant()
    r, w, Bw = _signals(ctx, case, G)
    res = simulate(G, ctl, r, w=w, Bw=Bw)
    if not case.two_step:
        return res, control_metrics(res, r_size=float(np.abs(r[-1]).max())), w, None
    ol = simulate(G, ZeroController(G.ninputs), r, w=w, Bw=Bw)
    return res, control_metrics(res, open_loop=ol), w, ol


def _figures(case: Case, res, w, ol, title: str) -> dict:
    return {"z_u_theta": control_figure(res, title=title, w=w, open_loop=ol),
            "z_log": control_figure(res, title=title + " (|z|, log scale)", w=w, logz=True)}


def _known_checks(case: Case) -> list:
    if case.two_step:
        return [Check("z_reduction", "<", 0.05, source=_CRITERION,
                      unit="tail RMS of z / open loop")]
    return [Check("z_rms_tail_rel", "<", 0.02, source=_CRITERION,
                  unit="tail RMS of z / command")]


def _known(ctx: Context, case: Case) -> Outcome:
    ctl = case.controller(case.known(case.plant()))
    res, metrics, w, ol = _run(ctx, case, ctl)
    notes = (f"{ctl!r}; " + (f"command steps {case.levels}." if not case.two_step else
                              f"disturbance {DIST_AMPLITUDE} x harmonic at {DIST_FREQ} "
                              "rad/sample through the input matrix."))
    return Outcome(metrics, _figures(case, res, w, ol, case.title), notes=notes,
                   checks=_known_checks(case))


def identified_filter(case: Case, G) -> OnlineTargetFilter:
    """The `OnlineTargetFilter` of the case's -idgf form (sizes from the plant only)."""
    return OnlineTargetFilter(case.nf, G.noutputs, G.ninputs, order=IDGF_ORDER,
                              dither=IDGF_DITHER, probe_steps=IDGF_PROBE, sign=case.sign)


def _idgf(ctx: Context, case: Case) -> Outcome:
    G = case.plant()
    ctl = case.controller(identified_filter(case, G))
    res, metrics, w, ol = _run(ctx, case, ctl)
    known_res, known_metrics, _, _ = _run(ctx, case, case.controller(case.known(G)))
    ident = ctl.identifier if case.two_step else ctl.target_filter
    ntaps = int(ctl._delays.max()) if case.two_step else case.nf
    H_true = markov_parameters(G, ntaps)
    H_id = ident.markov_parameters(ntaps)
    metrics["gf_markov_rel_error"] = float(np.linalg.norm(H_id - H_true)
                                           / np.linalg.norm(H_true))
    metrics["startup_steps"] = float(ident.switched_at)
    for key in ("z_rms_tail", "u_max"):
        metrics[f"{key}_known"] = known_metrics[key]
    title = case.title.split(",")[0] + ", G_f identified online (no model)"
    figs = _figures(case, res, w, ol, title)
    figs["known_vs_identified"] = _comparison_figure(res, known_res, H_true, H_id, case)
    checks = [Check("z_rms_tail", "<", 0.05, source=_CRITERION, unit="RMS of z"),
              Check("gf_markov_rel_error", "<", 0.01, source=_CRITERION,
                    unit="relative Frobenius error")] + _known_checks(case)
    notes = (f"{ctl!r} with {ident!r}: no model; the start-up ({ident.switched_at} samples: "
             f"a +-{IDGF_DITHER} dither for {IDGF_PROBE}, then quiet samples with the "
             "controller held) is part of the run and of u_max.")
    return Outcome(metrics, figs, notes=notes, checks=checks)


def _comparison_figure(res, known_res, H_true, H_id, case: Case):
    """|z| with the identified and the known filter (log), and the Markov parameters."""
    fig, (ax_z, ax_h) = new_figure(2, 1, height_per_row=2.4, sharex=False)
    t = res.time
    ax_z.semilogy(t, np.linalg.norm(known_res.z, axis=1) + 1e-300, lw=0.8,
                  label="known model")
    ax_z.semilogy(t, np.linalg.norm(res.z, axis=1) + 1e-300, lw=0.8, alpha=0.8,
                  label="identified online")
    ax_z.set_ylabel("|z|")
    ax_z.set_xlabel(time_label(t))
    ax_z.legend(fontsize="small")
    ax_z.grid(True, alpha=0.3)
    idx = np.arange(1, H_true.shape[0] + 1)
    for j, (a, b) in enumerate(np.ndindex(H_true.shape[1:])):
        sub = f"[{a + 1},{b + 1}]" if H_true.shape[1:] != (1, 1) else ""
        ax_h.plot(idx, H_true[:, a, b], "o", mfc="none", ms=8, color=f"C{j}",
                  label=f"true H{sub}")
        ax_h.plot(idx, H_id[:, a, b], "x", ms=7, color=f"C{j}", label=f"identified H{sub}")
    ax_h.set_xlabel("Markov parameter index i")
    ax_h.set_ylabel("H_i")
    ax_h.set_xticks(idx)
    ax_h.legend(fontsize="x-small", ncol=2)
    ax_h.grid(True, alpha=0.3)
    ax_z.set_title(f"{case.name}: known vs identified target filter")
    return fig


_LAB = "plant of the public laboratory code (ALGORITHMS.md)"
#: name -> (report title, source) of the model-based experiments
_REGISTERED = {
    "rcac-siso-mp": ("one-step RCAC, SISO minimum phase, steps", _LAB),
    "rcac-siso-nmp": ("one-step RCAC, SISO NMP, zero carried in G_f", _LAB),
    "rcac-mimo": ("one-step RCAC, 2x2, control weighting and forgetting", _LAB),
    "rcac2-mp": ("two-step RCAC, SISO MP, H~ = H1, eta0 = 0",
                 "caption of Fig. 9.3; plant reconstructed"),
    "rcac2-nmp-eta75": ("two-step RCAC, SISO NMP, H~ = H1 = 1, eta0 = 75",
                        "caption of Fig. 9.4; plant of the public laboratory code"),
    "rcac2-nmp-h1342": ("two-step RCAC, SISO NMP, H~ = -1.3420, eta0 = 75",
                        "caption of Fig. 9.5; plant of the public laboratory code"),
    "rcac2-mimo-2x2": ("two-step RCAC, 2x2 NMP, H~ = [H3; H2; H1], eta0 = 75",
                       "caption of Fig. 9.6; plant reconstructed"),
    "rcac2-mimo-1x2": ("two-step RCAC, 1x2 NMP, H~ = [H2; H1], eta0 = 0",
                       "caption of Fig. 9.7; plant reconstructed"),
}


def _register(case: Case) -> None:
    title, source = _REGISTERED[case.name]
    experiment(case.name, chapter="IX", title=title, source=source)(
        lambda ctx, case=case: _known(ctx, case))


def _register_idgf(case: Case) -> None:
    title = _REGISTERED[case.name][0]
    experiment(case.name + "-idgf", chapter="IX",
               title=f"{title}; no model: G_f identified online",
               source=f"reconstructed: {case.name} without a model")(
        lambda ctx, case=case: _idgf(ctx, case))


for _case in CASES.values():
    _register(_case)
for _case in CASES.values():
    _register_idgf(_case)
