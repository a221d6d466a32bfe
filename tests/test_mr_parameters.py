"""ModelRefinement(structure="parameter") on nonlinear models with several parameters.

Accuracy against the truth and against the batch output-error fit (the
independent computation: scipy least_squares on the free-run output error);
the whole-run kernel against the streaming loop; the experiments' checks.
"""

import copy
import warnings

import numpy as np
import pytest

import retrocost as rc
from retrocost.errors import DivergenceWarning
from retrocost.experiments import Context, get
from retrocost.experiments import ch04_parameters as E
from retrocost.systems.parameter_plants import cascaded_tanks, duffing, tanks_steady_state


def _duffing_case(n, seed=1):
    rng = np.random.default_rng(seed)
    w = E._duffing_force(n, rng)
    truth = rc.ModelRefinement(duffing(), structure="parameter", theta0=E.DUFFING_TRUE)
    y = E._noisy(truth.predict(w, E.DUFFING_TRUE), rng)
    mr = rc.ModelRefinement(duffing(), structure="parameter", theta0=E.DUFFING_START,
                            Rtheta=E.DUFFING_RTHETA, theta_limits=E.DUFFING_BOUNDS)
    return mr, y, w


def _tanks_case(n, seed=1):
    rng = np.random.default_rng(seed)
    w = E._tanks_pump(n, rng)
    x0 = tanks_steady_state(float(w[0, 0]))
    truth = rc.ModelRefinement(cascaded_tanks(), structure="parameter", theta0=E.TANKS_TRUE,
                               x0=x0)
    y = E._noisy(truth.predict(w, E.TANKS_TRUE), rng)
    mr = rc.ModelRefinement(cascaded_tanks(), structure="parameter", theta0=E.TANKS_START,
                            x0=x0, Rtheta=E.TANKS_RTHETA, theta_limits=E.TANKS_BOUNDS)
    return mr, y, w, E.TANKS_TRUE


@pytest.mark.parametrize("case", ["duffing", "tanks"])
def test_estimates_reach_the_truth_and_the_batch_fit(case):
    if case == "duffing":
        mr, y, w = _duffing_case(5000)
        truth = E.DUFFING_TRUE
    else:
        mr, y, w, truth = _tanks_case(5000)
    start = mr.initial_estimates
    np.testing.assert_array_equal(start, E.DUFFING_START if case == "duffing" else E.TANKS_START)
    res = mr.run(y, w)
    assert res.diverged_at is None
    est = res.estimates[-1]
    err0 = np.max(np.abs(start - truth) / truth)
    err = np.max(np.abs(est - truth) / truth)
    assert err < 0.05 and err < err0 / 10           # from 30-50 % off to < 5 % (measured 1-2 %)
    # the independent computation: the batch output-error minimizer of the same data
    oe = rc.output_error_fit(mr, y, w)
    assert np.max(np.abs(oe.theta - truth) / truth) < 0.01
    assert np.max(np.abs(est - oe.theta) / np.abs(oe.theta)) < 0.05
    # the refined model predicts the data better than the starting one
    e_start = np.sqrt(np.mean((mr.predict(w, start) - y) ** 2))
    e_ref = np.sqrt(np.mean((mr.predict(w, est) - y) ** 2))
    assert e_ref < e_start / 20


def test_every_parameter_moves_from_one_output():
    """The identity regressor + sensitivity G_f separates the three Duffing parameters.

    With one measured output the integrator regressor moves all parameters along
    one direction; here each estimate approaches its own true value, including the
    one that starts on the wrong side of the others' corrections.
    """
    mr, y, w = _duffing_case(3000)
    est = mr.run(y, w).estimates
    d0 = np.abs(E.DUFFING_START - E.DUFFING_TRUE)
    d1 = np.abs(est[-1] - E.DUFFING_TRUE)
    assert np.all(d1 < 0.2 * d0)
    assert np.sign(est[-1] - E.DUFFING_START).tolist() == \
        np.sign(E.DUFFING_TRUE - E.DUFFING_START).tolist()


def test_default_filter_does_not_linearise_at_zero():
    """A Duffing at rest has zero sensitivity to the cubic stiffness; along its trajectory not."""
    mr, y, w = _duffing_case(2000)
    a0 = mr.run(y, w).estimates[-1, 2]
    assert abs(a0 - E.DUFFING_TRUE[2]) < 0.5 * abs(E.DUFFING_START[2] - E.DUFFING_TRUE[2])


@pytest.mark.parametrize("z_average", [1, 3])
@pytest.mark.parametrize("case", ["duffing", "tanks"])
def test_kernel_run_equals_the_streaming_loop(case, z_average):
    if case == "duffing":
        mr, y, w = _duffing_case(400)
        mr = rc.ModelRefinement(duffing(), structure="parameter", theta0=E.DUFFING_START,
                                Rtheta=1.0, theta_limits=E.DUFFING_BOUNDS, z_average=z_average)
    else:
        base, y, w, _ = _tanks_case(400)
        mr = rc.ModelRefinement(cascaded_tanks(), structure="parameter", theta0=E.TANKS_START,
                                x0=base.x0, Rtheta=0.1, theta_limits=E.TANKS_BOUNDS,
                                z_average=z_average)
    assert mr.kernel_ready()
    a, b = copy.deepcopy(mr), copy.deepcopy(mr)
    ra, rb = a.run(y, w, fast=False), b.run(y, w, fast=True)
    for f in ("yhat", "z", "v", "xhat", "theta", "estimates", "v_rec"):
        np.testing.assert_allclose(getattr(rb, f), getattr(ra, f), rtol=1e-9, atol=1e-12,
                                   err_msg=f)
    np.testing.assert_allclose(b.estimates, a.estimates, rtol=1e-9, atol=1e-12)
    # and it continues as the loop does
    ya, yb = a.run(y[:50], w[:50], reset=False), b.run(y[:50], w[:50], reset=False)
    np.testing.assert_allclose(yb.estimates, ya.estimates, rtol=1e-9, atol=1e-12)


def test_predict_kernel_equals_the_python_loop():
    mr, y, w = _duffing_case(300)
    th = E.DUFFING_TRUE * 1.1
    fast = mr.predict(w, th)
    mc, x = mr._mc, mr.loop._x0.copy()
    slow = np.empty_like(fast)
    for k in range(w.shape[0]):
        slow[k] = mc.output(x, w[k])
        x = mc.advance(x, th, w[k])
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-14)


def test_kernel_run_that_diverges_is_marked_as_the_loop_marks_it():
    mr, y, w = _duffing_case(200)
    w = w.copy()
    w[120:] = 1e4              # a force whose cubic response RK4 at 0.1 s cannot follow
    a, b = copy.deepcopy(mr), copy.deepcopy(mr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DivergenceWarning)
        ra, rb = a.run(y, w, fast=False), b.run(y, w, fast=True)
    assert ra.diverged_at is not None and rb.diverged_at == ra.diverged_at
    assert np.all(np.isnan(rb.estimates[rb.diverged_at:]))


@pytest.mark.parametrize("fast", [False, True])
def test_divergence_with_a_scalar_prior_suggests_a_prior_per_parameter(fast):
    """A damping of 2e-4 next to a stiffness of 1 (the Silverbox in volts): with Rtheta = 1 the
    damping estimate jumps by O(1) and the copy blows up; the warning says what to try."""
    mr, y, w = _duffing_case(300)
    start = np.array([2e-4, 1.0, 0.0])
    small = rc.ModelRefinement(duffing(m=5e-6, dt=1.6e-3), structure="parameter",
                               theta0=start)
    with pytest.warns(DivergenceWarning, match=r"diverged at sample \d+.*Rtheta per parameter"):
        res = small.run(300 * y, 300 * w, fast=fast)
    assert res.diverged_at is not None
    scaled = rc.ModelRefinement(duffing(m=5e-6, dt=1.6e-3), structure="parameter",
                                theta0=start, Rtheta=np.diag(1.0 / np.array([2e-4, 1, 1]) ** 2))
    assert scaled._hint() == ""


@pytest.mark.parametrize("name", ["mr-duffing-parameters", "mr-tanks-parameters"])
def test_experiment_quick_form(name):
    out = get(name)(Context(quick=True))
    m = out.metrics
    assert m["param_rel_error_max"] < 0.05
    assert m["param_rel_error_max_oe"] < 0.01
    assert m["y_rms_error_refined"] < 0.05 * m["y_rms_error_initial"]
    assert out.figures
