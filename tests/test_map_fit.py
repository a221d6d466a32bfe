"""Stage (c): the map fitted to pairs, the tail chosen by the amplitude hold-out."""

import numpy as np

from retrocost.methods.identification.measured.map_fit import fit_map


def test_cubic_pairs_choose_the_polynomial_tail():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1.0, 1.0, 4000)
    v = 0.2 * x - 1.5 * x ** 3 + 0.01 * rng.standard_normal(x.size)
    fit = fit_map(x, v, [3, 5], lead=2, nuisance=2)
    assert fit.maps[3].tail == "poly" and fit.best_degree in (3, 5)
    # kept: the cubic; nuisance: the constant and the linear part
    m = fit.maps[3]
    np.testing.assert_allclose(m.coef[1] / m.half ** 3, -1.5, rtol=0.02)
    c0, c1 = fit.nuisance[3]
    assert abs(c1 / m.half - 0.2) < 0.02


def test_saturation_pairs_do_not_extrapolate_with_a_polynomial():
    rng = np.random.default_rng(1)
    x = rng.uniform(-3.0, 3.0, 4000)
    v = np.clip(x, -1.0, 1.0) + 0.01 * rng.standard_normal(x.size)
    fit = fit_map(x, v, [5], lead=1, nuisance=1)
    m = fit.maps[5]
    assert m.tail in ("constant", "linear")
    assert abs(m(np.array([6.0]))[0] + fit.nuisance[5][0]) < 2.0   # a polynomial would be huge
    table = {r["tail"]: r["extrapolation_rms"] for r in fit.table}
    assert table["poly"] > table[m.tail]


def test_tail_extrapolation_of_a_refined_map_prefers_the_continuation_of_its_shape():
    from retrocost.methods.identification.measured.map_fit import tail_extrapolation
    from retrocost.methods.identification.measured.poly_map import PolynomialMap

    # an exponential atom: its own continuation (the polynomial tail) is exact, the
    # tangent and the end value are not
    exp_map = PolynomialMap([0.3, 2.0], [1], -2.0, 3.0, tail="linear", atom="exp",
                            atom_params=[4.0])
    ext = tail_extrapolation(exp_map)
    assert min(ext, key=ext.get) == "poly", ext
    assert ext["poly"] < 1e-6 * np.max(np.abs(exp_map(np.linspace(-2.0, 3.0, 50))))
    assert min(ext["linear"], ext["constant"]) > 1e-3
    # a knot near the end (a corner the central part does not see): the test has evidence
    sat = PolynomialMap([0.0, 1.0, -1.0], [1], -1.0, 1.0, tail="poly", knots=[-0.95, 0.9],
                        knot_power=3)
    ext = tail_extrapolation(sat)
    assert set(ext) == {"poly", "linear", "constant"} and all(np.isfinite(list(ext.values())))
    # a polynomial, or a spline with every knot in the central part, reproduces itself by its
    # own continuation whatever the truth beyond: its polynomial tail is not tested, the
    # tangent and the end value are (a cubic keeps rising: the tangent is closer)
    cubic = PolynomialMap([1.0, 0.0, 0.5], [1, 2, 3], -1.0, 1.0, tail="constant")
    inner_knots = PolynomialMap([1.0, 0.0, 0.0, 0.3, -0.2], [1, 2, 3], -1.0, 1.0,
                                tail="constant", knots=[-0.3, 0.4])
    for fm in (cubic, inner_knots):
        ext = tail_extrapolation(fm)
        assert set(ext) == {"linear", "constant"} and ext["linear"] < ext["constant"], ext
