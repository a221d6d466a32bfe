"""Chapter VII studies: the polynomial map and the Markov-parameter error against m."""

import numpy as np
import pytest

from retrocost.experiments import Context, get
from retrocost.experiments import ch07_wiener_studies as E
from retrocost.systems.block_structured import block_mp, lsim_siso


def test_polynomial_map_is_the_least_squares_polynomial():
    rng = np.random.default_rng(0)
    s = rng.uniform(-2.0, 3.0, 400)
    y = 0.6 * s ** 3 - s + 0.2                     # a cubic: inside the 25th-order basis
    pm = E._polynomial_map(s, y, -2.0, 3.0)
    x = np.linspace(-2.0, 3.0, 50)
    np.testing.assert_allclose(pm(x), 0.6 * x ** 3 - x + 0.2, atol=1e-6)
    # independent: numpy's least-squares polynomial of the same degree in the same variable
    xi = (s - 0.5) / 2.5
    ref = np.polynomial.Polynomial.fit(xi, y, E.POLY_ORDER, domain=[-1, 1], window=[-1, 1])
    np.testing.assert_allclose(pm(x), ref((x - 0.5) / 2.5), atol=1e-6)


def test_markov_error_is_scale_free_and_can_fail():
    G = block_mp()
    h = lsim_siso(G, np.r_[1.0, np.zeros(E.N_MARKOV - 1)])
    b, a = np.r_[h[:1], h[1:]], np.ones(1)            # the exact FIR of the first Markov params
    assert E.markov_rel_rmse(3.0 * b, a, G) < 1e-12     # any scale of L is the same L
    assert E.markov_rel_rmse(-2.0 * b, a, G) < 1e-12
    wrong = np.r_[0.0, 0.0, h[1:-2]]                    # one sample late
    assert E.markov_rel_rmse(wrong, a, G) > 0.3
    assert np.isnan(E.markov_rel_rmse(np.zeros(3), a, G))


@pytest.mark.parametrize("name", ["wiener-polynomial-map",
                                  pytest.param("wiener-markov-vs-m", marks=pytest.mark.slow)])
def test_quick_forms(name):
    out = get(name)(Context(quick=True))
    assert out.figures and out.metrics
    if name == "wiener-markov-vs-m":
        assert out.metrics["markov_rmse_nonfinite"] == 0
        assert out.metrics["markov_rmse_median_m26"] < 0.05
    else:
        assert out.metrics["nl_rel_error_poly_cubic"] < 1e-6
        assert out.metrics["nl_rel_error_saturation"] < 0.05
