"""Chapter X experiments: the done-when claim, Dask == serial end to end, quick forms."""

import numpy as np
import pytest

from _bars import below
from retrocost.experiments import Context, get
from retrocost.experiments import ch10_missile as ch10
from retrocost.experiments.runner import check_metrics
from retrocost.montecarlo import dask_client, monte_carlo

TIMING = {"runs_per_second", "engagements_per_second", "seconds_mc", "seconds_cluster_start"}


def test_rcac_beats_the_autopilot_under_perturbed_aero_without_hurting_nominal():
    """Issue 9's done-when on the quick Monte Carlo size (50 runs, Table 10.1 draws)."""
    setup = ch10.MissileSetup()
    res = monte_carlo(ch10.mc_run, ch10.QUICK_RUNS, seed=0,
                      args=(setup, ("nominal", "perturbed"), ch10.Q_NOISE_DEG))
    miss = np.array(res.results)                     # (runs, 2 scenarios, [AP, RCAC])
    (nom_ap, nom_ap95), (nom_rc, nom_rc95) = (ch10.miss_stats(miss[:, 0, j]) for j in (0, 1))
    (per_ap, per_ap95), (per_rc, per_rc95) = (ch10.miss_stats(miss[:, 1, j]) for j in (0, 1))
    assert per_rc < per_ap and per_rc95 < per_ap95
    assert nom_rc <= 1.1 * nom_ap and nom_rc95 <= 1.1 * nom_ap95


@pytest.fixture(scope="module")
def scheduler():
    with dask_client(workers=2, processes=False) as client:
        yield client.scheduler.address


def test_missile_mc_serial_and_dask_give_the_same_metrics(scheduler):
    exp = get("missile-mc")
    serial = exp(Context(seed=3, quick=True, options={"runs": 3, "workers": 1}))
    dist = exp(Context(seed=3, quick=True, options={"runs": 3, "scheduler": scheduler}))
    ms, md = check_metrics("missile-mc", serial.metrics), check_metrics("missile-mc", dist.metrics)
    assert set(ms) == set(md)
    for key in set(ms) - TIMING - {"workers"}:
        assert ms[key] == md[key], key
    assert ms["workers"] == 1 and md["workers"] == 2
    for sc in ch10.SCENARIOS:
        for ctl in ch10.CONTROLLERS:
            assert f"miss_median_{ctl}_{sc}" in ms and f"miss_p95_{ctl}_{sc}" in ms
    assert ms["runs_per_second"] > 0
    assert {"cdf_scenarios", "fig10_9_qnoise", "trajectories",
            "accel_tracking"} <= set(serial.figures)


def test_missile_mc_reports_progress():
    seen = []
    ctx = Context(seed=1, quick=True, options={"runs": 2, "workers": 1},
                  progress=lambda d, t: seen.append((d, t)))
    get("missile-mc")(ctx)
    total = 2 * (1 + len(ch10.Q_NOISE_SWEEP_QUICK))
    assert seen[-1] == (total, total)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_missile_nominal_quick_and_the_oscillation_penalty():
    out = get("missile-nominal")(Context(quick=True, options={"runs": 3}))
    m = check_metrics("missile-nominal", out.metrics)
    # the penalty on the change of q calms the fin (Figs. 10.2 vs 10.4)
    assert m["fin_tv_rcac"] < m["fin_tv_rcac_nopenalty"]
    assert m["miss_rcac"] < m["miss_autopilot"]
    below(m, "miss_rcac", 0.0223)              # measured 0.022 m (autopilot: 0.32 m)
    below(m, "fin_tv_rcac", 1.28)              # measured 1.28 (without the penalty: 1.63)
    assert {"fig10_1_autopilot", "fig10_4_rcac_penalty",
            "fig10_5_theta_penalty"} <= set(out.figures)


def test_missile_perturbed_quick():
    out = get("missile-perturbed")(Context(quick=True, options={"runs": 2}))
    m = check_metrics("missile-perturbed", out.metrics)
    for name in list(ch10.PERTURBED_CZ) + list(ch10.PERTURBED_CM):
        assert f"miss_median_rcac_{name}" in m
    # the example engagement of Figs. 10.6-10.7 (Cz -> 0.7 Cz + 0.05)
    assert m["miss_rcac_example"] < m["miss_autopilot_example"]
    assert m["miss_autopilot_example"] > m["miss_autopilot_example_nominal_aero"]
    below(m, "miss_rcac_example", 0.064)       # measured 0.064 m (autopilot: 0.94 m)
    below(m, "miss_median_rcac", 0.0206)       # measured over the 2 quick runs


def test_unknown_scenario_is_an_error():
    with pytest.raises(ValueError, match="scenario"):
        ch10.scenario_setup(ch10.MissileSetup(), ch10.EXAMPLE_CASE, "nope")
