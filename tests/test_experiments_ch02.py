"""Chapter II experiments in their quick form: the issue's done-when criteria."""

import pytest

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
    assert m["fir_order"] == 6
    assert m["fit_error"] < 1e-10


@pytest.mark.parametrize("name", OPEN)
def test_the_order_2l_reproduces_the_dissertations_transient_peaks(outcomes, name):
    """Of ell = 1 .. 2l+4, ell = 2l gives the peak closest to the caption's (Figs. 2.3, 2.6, 2.9)."""
    m = outcomes[name].metrics
    assert m["order_closest_to_dissertation_peak"] == m["fir_order"]


def test_openloop_superset_and_mismatch(outcomes):
    sup = outcomes["ir-openloop-superset"].metrics
    mis = outcomes["ir-openloop-mismatch"].metrics
    assert sup["recon_rel_error_tail"] < 1e-6          # Omega is among the fitted frequencies
    assert mis["fit_error"] < 1e-9                     # interpolates Omega-bar ...
    assert mis["fit_error_input_freqs"] > 0.1          # ... but not the input frequencies
    assert mis["recon_rel_error_tail"] > 0.1


def test_adaptive_cases_converge_and_baselines_are_reported(outcomes):
    nmp = outcomes["ir-adaptive-nmp"].metrics
    mp = outcomes["ir-adaptive-mp"].metrics
    assert nmp["recon_rel_error_tail"] < 0.05          # issue 3, done-when (noise-free)
    assert nmp["recon_rel_error_tail_rcir_delay"] < 0.05
    assert nmp["diverged_gdm"] == 1                    # NMP: GDM's error dynamics hold the zero
    assert "recon_rel_error_tail_inversion" not in nmp  # refused for an NMP model
    assert nmp["nf_scan_margin_agrees"] == 1
    assert mp["recon_rel_error_tail"] < 0.05
    assert mp["recon_rel_error_tail_inversion"] < 1e-9  # MP, noise-free: exact inverses
    assert mp["recon_rel_error_tail_gdm"] < 1e-9


def test_noise_spread_and_delay_study(outcomes):
    noise = outcomes["ir-adaptive-noise"].metrics
    assert noise["runs"] >= 3
    assert 0 < noise["recon_rel_error_tail_std"] < noise["recon_rel_error_tail"]
    assert noise["mp_recon_rel_error_tail_gdm"] > 0
    delay = outcomes["ir-adaptive-nmp-delay"].metrics
    assert delay["recon_rel_error_tail_delay0"] > 0.5
    assert delay["recon_rel_error_tail_delay10"] < 0.1
