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

    # an exponential atom (its own continuation is exact), a cubic (the polynomial itself),
    # a ramp from a hinge (its tangent: the constant tail is wrong)
    exp_map = PolynomialMap([0.3, 2.0], [1], -2.0, 3.0, tail="linear", atom="exp",
                            atom_params=[4.0])
    cubic = PolynomialMap([1.0, 0.0, 0.5], [1, 2, 3], -1.0, 1.0, tail="linear")
    ramp = PolynomialMap([0.0, 1.0], [1], -1.0, 1.0, tail="poly", knots=[0.2], knot_power=1)
    for fm, best in ((exp_map, "poly"), (cubic, "poly")):
        ext = tail_extrapolation(fm)
        assert min(ext, key=ext.get) == best, ext
        assert ext[best] < 1e-6 * np.max(np.abs(fm(np.linspace(fm.lo, fm.hi, 50))))
        assert min(v for t, v in ext.items() if t != best) > 1e-3
    ext = tail_extrapolation(ramp)
    assert ext["linear"] < 1e-6 and ext["constant"] > 0.05
    # a feedback map: the linear term continues as itself (a nuisance column)
    ext = tail_extrapolation(cubic.with_coef([0.0, 0.0, 0.5]), nuisance=2)
    assert ext["poly"] < 1e-6
