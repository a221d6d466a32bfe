"""Chapters IV-V experiments, quick forms: the issue's done-when criteria."""

import numpy as np
import pytest

from retrocost.experiments import Context, get
from retrocost.experiments.runner import check_metrics

NOISE_FREE = ["mr-smd-impedance", "mr-rlc", "mr-parameter-estimation"]


@pytest.mark.parametrize("name", NOISE_FREE)
def test_noise_free_cases_meet_the_criteria(name):
    out = get(name)(Context(quick=True))
    m = check_metrics(name, out.metrics)
    assert m["param_rel_error"] < 0.05                               # issue 4: < 5 %
    assert m["y_rms_error_refined"] < 0.1 * m["y_rms_error_initial"]  # issue 4: < a tenth
    # the baseline ran on the same data and is reported beside the method
    assert m["param_rel_error_oe"] < 0.05
    assert out.figures


def test_noise_case_reports_spread():
    out = get("mr-noise")(Context(quick=True))
    m = check_metrics("mr-noise", out.metrics)
    for key in ("param_rel_error", "param_rel_error_oe", "y_rms_error_refined"):
        assert f"{key}_mean" in m and f"{key}_std" in m and f"{key}_max" in m
    assert m["runs"] >= 2
    assert m["y_rms_error_refined_mean"] < m["y_rms_error_initial"]
    assert np.isfinite(m["param_rel_error_mean"])
    assert set(out.figures) == {"bode_runs", "snr_spread"}
    assert set(out.tables) == {"table", "runs"}


def test_noise_runs_do_not_depend_on_how_they_are_spread():
    """map_runs: the same items give the same results serially and in any order."""
    from retrocost.experiments.ch04_model_refinement import _noise_run

    items = [(11, 20.0, 1500, False), (12, 20.0, 1500, False)]
    a = [_noise_run(i)["param_rel_error"] for i in items]
    b = [_noise_run(i)["param_rel_error"] for i in items[::-1]][::-1]
    assert a == b
