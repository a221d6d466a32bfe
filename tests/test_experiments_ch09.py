"""Chapter IX experiments in their quick form, against the values measured for them.

The issue's criteria (tail RMS below 2 % of the command, disturbance below 5 %
of the open loop) hold with a wide margin; the bars here follow the measured
quick-form values (`_bars.below`: 2.5x), so a regression of 3x fails (e.g. the
forgetting factor applied twice raises rcac-mimo's tail error 7x).
"""

import pytest

from _bars import below
from retrocost.experiments import Context, get
from retrocost.experiments.runner import check_metrics

# z_rms_tail_rel measured in the quick form (seed 0)
COMMAND = {
    "rcac-siso-mp": 6.3e-17,      # exact to rounding: floor 1e-12
    "rcac-siso-nmp": 8.2e-4,
    "rcac-mimo": 3.0e-4,
}
# z_reduction (tail RMS / open loop) measured in the quick form (seed 0)
DISTURBANCE = {
    "rcac2-mp": 4.2e-4,
    "rcac2-nmp-eta75": 2.4e-5,
    "rcac2-nmp-h1342": 5.1e-6,
    "rcac2-mimo-2x2": 2.1e-4,
    "rcac2-mimo-1x2": 9.0e-6,
}


@pytest.mark.parametrize("name", COMMAND)
def test_command_following_converges(name):
    out = get(name)(Context(quick=True))
    m = check_metrics(name, out.metrics)
    assert m["z_rms_tail_rel"] < 0.02          # issue 2: below 2% of the command
    below(m, "z_rms_tail_rel", COMMAND[name], floor=1e-12)
    assert out.figures


@pytest.mark.parametrize("name", DISTURBANCE)
def test_disturbance_is_rejected(name):
    out = get(name)(Context(quick=True))
    m = check_metrics(name, out.metrics)
    assert m["z_reduction"] < 0.05, m          # tail RMS below 5% of the open loop
    below(m, "z_reduction", DISTURBANCE[name])
