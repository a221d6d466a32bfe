"""Batched runs equal the one-at-a-time calls, run by run.

`simulate_batch` and `run_batch` must give, for every member, what `simulate`
(streaming loop, ``fast=False``) and `CorrectedModel.run` give on a reset copy
of its controller: same arithmetic, so to rounding (1e-12 of the signal size;
bit for bit here), whatever the thread split.
"""

import copy

import numpy as np
import pytest

import retrocost as rc
from retrocost.errors import DivergenceWarning
from retrocost import systems

TOL = 1e-12
SIM_FIELDS = ("y", "z", "u", "u_applied", "x", "theta")


def assert_same(a, b, what=""):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.nanmax(np.abs(b)))) if b.size else 1.0
    np.testing.assert_allclose(a, b, rtol=TOL, atol=TOL * scale, err_msg=what)


def _mimo_ctl(**kw):
    G = systems.mimo_2x2()
    return rc.RCAC(2, rc.markov_parameters(G, 1), integrator=True, **kw)


def test_monte_carlo_over_noise_seeds_equals_simulate(rng):
    G = systems.mimo_2x2()
    n, nruns = 200, 4
    r = np.column_stack([np.ones(n), -0.5 * np.ones(n)])
    v = 0.05 * rng.standard_normal((nruns, n, 2))
    ctl = _mimo_ctl(Ru=0.01, lam=0.995)
    before = ctl.get_state()
    res = rc.simulate_batch(G, ctl, r, v=v, u_limits=(-1.5, 1.5), workers=2)
    assert res.fast and res.z.shape == (nruns, n, 2) and np.all(res.completed == n)
    np.testing.assert_array_equal(ctl.get_state()["theta"], before["theta"])   # untouched
    for b in range(nruns):
        c = copy.deepcopy(ctl)
        one = rc.simulate(G, c, r, v=v[b], u_limits=(-1.5, 1.5), fast=False)
        for f in SIM_FIELDS:
            assert_same(getattr(res, f)[b], getattr(one, f), f"run {b} {f}")
        assert_same(res.theta_final[b], c.theta)
        assert_same(res.P_final[b], c.P)
        assert_same(res.run(b).z, one.z)


def test_lists_of_plants_controllers_and_per_run_signals(rng):
    """Parameters vary per run: plants, Ru (0 and > 0 mixed), lam, Rtheta, x0, r, w."""
    base = systems.mp_siso()
    plants = [(base.A * s, base.B, base.C, base.D) for s in (1.0, 0.9, 1.1, 0.8)]
    Nf = rc.markov_parameters(base, 2)
    ctls = [rc.RCAC(3, Nf, integrator=True, Ru=ru, lam=lam, Rtheta=rt)
            for ru, lam, rt in ((0.0, 1.0, 1.0), (0.1, 0.99, 2.0), (0.0, 0.995, 0.5),
                                (0.3, 1.0, 1.0))]
    n = 250
    r = rng.standard_normal((4, n, 1))
    w = 0.1 * rng.standard_normal((4, n, 1))
    x0 = rng.standard_normal((4, 2))
    res = rc.simulate_batch(plants, ctls, r, x0, w=w)
    assert res.fast
    for b in range(4):
        one = rc.simulate(plants[b], copy.deepcopy(ctls[b]), r[b], x0[b], w=w[b], fast=False)
        for f in SIM_FIELDS:
            assert_same(getattr(res, f)[b], getattr(one, f), f"run {b} {f}")


def test_results_do_not_depend_on_the_thread_split(rng):
    G = systems.mp_siso()
    ctl = rc.RCAC(4, rc.markov_parameters(G, 2), integrator=True, lam=0.99,
                  forgetting="bounded", trace_max=50.0)
    v = 0.01 * rng.standard_normal((7, 200, 1))
    a = rc.simulate_batch(G, ctl, np.ones(200), v=v, workers=1)
    b = rc.simulate_batch(G, ctl, np.ones(200), v=v, workers=3)
    for f in SIM_FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_record_selects_signals(rng):
    G = systems.mp_siso()
    ctl = rc.RCAC(2, rc.markov_parameters(G, 2))
    res = rc.simulate_batch(G, ctl, np.ones(50), nruns=3, record=("z",))
    assert res.z.shape == (3, 50, 1) and res.theta is None and res.x is None
    assert res.theta_final.shape == (3, ctl.ltheta)
    full = rc.simulate_batch(G, ctl, np.ones(50), nruns=3)
    np.testing.assert_array_equal(res.z, full.z)


def test_other_controllers_run_through_the_streaming_loop(rng):
    G = systems.mp_siso_rd1()
    ctl = rc.TwoStepRCAC(2, 1.0, eta0=1.0)
    v = 0.01 * rng.standard_normal((3, 120, 1))
    res = rc.simulate_batch(G, ctl, np.ones(120), v=v)
    assert not res.fast
    for b in range(3):
        one = rc.simulate(G, copy.deepcopy(ctl), np.ones(120), v=v[b])
        for f in SIM_FIELDS:
            assert_same(getattr(res, f)[b], getattr(one, f), f)


@pytest.mark.parametrize("ctl", ["rcac", "twostep"])
def test_a_diverging_member_stops_alone(ctl):
    """A controller that never adapts (hold): the unstable plant (pole 1.5) diverges."""
    import control as ct
    plants = [ct.ss([[a]], [[1.0]], [[1.0]], 0, dt=True) for a in (0.5, 1.5, 0.3)]
    make = {"rcac": lambda: rc.RCAC(1, [1.0], hold=10**6),
            "twostep": lambda: rc.TwoStepRCAC(1, 1.0, hold=10**6)}[ctl]
    with pytest.warns(DivergenceWarning, match="1 of 3 runs diverged"):
        res = rc.simulate_batch(plants, make(), np.ones(3000), x0=[1.0])
    assert list(res.failed) == [False, True, False] and res.failures == {}
    stop = res.completed[1]
    assert res.diverged_at == [None, stop, None]
    assert np.all(np.isnan(res.z[1, stop:])) and np.all(np.isfinite(res.z[1, :stop]))
    with pytest.warns(DivergenceWarning):       # simulate reports the same sample
        one = rc.simulate(plants[1], make(), np.ones(3000), [1.0], fast=False)
    assert one.diverged_at == stop
    assert_same(res.z[1, :stop], one.z[:stop])
    one = rc.simulate(plants[0], make(), np.ones(3000), [1.0], fast=False)
    assert_same(res.z[0], one.z)


def test_batch_argument_errors():
    G = systems.mp_siso()
    ctl = rc.RCAC(2, rc.markov_parameters(G, 2))
    with pytest.raises(ValueError, match="`nruns`"):
        rc.simulate_batch(G, ctl, np.ones((3, 10, 1)), v=np.zeros((4, 10, 1)))
    with pytest.raises(ValueError, match="`r`"):
        rc.simulate_batch(G, ctl, np.ones((3, 10, 2)))
    with pytest.raises(ValueError, match="`v`"):
        rc.simulate_batch(G, ctl, np.ones(10), v=np.zeros((2, 11, 1)))
    with pytest.raises(ValueError, match="`nruns`"):
        rc.simulate_batch(G, [ctl, ctl], np.ones(10), nruns=3)
    with pytest.raises(ValueError, match="`record`"):
        rc.simulate_batch(G, ctl, np.ones(10), record=("q",))
    with pytest.raises(ValueError, match="`workers`"):
        rc.simulate_batch(G, ctl, np.ones(10), workers=0)
    with pytest.raises(ValueError, match="`sys`"):
        rc.simulate_batch([G, systems.mimo_2x2()], ctl, np.ones(10))
    with pytest.raises(ValueError, match="`x0`"):
        rc.simulate_batch(G, ctl, np.ones(10), x0=np.zeros((2, 3)))
    # a controller that does not fit the plant is refused up front (not a diverging run)
    with pytest.raises(ValueError, match="`controller` must be sized to the plant"):
        rc.simulate_batch(G, rc.RCAC(2, np.ones((1, 2, 1))), np.ones(10), nruns=2)


# -- corrected models ----------------------------------------------------------
def _measurements(rng, G, nruns, n):
    import control as ct
    k = np.arange(n)
    u = np.sin(0.5 * k) + 0.5 * np.sin(1.3 * k)
    y = ct.forced_response(G, T=k, U=u).outputs
    return y[None, :, None] + 0.02 * rng.standard_normal((nruns, n, 1))


@pytest.mark.parametrize("limits", [None, (-0.9, 0.9)])
def test_run_batch_equals_corrected_model_run(rng, limits):
    G = systems.mp_siso_rd1()
    est = rc.CorrectedModel(G, rc.RCAC(5, rc.markov_parameters(G, 1), Rtheta=1e-2),
                            v_limits=limits)
    Y = _measurements(rng, G, 4, 300)
    res = rc.run_batch(est, Y, workers=2)
    assert res.fast and res.v.shape == (4, 300, 1)
    for b in range(4):
        e = copy.deepcopy(est)
        one = e.run(Y[b], fast=False)
        for f in ("yhat", "z", "v", "xhat", "theta"):
            assert_same(getattr(res, f)[b], getattr(one, f), f"run {b} {f}")
        assert_same(res.xhat_final[b], e.xhat)
        assert_same(res.P_final[b], e.subsystem.P)


def test_run_batch_with_a_list_and_a_nonlinear_member(rng):
    """A list of estimators; with a nonlinear model copy the batch streams them."""
    G = systems.mp_siso_rd1()
    lin = rc.core.LinearModelCopy(G)
    A, B, C = lin.A, lin.Bv, lin.C
    nl = rc.core.NonlinearModelCopy(lambda x, v, w: A @ x + B @ v, lambda x, w: C @ x,
                                    nx=2, nv=1, ny=1)
    make = lambda m, rt: rc.CorrectedModel(m, rc.RCAC(3, [1.0], Rtheta=rt))  # noqa: E731
    Y = _measurements(rng, G, 2, 150)
    fast = rc.run_batch([make(G, 1.0), make(G, 0.1)], Y)
    slow = rc.run_batch([make(nl, 1.0), make(nl, 0.1)], Y)
    assert fast.fast and not slow.fast
    for f in ("yhat", "z", "v", "xhat", "theta"):
        assert_same(getattr(fast, f), getattr(slow, f), f)


def test_run_batch_argument_errors():
    G = systems.mp_siso_rd1()
    est = rc.CorrectedModel(G, rc.RCAC(3, [1.0]))
    with pytest.raises(ValueError, match="`estimator`"):
        rc.run_batch(rc.RCAC(3, [1.0]), np.ones(10))
    with pytest.raises(ValueError, match="`y`"):
        rc.run_batch(est, np.ones((2, 10, 3)))
    with pytest.raises(ValueError, match="`record`"):
        rc.run_batch(est, np.ones(10), record=("u",))
