"""The benchmark cases, shared by `retrocost bench` and the asv suite (benchmarks/).

Each case is a fixed plant and controller (no random systems), with its plain
per-step NumPy baseline (`bench/reference.py`) and its minimal compiled loop
(`bench/limit.py`):

- SISO: `systems.mp_siso()` (relative degree 2) with
  ``RCAC(nc, H1..H2, integrator=True)``, nc = 2, 4, 8, 16, 32
  (ltheta = 2 nc + 1 = 5 ... 65; one RLS row per step);
- MIMO: `mimo_chain(n)`, n = 1, 2, 4 (n = 2 is `systems.mimo_2x2()`), with
  ``RCAC(4, H1, integrator=True, Ru=0.01, lam=0.999)``
  (ltheta = n (8 n + n) = 9, 36, 144; 2 n RLS rows per step).

The corrected-model (input reconstruction) estimator cases use a SISO and a
2x2 model. Before anything is timed, `check_*` confirm that the paths being
timed give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .. import systems
from ..batch import run_batch, simulate_batch
from ..core.lti import markov_parameters
from ..methods.control import RCAC
from ..methods.corrected_model import CorrectedModel
from ..simulate import simulate
from . import limit
from .reference import ReferenceRCAC

__all__ = ["ControlCase", "EstimatorCase", "CONTROL_CASES", "ESTIMATOR_CASES", "square_wave",
           "mimo_chain", "plant_loop", "check_control_case", "check_estimator_case",
           "limit_stream", "limit_whole_run"]

SQUARE_PERIOD = 1000     # samples; keeps the loop excited (see square_wave)


def square_wave(nsteps: int, amplitude) -> np.ndarray:
    """r(k) = +-amplitude, period 1000 samples, shape (nsteps, len(amplitude)).

    A persistently switching command keeps the loop excited, so forgetting
    (lam < 1) does not wind P up during a long timing run.
    """
    amp = np.atleast_1d(np.asarray(amplitude, dtype=float))
    sign = np.where((np.arange(nsteps) // (SQUARE_PERIOD // 2)) % 2 == 0, 1.0, -1.0)
    return sign[:, None] * amp[None, :]


def mimo_chain(n: int):
    """n x n plant A = 0.25 I + (ones on the superdiagonal), B = I, C = diag(1, 3, 1, 3, ...).

    Stable (all poles at 0.25), relative degree 1, H1 = C invertible; n = 2 is
    `systems.mimo_2x2()`. A bench plant of any size with coupled channels.
    """
    import control as ct
    A = 0.25 * np.eye(n) + np.eye(n, k=1)
    C = np.diag([1.0 if i % 2 == 0 else 3.0 for i in range(n)])
    return ct.ss(A, np.eye(n), C, np.zeros((n, n)), dt=True)


@dataclass
class ControlCase:
    """A closed loop: plant G, RCAC(nc, Nf, **kw), its NumPy reference and its limit."""

    name: str
    make_plant: object
    nc: int
    n_markov: int
    amplitude: tuple
    kw: dict = field(default_factory=dict)
    family: str = "SISO"

    def plant(self):
        """The plant (made once per case; nothing the bench runs changes it)."""
        if "_plant" not in self.__dict__:
            self.__dict__["_plant"] = self.make_plant()
        return self.__dict__["_plant"]

    def matrices(self):
        """(A, B, C) of the plant as C-contiguous float arrays."""
        G = self.plant()
        return tuple(np.ascontiguousarray(np.asarray(M, dtype=float)) for M in (G.A, G.B, G.C))

    def Nf(self) -> np.ndarray:
        """The target filter H1..H_{n_markov}, shape (nf, lz, lu) (a copy)."""
        if "_Nf" not in self.__dict__:
            self.__dict__["_Nf"] = markov_parameters(self.plant(), self.n_markov)
        return self.__dict__["_Nf"].copy()

    def limit_state(self) -> np.ndarray:
        """The packed initial state of the minimal compiled loop (`bench.limit.pack`)."""
        return limit.pack(self.nc, self.Nf(), **self.kw)

    @property
    def ltheta(self) -> int:
        lz, lu = self.Nf().shape[1:]
        return lu * (self.nc * (lu + lz) + (lz if self.kw.get("integrator") else 0))

    @property
    def rows(self) -> int:
        """RLS rows per step: lz, plus lu when Ru > 0."""
        lz, lu = self.Nf().shape[1:]
        return lz + (lu if self.kw.get("Ru", 0.0) > 0 else 0)

    def controller(self) -> RCAC:
        return RCAC(self.nc, self.Nf(), **self.kw)

    def reference(self) -> ReferenceRCAC:
        return ReferenceRCAC(self.nc, self.Nf(), **self.kw)

    def command(self, nsteps: int) -> np.ndarray:
        return square_wave(nsteps, self.amplitude)


@dataclass
class EstimatorCase:
    """A corrected model (input reconstruction): model G, RCAC subsystem, a record y."""

    name: str
    make_model: object
    nc: int
    kw: dict = field(default_factory=dict)

    def model(self):
        return self.make_model()

    def estimator(self) -> CorrectedModel:
        G = self.model()
        return CorrectedModel(G, RCAC(self.nc, markov_parameters(G, 1), **self.kw))

    def reference(self) -> ReferenceRCAC:
        return ReferenceRCAC(self.nc, markov_parameters(self.model(), 1), **self.kw)

    def record(self, nsteps: int, nruns: int | None = None, seed: int = 0) -> np.ndarray:
        """Measurements of the model driven by a two-tone input (plus noise for nruns)."""
        G = self.model()
        A, B, C = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C))
        k = np.arange(nsteps)
        m = B.shape[1]
        u = np.column_stack([np.sin(0.5 * k + j) + 0.5 * np.sin(1.3 * k) for j in range(m)])
        x = np.zeros(A.shape[0])
        y = np.empty((nsteps, C.shape[0]))
        for i in range(nsteps):
            y[i] = C @ x
            x = A @ x + B @ u[i]
        if nruns is None:
            return y
        noise = 0.01 * np.random.default_rng(seed).standard_normal((nruns,) + y.shape)
        return y[None] + noise


_MIMO = dict(integrator=True, Ru=0.01, lam=0.999)
CONTROL_CASES = {
    **{f"siso_nc{nc}": ControlCase(f"siso_nc{nc}", systems.mp_siso, nc, 2, (1.0,),
                                   dict(integrator=True)) for nc in (2, 4, 8, 16, 32)},
    **{f"mimo{n}x{n}_nc4": ControlCase(f"mimo{n}x{n}_nc4", (lambda n=n: mimo_chain(n)), 4, 1,
                                       tuple((1.0, -0.5) * n)[:n], dict(_MIMO), "MIMO")
       for n in (1, 2, 4)},
}

ESTIMATOR_CASES = {
    "cm_siso_nc4": EstimatorCase("cm_siso_nc4", systems.mp_siso_rd1, 4, dict(Rtheta=1e-2)),
    "cm_mimo2x2_nc2": EstimatorCase("cm_mimo2x2_nc2", systems.mimo_2x2, 2,
                                    dict(Rtheta=1e-2, Ru=0.01, lam=0.999)),
}


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def plant_loop(A, B, C, step, r: np.ndarray) -> np.ndarray:
    """The Python plant loop of the streaming paths; returns u (nsteps, lu).

    x(0) = 0; per sample z = C x - r(k), u = step(z), x <- A x + B u, all in
    NumPy: the same loop around every streaming path the bench times.
    """
    x = np.zeros(A.shape[0])
    U = np.empty((r.shape[0], B.shape[1]))
    for k in range(r.shape[0]):
        U[k] = u = step(C @ x - r[k])
        x = A @ x + B @ u
    return U


def limit_stream(case: ControlCase, r: np.ndarray, step=limit.limit_step) -> np.ndarray:
    """u of the streaming limit ``step(state, z)`` in `plant_loop`."""
    return plant_loop(*case.matrices(), partial(step, case.limit_state()), r)


def limit_whole_run(case: ControlCase, r: np.ndarray, run=limit.limit_run) -> np.ndarray:
    """u of the whole-run limit (plant inside the loop), shape (nsteps, lu)."""
    A, B, C = case.matrices()
    U = np.empty((r.shape[0], B.shape[1]))
    run(case.limit_state(), A, B, C, np.ascontiguousarray(r), np.empty_like(r), U)
    return U


def check_control_case(case: ControlCase, nsteps: int = 300, nruns: int = 3) -> dict:
    """Every timed path against the streaming `RCAC.step`; raises if one differs.

    Relative errors (max |difference| / max(1, max |u|)) of u: the NumPy
    reference (same cost, block update for several rows: rounding amplified
    by the conditioning, allowed 1e-8) and, when numba is present, the
    compiled limit, streaming and whole run (the engine's arithmetic; allowed
    1e-10); `simulate` and `simulate_batch` (the engine's own kernels, 1e-12).
    """
    r = case.command(nsteps)
    ABC = case.matrices()
    u_stream = plant_loop(*ABC, case.controller().step, r)
    out = {"check_rel_error": _rel(plant_loop(*ABC, case.reference().step, r), u_stream)}
    G = case.plant()
    out["check_simulate_rel_error"] = _rel(simulate(G, case.controller(), r).u, u_stream)
    batch = simulate_batch(G, case.controller(), r, nruns=nruns, record=("u",))
    out["check_batch_rel_error"] = max(_rel(batch.u[b], u_stream) for b in range(nruns))
    kernels = limit.compiled()
    if kernels is not None:
        # the streaming limit as the bench times it (`limit.stepper`)
        out["check_limit_step_rel_error"] = _rel(
            plant_loop(*ABC, limit.stepper(case.limit_state()), r), u_stream)
        out["check_limit_rel_error"] = _rel(limit_whole_run(case, r, kernels[1]), u_stream)
    bounds = {"check_rel_error": 1e-8, "check_simulate_rel_error": 1e-12,
              "check_batch_rel_error": 1e-12, "check_limit_step_rel_error": 1e-10,
              "check_limit_rel_error": 1e-10}
    bad = {k: v for k, v in out.items() if not v <= bounds[k]}
    if bad or not batch.fast:
        raise RuntimeError(f"bench {case.name}: paths disagree with RCAC.step "
                           + ", ".join(f"{k[6:-10]} {v:.2e}" for k, v in out.items())
                           + f" (batch fast={batch.fast})")
    return out


def reference_corrected_model(case: EstimatorCase, y: np.ndarray) -> np.ndarray:
    """The corrected-model loop with the NumPy reference RCAC; returns v (nsteps, nv)."""
    G = case.model()
    A, B, C = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C))
    ref = case.reference()
    x = np.zeros(A.shape[0])
    v = np.empty((y.shape[0], B.shape[1]))
    for k in range(y.shape[0]):
        v[k] = ref.step(C @ x - y[k])
        x = A @ x + B @ v[k]
    return v


def check_estimator_case(case: EstimatorCase, nsteps: int = 300, nruns: int = 3) -> dict:
    """Reference loop vs CorrectedModel.step vs .run (kernel) vs run_batch."""
    y = case.record(nsteps)
    v_ref = reference_corrected_model(case, y)
    est = case.estimator()
    v_stream = np.array([est.step(y[k]) for k in range(nsteps)])
    err_ref = _rel(v_stream, v_ref)
    err_run = _rel(case.estimator().run(y).v, v_stream)
    batch = run_batch(case.estimator(), np.broadcast_to(y, (nruns,) + y.shape), record=("v",))
    err_batch = max(_rel(batch.v[b], v_stream) for b in range(nruns))
    if err_ref > 1e-8 or err_run > 1e-12 or err_batch > 1e-12 or not batch.fast:
        raise RuntimeError(f"bench {case.name}: paths disagree (reference {err_ref:.2e}, "
                           f"run {err_run:.2e}, batch {err_batch:.2e}, fast={batch.fast})")
    return {"check_rel_error": err_ref, "check_run_rel_error": err_run,
            "check_batch_rel_error": err_batch}
