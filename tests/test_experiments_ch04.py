"""Chapters IV-V experiments, quick forms: the issue's done-when criteria.

Beyond the criteria the bars follow the quick-form values measured for them
(`_bars`: a 3x regression fails).
"""

import numpy as np
import pytest

from _bars import below
from retrocost.experiments import Context, get
from retrocost.experiments.runner import check_metrics

# measured in the quick form: param_rel_error, y_rms_error_refined / y_rms_error_initial
NOISE_FREE = {
    "mr-smd-impedance": (1.5e-3, 2.4e-4),
    "mr-rlc": (1.3e-3, 3.6e-3),
    "mr-parameter-estimation": (1.4e-5, 1.4e-5),
}


@pytest.mark.parametrize("name", NOISE_FREE)
def test_noise_free_cases_meet_the_criteria(name):
    out = get(name)(Context(quick=True))
    m = check_metrics(name, out.metrics)
    assert m["param_rel_error"] < 0.05                               # issue 4: < 5 %
    assert m["y_rms_error_refined"] < 0.1 * m["y_rms_error_initial"]  # issue 4: < a tenth
    param, ratio = NOISE_FREE[name]
    below(m, "param_rel_error", param)
    below({"ratio": m["y_rms_error_refined"] / m["y_rms_error_initial"]}, "ratio", ratio)
    # the baseline ran on the same data and is reported beside the method (exact here)
    below(m, "param_rel_error_oe", 0.0, floor=1e-6)
    assert out.figures


def test_noise_case_reports_spread():
    out = get("mr-noise")(Context(quick=True))
    m = check_metrics("mr-noise", out.metrics)
    for key in ("param_rel_error", "param_rel_error_oe", "y_rms_error_refined"):
        assert f"{key}_mean" in m and f"{key}_std" in m and f"{key}_max" in m
    assert m["runs"] >= 2
    assert m["y_rms_error_refined_mean"] < m["y_rms_error_initial"]
    assert np.isfinite(m["param_rel_error_mean"])
    # measured over the 3 quick runs (SNR 20 dB): 1.6 % +- 1.0 %, output error 1.2e-3
    below(m, "param_rel_error_mean", 0.0158)
    below(m, "param_rel_error_max", 0.0267)
    below(m, "y_rms_error_refined_mean", 1.19e-3)
    below(m, "param_rel_error_oe_mean", 1.4e-3)
    assert set(out.figures) == {"bode_runs", "snr_spread"}
    assert set(out.tables) == {"table", "runs"}


def test_noise_runs_do_not_depend_on_how_they_are_spread():
    """map_runs: the same items give the same results serially and in any order."""
    from retrocost.experiments.ch04_model_refinement import _noise_run

    items = [(11, 20.0, 1500, False), (12, 20.0, 1500, False)]
    a = [_noise_run(i)["param_rel_error"] for i in items]
    b = [_noise_run(i)["param_rel_error"] for i in items[::-1]][::-1]
    assert a == b
