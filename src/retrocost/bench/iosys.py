"""`retrocost bench`: RCAC inside python-control (`rc.as_iosys`) against `rc.simulate`.

The loop of the contract (plant, `as_iosys` controller, error junction,
`control.interconnect`) simulated by `control.input_output_response`, per
sample and for the 2000-sample run, beside `rc.simulate` of the same loop
(whole-run kernel) and its streaming path. The runs are checked to agree
(max relative difference of u) before their times are reported.
"""

from __future__ import annotations

import time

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
    """Per-sample times (microseconds) of the python-control loop and of `rc.simulate`.

    Returns ``iosys_siso.python_control_us``, ``iosys_siso.simulate_us``,
    ``iosys_siso.simulate_stream_us``, ``iosys_siso.run_2000_s`` (the
    python-control simulation of 2000 samples, seconds) and
    ``iosys_siso.u_max_rel_diff``.
    """
    import control as ct

    from ..core.lti import markov_parameters
    from ..methods.control import RCAC
    from ..simulate import simulate
    from .. import systems
    n = 2000
    reps = 1 if quick else 3
    r = np.ones(n)
    r[n // 3:] = -0.5
    r[2 * n // 3:] = 2.0
    make = lambda: RCAC(4, markov_parameters(systems.mp_siso(), 2), integrator=True)  # noqa: E731
    plant, loop = _loop(make())
    t_pc = []
    for _ in range(reps):
        t0 = time.perf_counter()
        resp = ct.input_output_response(loop, np.arange(n), r)
        t_pc.append(time.perf_counter() - t0)
    t_fast, t_stream = [], []
    ref = simulate(plant, make(), r)                  # warm-up (compiled kernels)
    for _ in range(reps + 2):
        for fast, acc in ((None, t_fast), (False, t_stream)):
            ctl = make()
            t0 = time.perf_counter()
            ref = simulate(plant, ctl, r, fast=fast)
            acc.append(time.perf_counter() - t0)
    u = np.asarray(resp.outputs[1])
    diff = float(np.max(np.abs(u - ref.u[:, 0])) / np.max(np.abs(ref.u)))
    if not diff <= 1e-9:
        raise RuntimeError(f"bench iosys: python-control and rc.simulate disagree ({diff:.3g})")
    return {"iosys_siso.python_control_us": min(t_pc) / n * 1e6,
            "iosys_siso.simulate_us": min(t_fast) / n * 1e6,
            "iosys_siso.simulate_stream_us": min(t_stream) / n * 1e6,
            "iosys_siso.run_2000_s": min(t_pc),
            "iosys_siso.u_max_rel_diff": diff}
