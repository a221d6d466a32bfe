"""RCAC closed loops: the paths of `retrocost bench`, per case of `retrocost.bench.cases`.

Streaming paths (the plain NumPy loop, `RCAC.step`, the compiled streaming
limit) run inside the same Python plant loop (`cases.plant_loop`); whole runs
(`simulate`, the compiled whole-run limit) include the plant. `setup` checks
that the paths agree (`cases.check_control_case`) before asv times anything;
without numba the limit benchmarks are skipped (NotImplementedError).
"""

from functools import partial

import numpy as np

import retrocost as rc
from retrocost.bench import limit
from retrocost.bench.cases import CONTROL_CASES, check_control_case, plant_loop

CASES = list(CONTROL_CASES)


class ClosedLoop:
    """Per-run times; divide by `nsteps` for the per-step figure."""

    params = (CASES, [1000])
    param_names = ["case", "nsteps"]

    def setup(self, case, nsteps):
        self.case = CONTROL_CASES[case]
        check_control_case(self.case, nsteps=100, nruns=2)
        self.G = self.case.plant()
        self.A, self.B, self.C = self.case.matrices()
        self.r = self.case.command(nsteps)
        self.ctl = self.case.controller()
        self.kernels = limit.compiled()

    def _loop(self, step):
        plant_loop(self.A, self.B, self.C, step, self.r)

    def time_numpy_loop(self, case, nsteps):
        self._loop(self.case.reference().step)

    def time_step(self, case, nsteps):
        self._loop(self.case.controller().step)

    def time_limit_step(self, case, nsteps):
        if self.kernels is None:
            raise NotImplementedError("the limit needs numba")
        self._loop(partial(self.kernels[0], self.case.limit_state()))

    def time_simulate(self, case, nsteps):
        rc.simulate(self.G, self.ctl, self.r)

    def time_limit_run(self, case, nsteps):
        if self.kernels is None:
            raise NotImplementedError("the limit needs numba")
        U = np.empty((self.r.shape[0], self.B.shape[1]))
        self.kernels[1](self.case.limit_state(), self.A, self.B, self.C, self.r,
                        np.empty_like(self.r), U)


class Batch:
    """simulate_batch over `nruns` noise seeds (per-run measurement noise)."""

    params = (["siso_nc4", "mimo2x2_nc4"], [16, 64], [1, 2])
    param_names = ["case", "nruns", "workers"]
    nsteps = 2000

    def setup(self, case, nruns, workers):
        self.case = CONTROL_CASES[case]
        self.G = self.case.plant()
        self.ctl = self.case.controller()
        self.r = self.case.command(self.nsteps)
        p = self.G.noutputs
        self.v = 1e-3 * np.random.default_rng(0).standard_normal((nruns, self.nsteps, p))
        res = rc.simulate_batch(self.G, self.ctl, self.r[:200], v=self.v[:2, :200])
        one = rc.simulate(self.G, self.case.controller(), self.r[:200], v=self.v[1, :200],
                          fast=False)
        assert res.fast and np.allclose(res.u[1], one.u, rtol=1e-12, atol=1e-12)

    def time_simulate_batch(self, case, nruns, workers):
        rc.simulate_batch(self.G, self.ctl, self.r, v=self.v, workers=workers, record=("z",))
