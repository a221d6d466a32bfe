"""Chapters III and VII experiments in their quick form: the issue's bars and honest reports.

Beyond the issue's bars (noise-free smooth maps below 5 %) the tests follow
the quick-form values measured for them (`_bars`: a 3x regression fails).
"""

import numpy as np
import pytest

from _bars import band, below
from retrocost.experiments import Context, get
from retrocost.experiments.runner import check_metrics

# measured in the quick form (seed 0): nl_rel_error, lin_rel_error, y_fit_percent
SMOOTH = {
    "hammerstein-saturation": (0.0127, 0.0070, 98.5),
    "hammerstein-deadzone": (0.0065, 0.0069, 93.6),
    "hammerstein-cubic": (0.0019, 0.0307, 96.6),
    "hammerstein-square": (0.0054, 0.0239, 97.4),
    "wiener-saturation": (0.0064, 0.0022, 99.2),
    "wiener-deadzone": (0.0044, 0.00056, 99.1),
    "wiener-cubic": (0.0016, 0.0028, 93.3),
}
DISCONTINUOUS = {"hammerstein-sign": (0.149, 85.2), "wiener-sign": (0.096, 45.7)}


def _baseline(name):
    return "_bai" if name.startswith("hammerstein") else "_pem"


@pytest.mark.parametrize("name", SMOOTH)
def test_smooth_cases_meet_the_bar(name):
    out = get(name)(Context(quick=True))
    m = check_metrics(name, out.metrics)
    assert m["nl_rel_error"] < 0.05            # issue 6: noise-free smooth maps below 5%
    assert m["y_fit_percent"] > 85
    nl, lin, fit = SMOOTH[name]
    below(m, "nl_rel_error", nl)
    below(m, "lin_rel_error", lin)
    below({"misfit": 100 - m["y_fit_percent"]}, "misfit", 100 - fit)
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
    nl, fit = DISCONTINUOUS[name]
    band(m, "nl_rel_error", nl, factor=1.5)     # measured 0.149 / 0.096
    below({"misfit": 100 - m["y_fit_percent"]}, "misfit", 100 - fit)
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
    # medians measured over the 2 quick runs (seed 0)
    measured = {"hammerstein-montecarlo": (0.0138, 0.0245), "wiener-montecarlo": (0.0116, 0.0060)}
    below(m, "nl_rel_error_median", measured[name][0])
    below(m, "lin_rel_error_median", measured[name][1])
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
