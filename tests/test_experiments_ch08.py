"""Chapter VIII experiments (quick form) and the Kalman baselines they use."""

import numpy as np
import pytest

import retrocost as rc
from _bars import below
from retrocost.experiments import Context, get
from retrocost.experiments import _estimation as est
from retrocost.experiments.runner import check_metrics

EXPERIMENTS = ["ase-smd-mp", "ase-smd-nmp", "ase-linkage-linear", "ase-linkage-nonlinear",
               "ase-vanderpol", "ase-model-error"]
# rmse_ase / rmse_openloop measured in the quick form (the issue's bar is 0.5)
MEASURED_RATIO = {"ase-smd-mp": 0.026, "ase-smd-nmp": 0.041, "ase-linkage-linear": 0.028,
                  "ase-linkage-nonlinear": 0.038, "ase-vanderpol": 0.082,
                  "ase-model-error": 0.040}


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_ase_beats_half_the_open_loop(name):
    """Issue 5: rmse_ase < 0.5 rmse_openloop in every experiment (quick form)."""
    out = get(name)(Context(quick=True))
    m = check_metrics(name, out.metrics)
    assert m["rmse_ase"] < 0.5 * m["rmse_openloop"], m
    below({"ratio": m["rmse_ase"] / m["rmse_openloop"]}, "ratio", MEASURED_RATIO[name])
    kalman = "kf" if name in ("ase-smd-mp", "ase-smd-nmp", "ase-linkage-linear",
                              "ase-model-error") else "ekf"
    for method in ("ase", kalman, "ukf", kalman + "_mistuned", "ukf_mistuned", "openloop"):
        assert f"rmse_{method}" in m
    assert {"states", "errors", "input"} <= set(out.figures)
    assert "rmse_table" in out.tables
    if name == "ase-model-error":
        # issue 5: under model error the adaptive estimator beats the mistuned KF
        assert m["rmse_ase"] < m["rmse_kf_mistuned"], m


# -- the baselines ---------------------------------------------------------------
def _kf_by_hand(F, H, Q, R, Y, x0, P0):
    """The Kalman filter from its equations (posterior x(k|k)), independent of filterpy."""
    x, P = x0.copy(), P0.copy()
    out = []
    for k, y in enumerate(Y):
        if k:
            x = F @ x
            P = F @ P @ F.T + Q
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T
        x = x + K @ (y - H @ x)
        P = (np.eye(len(x)) - K @ H) @ P
        out.append(x)
    return np.array(out)


@pytest.fixture
def linear_case(rng):
    G = rc.systems.dual_smd("nmp")
    A, B, C = (np.asarray(M) for M in (G.A, G.B, G.C))
    n = 150
    u = np.column_stack([np.sin(0.3 * np.arange(n)), 0.05 * rng.standard_normal(n)])
    X, Y = est.simulate_truth(lambda x, uk: A @ x + B @ uk, lambda x: C @ x, np.ones(4), u,
                              0.02, rng)
    Q = 0.01 * B @ B.T + 1e-6 * np.eye(4)
    R = np.array([[4e-4]])
    return G, A, C, Q, R, Y, np.zeros(4), 0.5 * np.eye(4)


def test_run_kf_is_the_kalman_filter(linear_case):
    G, A, C, Q, R, Y, x0, P0 = linear_case
    np.testing.assert_allclose(est.run_kf(A, C, Q, R, Y, x0, P0),
                               _kf_by_hand(A, C, Q, R, Y, x0, P0), rtol=1e-9, atol=1e-11)


def test_ekf_and_ukf_equal_the_kf_on_a_linear_model(linear_case):
    """On a linear model the EKF is the KF, and the unscented transform is exact."""
    G, A, C, Q, R, Y, x0, P0 = linear_case
    linear = rc.core.NonlinearModelCopy(lambda x, v, w: A @ x + np.asarray(G.B)[:, 0] * v[0],
                                        lambda x, w: C @ x, nx=4, nv=1, ny=1)
    kf = est.run_kf(A, C, Q, R, Y, x0, P0)
    # central-difference Jacobians of a linear map are exact to rounding (~1e-10 here)
    np.testing.assert_allclose(est.run_ekf(linear, Q, R, Y, x0, P0), kf, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(est.run_ukf(linear, Q, R, Y, x0, P0), kf, rtol=1e-8, atol=1e-10)


def test_rmse_and_open_loop():
    X = np.zeros((10, 3))
    E = np.ones((10, 3)) * np.arange(3)
    assert est.rmse_unmeasured(E, X, (1, 2)) == pytest.approx(np.sqrt((1 + 4) / 2))
    model = rc.core.LinearModelCopy(rc.systems.dual_smd("mp"), v_inputs=[0], w_inputs=[])
    ol = est.run_openloop(model, np.ones(4), 5)
    np.testing.assert_allclose(ol[3], np.linalg.matrix_power(model.A, 3) @ np.ones(4))
    h = est.harmonic(4, 0.5, [1.0, 2.0], [1.0, 0.5])
    t = np.arange(4) * 0.5
    np.testing.assert_allclose(h, np.sin(t) + 2 * np.sin(0.5 * t))


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_full_runs_meet_the_issue(name):
    """The full forms (the numbers in docs/ch08-state-estimation.md) meet the same bounds."""
    m = check_metrics(name, get(name)(Context()).metrics)
    assert m["rmse_ase"] < 0.5 * m["rmse_openloop"], m
    if name == "ase-model-error":
        assert m["rmse_ase"] < m["rmse_kf_mistuned"], m


@pytest.mark.slow
def test_estimator_benchmark_runs():
    """bench/estimators.py returns its flat dict (timings are for `retrocost bench`, not here)."""
    from retrocost.bench import estimators
    out = estimators.measure(quick=True)
    for key in ("ase_smd.step_us", "ase_smd.filterpy_kf_step_us", "ase_smd.kf_over_ase"):
        assert np.isfinite(out[key]) and out[key] > 0
