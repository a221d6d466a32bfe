"""Chapter IX in python-control: an RCAC loop built with `control.interconnect`.

The loop — plant with a control input and a disturbance input, the RCAC
controller converted by `rc.as_iosys`, the error junction z = y - r — is
built and simulated by python-control alone (named signals, `interconnect`,
`input_output_response`) and compared with `rc.simulate` of the same loop.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .. import systems
from .._layout import time_label
from ..core.lti import markov_parameters
from ..iosys import as_iosys
from ..methods.control import RCAC
from ..plotting import log_ylim, new_figure, plot_signals, rms_tail
from ..simulate import simulate
from . import Check, Context, Outcome, experiment
from ._common import steps
from .checks import library

DOCS_PAGE = "python-control.md"

DT = 0.05                  # s, sample time of the loop (reconstructed)
LOAD = 0.5                 # step load disturbance at the plant input from mid-run (units of u)
LEVELS = [1.0, -0.5, 2.0]  # command steps, as rcac-siso-mp


def build_loop(ctl):
    """(loop, plant) built with python-control: inputs r, d; outputs y, u, z."""
    G = systems.mp_siso()
    plant = ct.ss(G.A, np.hstack([G.B, G.B]), G.C, 0, dt=DT, inputs=["u", "d"],
                  outputs="y", name="plant")
    K = as_iosys(ctl, inputs="z", outputs="u", name="rcac")
    error = ct.summing_junction(["y", "-r"], "z", name="error")
    loop = ct.interconnect([plant, K, error], inputs=["r", "d"], outputs=["y", "u", "z"],
                           name="loop")
    return loop, plant


@experiment("rcac-interconnect", chapter="IX",
            title="RCAC in a python-control loop (interconnect, named signals, disturbance)",
            source="reconstructed: the loop of rcac-siso-mp with a step load at the input",
            checks=[Check("u_max_rel_diff", "<=", 1e-9, unit="relative to max |u|",
                          source=library("the contract of rc.as_iosys: python-control's "
                                         "simulation gives rc.simulate's u; measured 7.9e-16")),
                    Check("z_rms_tail_rel", "<=", 1e-12, target_quick=7e-8,
                          unit="tail RMS of z / command", source=library(
                              "the load is rejected exactly (integrator); the tail error is "
                              "rounding in the full form (measured 2.2e-16), the quick form "
                              "still settles (2.7e-8)"))])
def rcac_interconnect(ctx: Context) -> Outcome:
    n = ctx.nsteps(2000, quick=600)
    G = systems.mp_siso()
    ctl = RCAC(4, markov_parameters(G, 2), integrator=True)
    loop, _ = build_loop(ctl)
    t = np.arange(n) * DT
    r = steps(n, LEVELS)[:, 0]
    d = np.where(np.arange(n) >= n // 2, LOAD, 0.0)
    resp = ct.input_output_response(loop, t, [r, d])
    y_io, u_io, z_io = (np.asarray(resp.outputs[i]) for i in range(3))
    ref = simulate(ct.ss(G.A, G.B, G.C, 0, dt=DT), ctl, r, w=d, Bw=G.B)
    u_ref, y_ref = ref.u[:, 0], ref.y[:, 0]
    du = np.abs(u_io - u_ref)
    metrics = {
        "u_max_rel_diff": float(du.max() / np.abs(u_ref).max()),
        "y_max_rel_diff": float(np.abs(y_io - y_ref).max() / np.abs(y_ref).max()),
        "z_rms_tail": rms_tail(z_io),
        "z_rms_tail_rel": rms_tail(z_io) / abs(LEVELS[-1]),
        "u_max": float(np.abs(u_io).max()),
        "nsteps": float(n),
    }
    fig = _figure(t, r, d, y_io, y_ref, u_io, u_ref, du)
    notes = (f"{loop.name}: {len(loop.syslist)} systems, inputs {loop.input_labels}, outputs "
             f"{loop.output_labels}, dt = {DT} s; the controller {ctl!r} as "
             "rc.as_iosys(ctl, inputs='z', outputs='u'); simulated by "
             "ct.input_output_response and by rc.simulate.")
    return Outcome(metrics, {"interconnect_vs_simulate": fig}, notes=notes)


def _figure(t, r, d, y_io, y_ref, u_io, u_ref, du):
    fig, axes = new_figure(4, 1, height_per_row=1.8)
    plot_signals(axes[0], t, r, label="r", style="k:", lw=1.0)
    plot_signals(axes[0], t, y_io, label="y (python-control)", lw=1.0)
    plot_signals(axes[0], t, y_ref, label="y (rc.simulate)", style="--", lw=1.0,
                 ylabel="(a) y, r")
    plot_signals(axes[1], t, u_io, label="u (python-control)", lw=1.0)
    plot_signals(axes[1], t, u_ref, label="u (rc.simulate)", style="--", lw=1.0,
                 ylabel="(b) u")
    plot_signals(axes[2], t, d, label="d", ylabel="(c) load d", lw=0.8)
    axes[3].semilogy(t, np.maximum(du, 1e-18), lw=0.8)
    axes[3].set_ylabel("(d) |u_pc - u_rc|")
    log_ylim(axes[3], du)
    axes[3].grid(True, alpha=0.3)
    axes[3].set_xlabel(time_label(t))
    axes[0].set_title("RCAC loop built and simulated by python-control vs rc.simulate")
    return fig
