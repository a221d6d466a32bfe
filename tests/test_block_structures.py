"""Block structures: exact sensitivity Jacobians against finite differences; the maps."""

import numpy as np
import pytest

from retrocost.methods.identification.measured.block_structures import (FeedbackOE, HammersteinOE,
                                                               LinearBlock, LinearOE,
                                                               WienerHammersteinOE, WienerOE)
from retrocost.methods.identification.measured.poly_map import TAILS, PolynomialMap


def _fd(S, th, U, h=1e-6):
    cols = []
    for i in range(th.size):
        e = np.zeros(th.size)
        e[i] = h * max(1.0, abs(th[i]))
        cols.append((S.simulate(th + e, U) - S.simulate(th - e, U)) / (2 * e[i]))
    return np.column_stack(cols)


def _cases(tail):
    fm = PolynomialMap(np.zeros(3), [1, 2, 3], -1.5, 1.5, tail=tail)
    fb = PolynomialMap(np.zeros(2), [2, 3], -1.0, 1.0, tail=tail)
    lin = [-1.2, 0.5, 0.3, 0.2]
    return [
        (LinearOE(2, 2, 1, nu=2), np.r_[-1.2, 0.5, 0.3, 0.2, 0.1, -0.4, 0.05], 2),
        (HammersteinOE(2, 2, 1, fm), np.r_[lin, 1, 0.2, -0.3, 0.1], 1),
        (WienerOE(2, 2, 1, fm), np.r_[lin, 1, 0.2, -0.3, 0.1], 1),
        (WienerHammersteinOE(LinearBlock(1, 1, 1), LinearBlock(2, 2, 0), fm),
         np.r_[-0.5, 1.0, 1, 0.2, -0.3, -1.2, 0.5, 0.3, 0.2, 0.1], 1),
        (FeedbackOE(2, 3, 0, 2, fb), np.r_[-1.2, 0.5, 0.3, 0.2, 0.1, 0.2, 0.05, 0.1, -0.3, 0.02],
         1),
    ]


def _free_knot_cases(tail):
    """Maps whose knots are parameters too: a cubic spline and a piecewise-linear map."""
    sp = PolynomialMap([1.0, 0.2, -0.3, 0.5, -0.8], [1, 2, 3], -1.5, 1.5, tail=tail,
                       knots=[-0.4, 0.6], knot_power=3, free_knots=True)
    pw = PolynomialMap([0.03, -0.02, 0.09], [2, 3], -1.0, 1.0, tail=tail, knots=[0.1],
                       knot_power=1, free_knots=True)
    lin = [-1.2, 0.5, 0.3, 0.2]
    tk = [(-0.4 - 0.0) / 1.5, 0.6 / 1.5]
    return [
        (HammersteinOE(2, 2, 1, sp), np.r_[lin, sp.coef, tk, 0.1], 1),
        (WienerOE(2, 2, 1, sp), np.r_[lin, sp.coef, tk, 0.1], 1),
        (WienerHammersteinOE(LinearBlock(1, 1, 1), LinearBlock(2, 2, 0), sp),
         np.r_[-0.5, 1.0, sp.coef, tk, -1.2, 0.5, 0.3, 0.2, 0.1], 1),
        (FeedbackOE(2, 3, 0, 2, pw), np.r_[-1.2, 0.5, 0.3, 0.2, 0.1, 0.2, 0.05, pw.coef, 0.1,
                                          0.02], 1),
    ]


def _atom_cases(tail):
    """Maps with a parametric atom: an exponential (a diode) and a saturation."""
    ex = PolynomialMap([0.7, 0.4], [1], -1.5, 1.5, tail=tail, atom="exp", atom_params=[2.5])
    ta = PolynomialMap([0.2, 0.3], [1], -1.5, 1.5, tail=tail, atom="tanh",
                       atom_params=[0.2, 0.4])
    fb = PolynomialMap([0.03, 0.05], [2], -1.0, 1.0, tail=tail, atom="tanh",
                       atom_params=[-0.1, 0.5])
    fe = PolynomialMap([0.04], [], -1.0, 1.0, tail=tail, atom="exp", atom_params=[-1.5])
    gm = PolynomialMap([1.5, -0.6, 0.4], [1], -2.0, 2.0, tail=tail, knots=[-0.5, 0.7],
                       knot_power=1, free_knots=True)
    lin = [-1.2, 0.5, 0.3, 0.2]
    return [
        (HammersteinOE(2, 2, 1, ex), np.r_[lin, ex.params, 0.1], 1),
        (WienerOE(2, 2, 1, ta), np.r_[lin, ta.params, 0.1], 1),
        (WienerHammersteinOE(LinearBlock(1, 1, 1), LinearBlock(2, 2, 0), ex),
         np.r_[-0.5, 1.0, ex.params, -1.2, 0.5, 0.3, 0.2, 0.1], 1),
        (FeedbackOE(2, 3, 0, 2, fb), np.r_[-1.2, 0.5, 0.3, 0.2, 0.1, 0.2, 0.05, fb.params,
                                          0.02], 1),
        (FeedbackOE(2, 3, 0, 2, fe), np.r_[-1.2, 0.5, 0.3, 0.2, 0.1, 0.2, 0.05, fe.params,
                                          0.02], 1),
        # an input map too: y driven by B g(u), g a free-knot piecewise-linear map of u
        (FeedbackOE(2, 3, 1, 2, fb, gmap=gm), np.r_[-1.2, 0.5, 0.3, 0.2, 0.1, 0.2, 0.05,
                                                    fb.params, gm.params, 0.02], 1),
    ]


@pytest.mark.parametrize("tail", TAILS)
def test_free_knot_and_atom_jacobians_are_exact(tail):
    rng = np.random.default_rng(3)
    u = 2.0 * rng.standard_normal(400)
    for S, th, _ in _free_knot_cases(tail) + _atom_cases(tail):
        assert S.ntheta == th.size
        y, J = S.simulate(th, u, sens=True)
        np.testing.assert_allclose(y, S.simulate(th, u))
        Jfd = _fd(S, th, u, h=1e-7)
        # a truncated power's knot derivative jumps where a sample sits at the knot (pwl);
        # with continuous samples none does: the columns agree like the others
        assert np.abs(J - Jfd).max() <= 1e-5 * np.abs(Jfd).max(), type(S).__name__
        assert np.all(np.isfinite(y))
        # the map the structure reports carries the knots of theta
        np.testing.assert_allclose(S.static_map(th).params, th[S.slices["coef"]])


@pytest.mark.parametrize("tail", TAILS)
def test_sensitivity_jacobians_are_exact(tail):
    rng = np.random.default_rng(0)
    u = 2.0 * rng.standard_normal(400)       # the map's argument leaves its range: tails used
    for S, th, nu in _cases(tail):
        U = np.column_stack([u, u ** 2]) if nu == 2 else u
        y, J = S.simulate(th, U, sens=True)
        np.testing.assert_allclose(y, S.simulate(th, U))
        Jfd = _fd(S, th, U)
        # central differences are accurate to ~1e-9 relative here; the sensitivities are exact
        assert np.abs(J - Jfd).max() <= 1e-6 * np.abs(Jfd).max(), type(S).__name__


def test_feedback_recursion_by_hand():
    fb = PolynomialMap([0.0, -0.5], [2, 3], -1.0, 1.0, tail="poly")
    S = FeedbackOE(2, 2, 1, 1, fb)
    th = np.r_[-1.2, 0.5, 0.3, 0.2, 1.0, 0.0, -0.5, 0.01]
    u = np.random.default_rng(1).standard_normal(200)
    y = np.zeros(200)
    for k in range(200):
        acc = 0.01
        for i, a in ((1, -1.2), (2, 0.5)):
            if k >= i:
                acc -= a * y[k - i]
        for j, b in ((1, 0.3), (2, 0.2)):
            if k >= j:
                acc += b * u[k - j]
        if k >= 1:
            acc += -0.5 * y[k - 1] ** 3
        y[k] = acc
    np.testing.assert_allclose(S.simulate(th, u), y, rtol=1e-12, atol=1e-14)


def test_a_diverging_feedback_run_stops_with_nan():
    fb = PolynomialMap([0.0, 5.0], [2, 3], -1.0, 1.0)
    S = FeedbackOE(1, 1, 1, 1, fb)
    y = S.simulate(np.r_[-0.9, 1.0, 1.0, 0.0, 5.0, 0.0], 3.0 * np.ones(300))
    assert np.isnan(y[-1]) and np.isfinite(y[0])


def test_initial_state_reproduces_a_continued_run():
    fm = PolynomialMap([1.0, 0.2, -0.3], [1, 2, 3], -2, 2)
    S = HammersteinOE(2, 2, 1, fm)
    th = np.r_[-1.2, 0.5, 0.3, 0.2, 1.0, 0.2, -0.3, 0.1]
    u = np.random.default_rng(2).standard_normal(300)
    import scipy.signal as sps
    (b, a), = S.linear_coefficients(th)
    v = fm(u)
    _, zf = sps.lfilter(b, a, v[:100], zi=np.zeros(S.nstate))
    np.testing.assert_allclose(S.simulate(th, u[100:], zf), S.simulate(th, u)[100:], atol=1e-12)


@pytest.mark.parametrize("tail", TAILS)
def test_poly_map_tails_and_derivative(tail):
    fm = PolynomialMap([0.5, -0.2, 1.0], [1, 2, 3], -1.0, 3.0, tail=tail)
    x = np.linspace(-4.0, 8.0, 301)
    f = fm(x)
    inside = (x >= -1.0) & (x <= 3.0)
    xi = (x - 1.0) / 2.0
    np.testing.assert_allclose(f[inside], (0.5 * xi - 0.2 * xi ** 2 + xi ** 3)[inside])
    h = 1e-6
    np.testing.assert_allclose(fm.derivative(x[::7] + 1e-3), (fm(x[::7] + 1e-3 + h)
                               - fm(x[::7] + 1e-3 - h)) / (2 * h), rtol=1e-6, atol=1e-6)
    assert np.all(np.isfinite(f))
    # continuous at the ends of the data range
    for end in (-1.0, 3.0):
        assert abs(fm(end + 1e-9) - fm(end - 1e-9)) < 1e-7
    if tail == "constant":
        assert fm(100.0) == pytest.approx(fm(3.0))
    if tail == "linear":
        assert fm(5.0) - fm(4.0) == pytest.approx(fm.derivative(3.0))


@pytest.mark.parametrize("tail", TAILS)
def test_feedback_kernel_map_equals_the_python_map(tail):
    """The compiled loop evaluates every map kind (knots, atoms, tails) as
    PolynomialMap.__call__ does: a feedback run against a plain loop over fm(y)."""
    maps = [PolynomialMap([0.03, -0.02, 0.09], [2, 3], -1.0, 1.0, tail=tail, knots=[0.1],
                          knot_power=1, free_knots=True),
            PolynomialMap([0.03, -0.02, 0.05, 0.04], [2, 3], -1.0, 1.0, tail=tail,
                          knots=[-0.2, 0.3], knot_power=3, free_knots=True),
            PolynomialMap([0.03, 0.05], [2], -1.0, 1.0, tail=tail, atom="tanh",
                          atom_params=[-0.1, 0.5]),
            PolynomialMap([0.04], [], -1.0, 1.0, tail=tail, atom="exp", atom_params=[-1.5])]
    # (a polynomial tail keeps the cubic and the exponential growing: a smaller input)
    u = (0.3 if tail == "poly" else 0.8) * np.random.default_rng(4).standard_normal(300)
    gm = PolynomialMap([1.0, 0.3], [1, 2], -2.0, 2.0, tail=tail)
    cases = [(fm, None) for fm in maps] + [(maps[0], gm)]
    for fm, g in cases:
        S = FeedbackOE(2, 2, 1, 1, fm, gmap=g)
        th = np.r_[-1.2, 0.5, 0.3, 0.2, 0.8, fm.params, [] if g is None else g.params, 0.01]
        gu = u if g is None else g(u)
        y = np.zeros(u.size)
        for k in range(u.size):
            acc = 0.01
            for i, a in ((1, -1.2), (2, 0.5)):
                if k >= i:
                    acc -= a * y[k - i]
            for j, b in ((1, 0.3), (2, 0.2)):
                if k >= j:
                    acc += b * gu[k - j]
                elif g is not None:
                    acc += b * g(np.zeros(1))[0]      # the zero state: u history zero
            # the zero state is a zero output history: f(0) is fed back at k = 0
            acc += 0.8 * fm(np.array([y[k - 1] if k >= 1 else 0.0]))[0]
            y[k] = acc
        assert np.all(np.isfinite(y)) and (tail == "poly" or np.abs(y).max() > 1.0)
        np.testing.assert_allclose(S.simulate(th, u), y, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("tail, slope_d", [("constant", 1.0), ("linear", 1.0), ("linear", -1.0)])
def test_feedback_stability_is_the_loop_at_the_tails_of_its_map(tail, slope_d):
    # y(k) = 1.01 y(k-1) + d f(y(k-1)), f = -0.1 y^3 on [-1, 1]: A alone is unstable
    # (root 1.01); the tail slope s = -0.3 holds the loop when d s < 0 (root 1.01 + d s)
    fm = PolynomialMap([0.0, -0.1], [2, 3], -1.0, 1.0, tail=tail)
    S = FeedbackOE(1, 1, 1, 1, fm)
    th = np.r_[-1.01, 0.0, slope_d, 0.0, -0.1, 0.0]
    root = 1.01 + slope_d * float(S.tail_slopes(th)[1])
    expected = tail == "linear" and abs(root) < 1.0
    assert S.stable(th) is expected
    # independent check: a run that starts far beyond the range returns only when stable
    y = S.simulate(th, np.zeros(3000), np.r_[50.0, 0.0])
    assert bool(np.isfinite(y[-1]) and abs(y[-1]) < 2.0) is expected


def test_feedback_tail_slopes_are_the_derivative_beyond_the_range():
    fm = PolynomialMap([0.3, 0.5], [2, 3], 1.0, 3.0, tail="linear")
    S = FeedbackOE(1, 1, 1, 1, fm)
    th = np.r_[-0.5, 1.0, 0.2, 0.3, 0.5, 0.0]
    h = 1e-4
    fd = [(fm(x + h) - fm(x - h)) / (2 * h) for x in (0.5, 3.5)]   # well inside the tails
    np.testing.assert_allclose(S.tail_slopes(th), fd, rtol=1e-6)
    S0 = FeedbackOE(1, 1, 1, 1, fm.__class__([0.3, 0.5], [2, 3], 1.0, 3.0, tail="constant"))
    np.testing.assert_array_equal(S0.tail_slopes(th), [0.0, 0.0])
