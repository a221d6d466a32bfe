"""Chapters III and VII experiments in their quick form: the issue's bars and honest reports."""

import numpy as np
import pytest

from retrocost.experiments import Context, get
from retrocost.experiments.runner import check_metrics

SMOOTH = ["hammerstein-saturation", "hammerstein-deadzone", "hammerstein-cubic",
          "hammerstein-square", "wiener-saturation", "wiener-deadzone", "wiener-cubic"]
DISCONTINUOUS = ["hammerstein-sign", "wiener-sign"]


def _baseline(name):
    return "_bai" if name.startswith("hammerstein") else "_pem"


@pytest.mark.parametrize("name", SMOOTH)
def test_smooth_cases_meet_the_bar(name):
    out = get(name)(Context(quick=True))
    m = check_metrics(name, out.metrics)
    assert m["nl_rel_error"] < 0.05            # issue 6: noise-free smooth maps below 5%
    assert m["y_fit_percent"] > 85
    b = _baseline(name)
    for key in ("nl_rel_error", "y_fit_percent", "lin_rel_error"):
        assert key + b in m                    # the baseline on the same data, side by side
    assert {"identified", "symmetry", "validation"} <= set(out.figures)
    assert "comparison" in out.tables


@pytest.mark.parametrize("name", DISCONTINUOUS)
def test_discontinuous_cases_are_reported(name):
    out = get(name)(Context(quick=True))
    m = check_metrics(name, out.metrics)
    # reported as measured; the jump is smeared over one knot interval, so not below 5%
    assert 0.05 < m["nl_rel_error"] < 1.0
    assert np.isfinite(m["y_fit_percent" + _baseline(name)])


@pytest.mark.parametrize("name, base", [("hammerstein-montecarlo", "_bai"),
                                        ("wiener-montecarlo", "_pem")])
def test_monte_carlo_reports_the_spread(name, base):
    out = get(name)(Context(quick=True, options={"runs": 2}))
    m = check_metrics(name, out.metrics)
    assert m["runs"] == 2
    for key in ("nl_rel_error", "y_fit_percent", "lin_rel_error"):
        for tag in ("", base):
            k = key + tag
            assert m[f"{k}_p10"] <= m[f"{k}_median"] <= m[f"{k}_p90"]
            assert m[f"{k}_nonfinite"] == 0
    assert {"spread", "maps"} <= set(out.figures)


def test_spread_metrics_against_numpy():
    from retrocost.experiments._common import spread_metrics
    v = np.array([0.3, 0.1, np.inf, 0.7, 0.2])
    m = spread_metrics("e", v)
    ok = v[np.isfinite(v)]
    assert m["e_nonfinite"] == 1
    assert m["e_median"] == np.median(ok) and m["e_max"] == 0.7 and m["e_min"] == 0.1
    assert m["e_p10"] == pytest.approx(np.percentile(ok, 10))
    assert m["e_p90"] == pytest.approx(np.percentile(ok, 90))
