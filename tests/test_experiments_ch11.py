"""Chapter XI experiments meet the issue's criteria in their quick form.

Beyond the issue's criteria the bars follow the quick-form values measured for
them (`_bars`: 2.5x), so a regression of 3x fails.
"""

import numpy as np
import pytest

from _bars import below
from retrocost.experiments import Context, get
from retrocost.experiments._common import step_response_metrics
from retrocost.experiments.runner import check_metrics

NAMES = ["pid-siso", "pid-saturation", "pid-mimo", "pid-plant-change"]
METHODS = ["adaptive", "pid", "pid_aw"]
PER_METHOD = ["z_rms_tail", "overshoot_percent", "settling_steps", "u_max"]
# z_rms_tail_rel_adaptive measured in the quick form (seed 0)
MEASURED_Z = {"pid-siso": 2.6e-5, "pid-saturation": 1.0e-5, "pid-mimo": 3.1e-12,
              "pid-plant-change": 2.5e-6}


@pytest.fixture(scope="module")
def outcomes():
    return {name: get(name)(Context(quick=True)) for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_metrics_and_figures(outcomes, name):
    out = outcomes[name]
    m = check_metrics(name, out.metrics)
    for metric in PER_METHOD:
        for method in METHODS:
            assert f"{metric}_{method}" in m
    assert {"responses", "gains"} <= set(out.figures)
    # converges: tail RMS below 2% of the command (issue 7), and as well as measured
    assert m["z_rms_tail_rel_adaptive"] < 0.02, m
    below(m, "z_rms_tail_rel_adaptive", MEASURED_Z[name], floor=1e-10)


def test_no_windup_under_saturation(outcomes):
    m = outcomes["pid-saturation"].metrics
    assert m["sat_fraction_adaptive"] > 0                   # the limits are active for it too
    assert m["overshoot_percent_adaptive"] <= m["overshoot_percent_pid"]
    assert m["u_max_adaptive"] < m["u_max_pid"]            # its internal u does not run away
    below(m, "overshoot_percent_adaptive", 10.1)           # measured 10.1 % (fixed PID: 29 %)
    below(m, "u_max_adaptive", 1.19)                       # measured 1.19 (fixed PID: 15.0)


def test_recovers_after_plant_change(outcomes):
    m = outcomes["pid-plant-change"].metrics
    assert m["z_rms_tail_rel_adaptive"] < 0.02
    assert m["overshoot_percent_after_adaptive"] < m["overshoot_percent_after_pid"]
    below(m, "overshoot_percent_after_adaptive", 4.5)      # measured 4.5 % (fixed PID: 60 %)


def test_step_response_metrics_closed_form():
    # y approaches each level as 1 - (-0.5)^k: overshoot 50 % at k = 1, then
    # |y - r| = 0.5^k |delta|, inside a 2 % band from k = 6 on (0.5^6 = 1.6 %)
    n = 40
    r = np.r_[np.ones(n), 3.0 * np.ones(n)]
    k = np.arange(n)
    y = np.r_[1 - (-0.5) ** (k + 0), 1 + 2 * (1 - (-0.5) ** (k + 0))]
    m = step_response_metrics(y, r)
    assert m["nsteps_command"] == 2
    assert m["overshoot_percent"] == pytest.approx(50.0)
    assert m["settling_steps"] == 6
    assert step_response_metrics(y, r, start=n)["nsteps_command"] == 1
