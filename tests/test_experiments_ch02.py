"""Chapter II experiments in their quick form: the issue's done-when criteria.

The bars follow the quick-form values measured for them (given beside each;
`_bars`: a 3x regression fails, rounding-level values have a floor).
"""

import pytest

from _bars import band, below
from retrocost.experiments import Context, get
from retrocost.experiments.runner import check_metrics

OPEN = ["ir-openloop-exact", "ir-openloop-superset", "ir-openloop-mismatch"]
ADAPTIVE = ["ir-adaptive-mp", "ir-adaptive-nmp", "ir-adaptive-noise", "ir-adaptive-nmp-delay"]


@pytest.fixture(scope="module")
def outcomes():
    return {name: get(name)(Context(quick=True)) for name in OPEN + ADAPTIVE}


@pytest.mark.parametrize("name", OPEN + ADAPTIVE)
def test_metrics_are_clean_and_a_table_is_drawn(outcomes, name):
    out = outcomes[name]
    check_metrics(name, out.metrics)
    assert "table" in out.tables
    assert "recon_rel_error_tail" in out.metrics


def test_openloop_exact_reconstructs(outcomes):
    m = outcomes["ir-openloop-exact"].metrics
    assert m["recon_rel_error_tail"] < 1e-6            # issue 3, done-when
    below(m, "recon_rel_error_tail", 5.2e-13, floor=1e-11)   # measured: rounding level
    assert m["fir_order"] == 6
    below(m, "fit_error", 1.9e-14, floor=1e-12)


@pytest.mark.parametrize("name", OPEN)
def test_the_order_2l_reproduces_the_dissertations_transient_peaks(outcomes, name):
    """Of ell = 1 .. 2l+4, ell = 2l gives the peak closest to the caption's (Figs. 2.3, 2.6, 2.9)."""
    m = outcomes[name].metrics
    assert m["order_closest_to_dissertation_peak"] == m["fir_order"]


def test_openloop_superset_and_mismatch(outcomes):
    sup = outcomes["ir-openloop-superset"].metrics
    mis = outcomes["ir-openloop-mismatch"].metrics
    assert sup["recon_rel_error_tail"] < 1e-6          # Omega is among the fitted frequencies
    below(sup, "recon_rel_error_tail", 1.6e-9)         # measured 1.6e-9 (cond(Phi) 3e6)
    below(mis, "fit_error", 5.0e-12, floor=1e-11)      # interpolates Omega-bar ...
    band(mis, "fit_error_input_freqs", 2.40)           # ... but not the input frequencies
    band(mis, "recon_rel_error_tail", 1.15)            # measured 1.15: the input is missed
    below(mis, "recon_rel_error_tail_min_over_order", 0.371)   # best order: still 37 %


def test_adaptive_cases_converge_and_baselines_are_reported(outcomes):
    nmp = outcomes["ir-adaptive-nmp"].metrics
    mp = outcomes["ir-adaptive-mp"].metrics
    assert nmp["recon_rel_error_tail"] < 0.05          # issue 3, done-when (noise-free)
    below(nmp, "recon_rel_error_tail", 8.9e-3)         # measured 8.9e-3
    below(nmp, "recon_rel_error_tail_rcir_delay", 3.1e-4)   # measured 3.1e-4
    assert nmp["diverged_gdm"] == 1                    # NMP: GDM's error dynamics hold the zero
    assert "recon_rel_error_tail_inversion" not in nmp  # refused for an NMP model
    assert nmp["nf_scan_margin_agrees"] == 1
    below(mp, "recon_rel_error_tail", 1.27e-2)         # measured 1.27e-2
    below(mp, "recon_rel_error_tail_rcir_delay", 1.8e-4)    # measured 1.8e-4
    below(mp, "recon_rel_error_tail_inversion", 6.2e-16, floor=1e-13)  # exact inverses
    below(mp, "recon_rel_error_tail_gdm", 6.6e-16, floor=1e-13)


def test_noise_spread_and_delay_study(outcomes):
    noise = outcomes["ir-adaptive-noise"].metrics
    nmp = outcomes["ir-adaptive-nmp"].metrics
    assert noise["runs"] >= 3
    # measured (3 runs, noise std 0.05): 0.043 +- 0.003 against 8.9e-3 noise-free, so the
    # noise, not the method, sets the error; the delayed variant halves it (0.017)
    below(noise, "recon_rel_error_tail", 0.043)
    assert noise["recon_rel_error_tail"] > 2 * nmp["recon_rel_error_tail"]
    below(noise, "recon_rel_error_tail_std", 0.0031)
    below(noise, "recon_rel_error_tail_rcir_delay", 0.0168)
    assert noise["recon_rel_error_tail_rcir_delay"] < noise["recon_rel_error_tail"]
    # the minimum-phase baselines filter the noise no better than the adaptive method
    band(noise, "mp_recon_rel_error_tail_gdm", 0.039)
    below(noise, "mp_recon_rel_error_tail", 0.034)
    assert noise["diverged_runs_gdm"] == noise["runs"]     # NMP: GDM diverges in every run
    delay = outcomes["ir-adaptive-nmp-delay"].metrics
    band(delay, "recon_rel_error_tail_delay0", 1.02)       # no delay: no inversion of the NMP
    below(delay, "recon_rel_error_tail_delay10", 0.030)
    below(delay, "recon_rel_error_tail_delay18", 2.0e-3)
    # the error falls like rho^-l, rho = 1.5 the NMP zero: slope -0.374 vs -ln 1.5 = -0.405
    assert abs(delay["log_error_slope_per_delay"] - delay["nmp_zero_slope"]) < 0.1
