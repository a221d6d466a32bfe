"""Failure isolation and divergence reporting of whole runs, batches and Monte Carlo.

A run that raises is recorded (``failures``) and every other run is kept; a
run that diverges is reported (``diverged_at``, a `DivergenceWarning`) with
NaN rows from the diverged sample on, never 1e300 garbage or an error that
blames an argument nobody passed.
"""

import copy
import warnings

import control as ct
import numpy as np
import pytest

import retrocost as rc
from retrocost import systems
from retrocost.errors import DIVERGENCE_BOUND, RUN_GROWTH, DivergenceWarning
from retrocost.montecarlo import dask_client, monte_carlo


# -- helpers (module level: picklable) ------------------------------------------
class Flaky:
    """A proportional controller that raises `exc` at step `fail_at` (never if None)."""

    lz = ly = lu = 1

    def __init__(self, fail_at=None, exc=RuntimeError):
        self.fail_at, self.exc = fail_at, exc
        self.reset()

    def reset(self):
        self.k = 0

    def step(self, z, u_applied=None):
        if self.k == self.fail_at:
            raise self.exc(f"planted failure at step {self.k}")
        self.k += 1
        return -0.5 * np.asarray(z, dtype=float).reshape(1)


def _mc_run(index, seedseq, fail_index):
    if index == fail_index:
        raise ZeroDivisionError("planted failure")
    return float(np.random.default_rng(seedseq).standard_normal())


def _mc_sim(index, seedseq):
    """Run 1 uses the diverging NMP loop of issue 15; the others a converging one."""
    if index == 1:
        G, ctl = ct.tf([1, -1.2], [1, -1.5, 0.7], dt=1), rc.RCAC(4, [1.0], integrator=True)
    else:
        G = systems.mp_siso()
        ctl = rc.RCAC(2, rc.markov_parameters(G, 2), integrator=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DivergenceWarning)
        return rc.simulate(G, ctl, np.ones(400))


# -- monte_carlo ------------------------------------------------------------------
def test_monte_carlo_records_a_failed_run_and_keeps_the_others():
    ok = monte_carlo(_mc_run, 6, seed=2, args=(-1,))
    with pytest.warns(RuntimeWarning, match="1 of 6 runs failed"):
        res = monte_carlo(_mc_run, 6, seed=2, args=(3,), chunk_size=2)
    assert res.failures == {3: "ZeroDivisionError: planted failure"}
    assert res.results[3] is None and res.succeeded == [0, 1, 2, 4, 5]
    assert [res.results[i] for i in res.succeeded] == [ok.results[i] for i in res.succeeded]
    assert ok.failures == {} and ok.diverged_at == {}


def test_monte_carlo_raise_on_error_restores_raising():
    with pytest.raises(ZeroDivisionError, match="planted"):
        monte_carlo(_mc_run, 4, args=(2,), raise_on_error=True)
    with pytest.raises(ValueError, match="`raise_on_error`"):
        monte_carlo(_mc_run, 4, args=(2,), raise_on_error="yes")


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2, processes=False) as c:
        yield c


def test_monte_carlo_on_dask_records_failures_like_serial(client):
    with pytest.warns(RuntimeWarning):
        serial = monte_carlo(_mc_run, 7, seed=5, args=(4,), chunk_size=2)
    with pytest.warns(RuntimeWarning, match="1 of 7 runs failed"):
        dist = monte_carlo(_mc_run, 7, seed=5, args=(4,), chunk_size=2, client=client)
    assert dist.failures == serial.failures == {4: "ZeroDivisionError: planted failure"}
    assert dist.results == serial.results
    with pytest.raises(ZeroDivisionError):
        monte_carlo(_mc_run, 7, seed=5, args=(4,), client=client, raise_on_error=True)


def test_monte_carlo_lists_the_runs_that_diverged():
    with pytest.warns(DivergenceWarning, match="1 of 3 runs diverged"):
        res = monte_carlo(_mc_sim, 3)
    k = res.results[1].diverged_at
    assert res.diverged_at == {1: k} and k is not None
    assert res.results[0].diverged_at is None and res.failures == {}


# -- the reproducers of issue 15 --------------------------------------------------
@pytest.mark.parametrize("fast", [None, False])
def test_the_diverging_nmp_loop_is_reported(fast):
    G = ct.tf([1, -1.2], [1, -1.5, 0.7], dt=1)
    with pytest.warns(DivergenceWarning, match=r"diverged at sample \d+"):
        res = rc.simulate(G, rc.RCAC(4, [1.0], integrator=True), r=np.ones(500), fast=fast)
    k = res.diverged_at
    assert k is not None and 0 < k < 500
    bound = RUN_GROWTH * 2          # the run's data scale is 1 + max|r| = 2
    for name in ("y", "z", "u", "u_applied", "x", "theta"):
        a = getattr(res, name)
        assert np.all(np.isnan(a[k:])), name
        assert np.all(np.abs(a[:k]) <= bound), name
    assert res.time.shape == (500,)


def test_a_diverging_adaptive_pid_does_not_blame_z():
    """Wrong sign of G_f: the PID loop diverges; the run says so, naming the sample."""
    G = ct.ss([[1.02]], [[1.0]], [[1.0]], 0, dt=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = rc.simulate(G, rc.AdaptivePID([-1.0]), r=np.ones(3000))
    assert res.diverged_at is not None
    msgs = [str(w.message) for w in caught if issubclass(w.category, DivergenceWarning)]
    assert len(msgs) == 1 and f"sample {res.diverged_at}" in msgs[0] and "`z`" not in msgs[0]


@pytest.mark.parametrize("fast", [None, False])
def test_an_overflowing_plant_is_a_divergence_not_an_error_about_z(fast):
    """Issue 17 item 8: a plant whose state overflows used to raise "RCAC: `z` ..."."""
    G = ct.ss([[1e200]], [[1.0]], [[1.0]], 0, dt=True)
    with pytest.warns(DivergenceWarning, match="diverged at sample"):
        res = rc.simulate(G, rc.RCAC(1, [1.0]), np.ones(20), x0=[1.0], fast=fast)
    assert res.diverged_at == 1 and np.all(np.isnan(res.y[1:])) and res.y[0, 0] == 1.0


def test_corrected_model_run_reports_divergence_on_both_paths():
    """A model copy driven the wrong way (G_f of the wrong sign) runs away."""
    G = systems.mp_siso_rd1()
    y = np.sin(0.3 * np.arange(4000))
    out = []
    for fast in (None, False):
        est = rc.CorrectedModel(G, rc.RCAC(3, -rc.markov_parameters(G, 1), Rtheta=1e-3))
        with pytest.warns(DivergenceWarning):
            out.append(est.run(y, fast=fast))
    k = out[0].diverged_at
    assert k is not None and k == out[1].diverged_at
    for res in out:
        assert np.all(np.isnan(res.v[k:])) and np.all(np.isfinite(res.v[:k]))
    np.testing.assert_allclose(out[0].v[:k], out[1].v[:k], rtol=1e-9, atol=1e-9)


# -- batches ----------------------------------------------------------------------
@pytest.mark.parametrize("fail_at, exc", [(0, RuntimeError), (0, ValueError),
                                          (37, KeyError), (37, ValueError)])
def test_simulate_batch_isolates_a_failing_run(fail_at, exc):
    G = ct.ss([[0.5]], [[1.0]], [[1.0]], 0, dt=True)
    ctls = [Flaky(), Flaky(fail_at, exc), Flaky()]
    with pytest.warns(RuntimeWarning, match="1 of 3 runs failed"):
        res = rc.simulate_batch(G, ctls, np.ones(100))
    assert list(res.failures) == [1] and "planted failure" in res.failures[1]
    assert list(res.completed) == [100, fail_at, 100] and res.diverged_at == [None] * 3
    assert np.all(np.isnan(res.u[1, fail_at:])) and np.all(np.isfinite(res.u[1, :fail_at]))
    one = rc.simulate(G, Flaky(), np.ones(100))
    for b in (0, 2):
        np.testing.assert_array_equal(res.u[b], one.u)


class _FlakyModel:
    """x(k+1) = 0.5 x + v; raises at call `fail_at` of f (counting over the object's life)."""

    def __init__(self, fail_at):
        self.fail_at, self.calls = fail_at, 0

    def f(self, x, v, w):
        if self.calls == self.fail_at:
            raise ArithmeticError("planted model failure")
        self.calls += 1
        return 0.5 * x + v

    @staticmethod
    def h(x, w):
        return x


@pytest.mark.parametrize("fail_at", [0, 25])
def test_run_batch_isolates_a_failing_run(fail_at):
    def make(fail):
        fm = _FlakyModel(fail)
        mc = rc.core.NonlinearModelCopy(fm.f, fm.h, nx=1, nv=1, ny=1)
        return rc.CorrectedModel(mc, rc.RCAC(2, [1.0]))
    y = np.sin(0.2 * np.arange(60))
    with pytest.warns(RuntimeWarning, match="1 of 3 runs failed"):
        res = rc.run_batch([make(None), make(fail_at), make(None)], y)
    assert not res.fast and list(res.failures) == [1]
    assert "ArithmeticError: planted model failure" in res.failures[1]
    assert list(res.completed) == [60, fail_at, 60]
    assert np.all(np.isnan(res.v[1, fail_at:]))
    ref = make(None).run(y)
    for b in (0, 2):
        np.testing.assert_array_equal(res.v[b], ref.v)


@pytest.mark.parametrize("kernel", [True, False])
def test_simulate_batch_divergence_per_run_equals_simulate(kernel):
    plants = [ct.ss([[a]], [[1.0]], [[1.0]], 0, dt=True) for a in (0.5, 1.3, 0.2)]
    make = (lambda: rc.RCAC(1, [1.0], hold=10**6)) if kernel else \
        (lambda: rc.TwoStepRCAC(1, 1.0, hold=10**6))
    with pytest.warns(DivergenceWarning):
        res = rc.simulate_batch(plants, make(), np.ones(400), x0=[1.0])
    assert res.fast is kernel
    with pytest.warns(DivergenceWarning):
        one = rc.simulate(plants[1], make(), np.ones(400), [1.0])
    assert res.diverged_at == [None, one.diverged_at, None]
    k = one.diverged_at
    np.testing.assert_allclose(res.y[1, :k], one.y[:k], rtol=1e-12)
    assert np.all(np.isnan(res.y[1, k:]))
    assert res.run(1).diverged_at == k


def test_run_batch_kernel_divergence_equals_run():
    G = systems.mp_siso_rd1()
    y = np.sin(0.3 * np.arange(3000))
    good = rc.CorrectedModel(G, rc.RCAC(3, rc.markov_parameters(G, 1), Rtheta=1e-3))
    bad = rc.CorrectedModel(G, rc.RCAC(3, -rc.markov_parameters(G, 1), Rtheta=1e-3))
    with pytest.warns(DivergenceWarning, match="1 of 2 runs diverged"):
        res = rc.run_batch([good, bad], y)
    assert res.fast
    with pytest.warns(DivergenceWarning):
        one = copy.deepcopy(bad).run(y)
    assert res.diverged_at == [None, one.diverged_at]
    assert res.completed[1] == one.diverged_at


def test_batch_record_memory_is_checked_up_front():
    G = systems.mp_siso()
    with pytest.raises(ValueError, match=r"`nruns` must be small enough to fit in memory"):
        rc.simulate_batch(G, rc.RCAC(2, rc.markov_parameters(G, 2)), np.ones(10**4),
                          nruns=10**9)


def test_divergence_bound_constants():
    assert DIVERGENCE_BOUND == 1e100 and RUN_GROWTH == 1e12
