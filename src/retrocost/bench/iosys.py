"""`retrocost bench`: RCAC inside python-control (`rc.as_iosys`) against `rc.simulate`.

The loop of the contract (plant, `as_iosys` controller, error junction,
`control.interconnect`) simulated by `control.input_output_response`, per
sample and for the 2000-sample run, beside `rc.simulate` of the same loop
(whole-run kernel) and its streaming path. The runs are checked to agree
(max relative difference of u) before their times are reported. Found by
`retrocost bench` as a suite module (it defines ``measure(quick)``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["measure"]


def _loop(ctl):
    import control as ct

    from .. import systems
    from ..iosys import as_iosys
    G = systems.mp_siso()
    plant = ct.ss(G.A, G.B, G.C, 0, dt=True, inputs="u", outputs="y")
    K = as_iosys(ctl, inputs="z", outputs="u")
    return plant, ct.interconnect([plant, K, ct.summing_junction(["y", "-r"], "z")],
                                  inputs="r", outputs=["y", "u"])


def measure(quick: bool = False) -> dict:
    """Per-sample CPU times (microseconds) of the python-control loop and of `rc.simulate`.

    Returns ``iosys_siso.python_control_us`` (the `as_iosys` loop simulated by
    `control.input_output_response`), ``iosys_siso.simulate_us`` (the same
    loop by `rc.simulate`, whole-run kernel), ``iosys_siso.simulate_stream_us``
    (its streaming path), ``iosys_siso.run_2000_s`` (CPU seconds of the
    2000-sample python-control simulation) and ``iosys_siso.u_max_rel_diff``
    (the check: max |u_pc - u_rc| / max |u_rc|, at most 1e-9).
    """
    import control as ct

    from .. import systems
    from ..core.lti import markov_parameters
    from ..methods.control import RCAC
    from ..simulate import simulate
    from .run import best_time
    n = 2000
    reps = 1 if quick else 3
    t = np.arange(n)
    r = np.ones(n)
    r[n // 3:] = -0.5
    r[2 * n // 3:] = 2.0
    make = lambda: RCAC(4, markov_parameters(systems.mp_siso(), 2), integrator=True)  # noqa: E731
    plant, loop = _loop(make())
    resp = ct.input_output_response(loop, t, r)
    ref = simulate(plant, make(), r)                  # also warms the compiled kernels
    u = np.asarray(resp.outputs[1])
    diff = float(np.max(np.abs(u - ref.u[:, 0])) / np.max(np.abs(ref.u)))
    if not diff <= 1e-9:
        raise RuntimeError(f"bench iosys: python-control and rc.simulate disagree ({diff:.3g})")
    t_pc = best_time(lambda: ct.input_output_response(loop, t, r), reps)
    t_fast = best_time(lambda ctl: simulate(plant, ctl, r), reps + 2, setup=make)
    t_stream = best_time(lambda ctl: simulate(plant, ctl, r, fast=False), reps + 2, setup=make)
    return {"iosys_siso.python_control_us": t_pc.cpu / n * 1e6,
            "iosys_siso.simulate_us": t_fast.cpu / n * 1e6,
            "iosys_siso.simulate_stream_us": t_stream.cpu / n * 1e6,
            "iosys_siso.run_2000_s": t_pc.cpu,
            "iosys_siso.u_max_rel_diff": diff}
