"""`retrocost bench --soak`: numerical hygiene of P over 10^7 steps (not in CI).

With lam < 1 and no excitation, constant forgetting divides P by lam every
step: P = P(0) lam^-k overflows near k = ln(realmax / max P(0)_ii) / -ln(lam)
(70 626 steps for lam = 0.99), after which the loop turns to NaN. The bounded
scheme (``forgetting="bounded"``) must keep P exactly symmetric, positive
definite, finite and within its trace bound for the whole run. Each case runs
through `simulate` (whole-run kernel) in chunks, checking P after each chunk.
"""

from __future__ import annotations

import time

import numpy as np

from .. import systems
from ..core.lti import markov_parameters
from ..errors import DivergenceError
from ..methods.control import RCAC
from ..simulate import simulate

__all__ = ["run_soak", "print_soak", "SOAK_STEPS", "predicted_overflow_step"]

SOAK_STEPS = 10_000_000
LAM = 0.99
TRACE_MAX = 1e3


def predicted_overflow_step(P0_diag_max: float, lam: float) -> float:
    """k at which P(0) lam^-k passes the largest double (constant forgetting, no data)."""
    return float(np.log(np.finfo(float).max / P0_diag_max) / -np.log(lam))


def _cases():
    G1, G2 = systems.mp_siso(), systems.mimo_2x2()
    siso = dict(plant=G1, make=lambda **kw: RCAC(4, markov_parameters(G1, 2), integrator=True,
                                                 lam=LAM, **kw), p=1)
    mimo = dict(plant=G2, make=lambda **kw: RCAC(2, markov_parameters(G2, 1), integrator=True,
                                                 Ru=0.01, lam=LAM, **kw), p=2)
    return {
        # at rest from the start: z = 0 exactly, no excitation at all
        "siso_nc4.rest": dict(siso, step_len=0),
        # a step command for 1000 samples, then rest: excitation dies out
        "siso_nc4.transient": dict(siso, step_len=1000),
        "mimo2x2_nc2.transient": dict(mimo, step_len=1000),
    }


def _check_P(P, trace_max):
    finite = bool(np.all(np.isfinite(P)))
    sym = bool(np.array_equal(P, P.T))
    eig = np.linalg.eigvalsh(P) if finite else np.array([np.nan])
    return dict(finite=finite, symmetric=sym, min_eig=float(eig.min()),
                max_eig=float(eig.max()), trace=float(np.trace(P)) if finite else np.nan,
                within_bound=bool(finite and np.trace(P) <= trace_max * (1 + 1e-12)))


def _bounded_run(case, nsteps, chunk):
    ctl = case["make"](forgetting="bounded", trace_max=TRACE_MAX)
    p = case["p"]
    ok = True
    worst_min_eig = np.inf
    done = 0
    t0 = time.perf_counter()
    first = True
    while done < nsteps:
        n = min(chunk, nsteps - done)
        r = np.zeros((n, p))
        if first and case["step_len"]:
            r[: case["step_len"]] = 1.0
        simulate(case["plant"], ctl, r, reset=first)
        first = False
        done += n
        c = _check_P(ctl.P, TRACE_MAX)
        worst_min_eig = min(worst_min_eig, c["min_eig"])
        if not (c["finite"] and c["symmetric"] and c["min_eig"] > 0 and c["within_bound"]):
            ok = False
            break
    seconds = time.perf_counter() - t0
    c = _check_P(ctl.P, TRACE_MAX)
    return dict(steps=done, ok=ok and c["min_eig"] > 0, seconds=seconds,
                us_per_step=seconds / max(done, 1) * 1e6, min_eig_worst=worst_min_eig,
                final_min_eig=c["min_eig"], final_max_eig=c["max_eig"], final_trace=c["trace"],
                symmetric=c["symmetric"], finite=c["finite"], lam_k=ctl.lam_k,
                theta_finite=bool(np.all(np.isfinite(ctl.theta))))


def _constant_run(case, limit):
    """Constant forgetting, same loop: the step at which the run stops (P overflow)."""
    ctl = case["make"]()
    r = np.zeros((limit, case["p"]))
    if case["step_len"]:
        r[: case["step_len"]] = 1.0
    try:
        simulate(case["plant"], ctl, r)
        stopped = None
    except (ValueError, DivergenceError):    # the engine stops at P > DIVERGENCE_BOUND
        stopped = ctl.k
    return stopped, predicted_overflow_step(float(np.max(np.diag(ctl._P0))), LAM)


def run_soak(nsteps: int | None = None, quick: bool = False) -> dict:
    """Run every soak case; return a flat dict (``soak.ok`` is the verdict)."""
    nsteps = int(nsteps or (200_000 if quick else SOAK_STEPS))
    chunk = min(100_000, nsteps)
    out = {"soak.steps": nsteps, "soak.lam": LAM, "soak.trace_max": TRACE_MAX}
    ok = True
    for name, case in _cases().items():
        res = _bounded_run(case, nsteps, chunk)
        ok &= res["ok"]
        out.update({f"soak.{name}.bounded.{k}": v for k, v in res.items()})
        stopped, predicted = _constant_run(case, 150_000)
        out[f"soak.{name}.constant.stopped_at"] = -1 if stopped is None else stopped
        out[f"soak.{name}.constant.predicted_overflow"] = predicted
    out["soak.ok"] = bool(ok)
    return out


def print_soak(res: dict) -> None:
    print(f"retrocost bench --soak: {res['soak.steps']:,} steps per case, lam = {res['soak.lam']}, "
          f"bounded forgetting with trace_max = {res['soak.trace_max']:g}")
    names = sorted({k.split(".")[1] + "." + k.split(".")[2] for k in res
                    if k.count(".") >= 4})
    for name in names:
        b = f"soak.{name}.bounded."
        print(f"  {name:24s} bounded: {'OK' if res[b + 'ok'] else 'FAILED'} after "
              f"{res[b + 'steps']:,} steps ({res[b + 'us_per_step']:.2f} us/step); P symmetric "
              f"{res[b + 'symmetric']}, finite {res[b + 'finite']}, eig in "
              f"[{res[b + 'final_min_eig']:.3g}, {res[b + 'final_max_eig']:.3g}], "
              f"worst min eig {res[b + 'min_eig_worst']:.3g}, trace {res[b + 'final_trace']:.4g}")
        c = f"soak.{name}.constant."
        stop = res[c + "stopped_at"]
        print(f"  {'':24s} constant: " + (f"stopped (non-finite) at step {stop:,}"
                                          if stop >= 0 else "ran 150,000 steps")
              + f"; P overflow predicted near step {res[c + 'predicted_overflow']:,.0f}")
    print("soak: " + ("all cases OK" if res["soak.ok"] else "FAILED"))
