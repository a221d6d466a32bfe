"""Baselines: direct inversion and the Gillijns-De Moor filter, against closed forms and Monte Carlo."""

import control as ct
import numpy as np
import pytest

import retrocost as rc
from retrocost.errors import DivergenceWarning
from retrocost import systems


def outputs(G, u):
    return ct.forced_response(G, T=np.arange(len(u)), U=u).outputs


def test_direct_inversion_recovers_the_input_of_an_mp_model(rng):
    for G, d in ((systems.ch2_mp(), 1), (systems.mp_siso(), 2)):
        inv = rc.DirectInversion(G)
        assert inv.delay == d
        u = rng.standard_normal(200)
        res = inv.run(outputs(G, u))
        np.testing.assert_allclose(res.u_hat[d:, 0], u[:-d], atol=1e-10)
        np.testing.assert_array_equal(res.u_hat[:d], 0.0)


def test_direct_inversion_with_feedthrough_is_eq_1_4():
    """D nonsingular (seed eqs. 1.4-1.6): delay 0 and xhat+ = (A - B D^-1 C) xhat + B D^-1 y."""
    A, B, C, D = 0.5, 1.0, 1.0, 2.0
    inv = rc.DirectInversion(ct.ss(A, B, C, D, dt=True))
    assert inv.delay == 0
    np.testing.assert_allclose(inv.Acl, [[A - B * C / D]])
    rng = np.random.default_rng(0)
    u = rng.standard_normal(50)
    y = ct.forced_response(ct.ss(A, B, C, D, dt=True), T=np.arange(50), U=u).outputs
    np.testing.assert_allclose(inv.run(y).u_hat[:, 0], u, atol=1e-12)


def test_direct_inversion_refuses_nmp_and_degenerate_models():
    with pytest.raises(ValueError, match="`sys`.*minimum phase"):
        rc.DirectInversion(systems.ch2_nmp())
    with pytest.raises(ValueError, match="`sys`"):
        rc.DirectInversion(ct.ss(np.eye(2) * 0.5, np.zeros((2, 1)), [[1.0, 0.0]], 0, dt=True))
    with pytest.raises(ValueError, match="discrete-time"):
        rc.DirectInversion(ct.tf([1], [1, 1]))


def test_gdm_is_the_delayed_inverse_for_square_relative_degree_one(rng):
    """For square C B, L = B (C B)^-1: the GDM estimate equals direct inversion, for any R, Q.

    (With P0 = 0 both trust x0 at k = 0; otherwise GDM also updates x(0|0) with y(0).)
    """
    G = systems.ch2_mp()
    y = outputs(G, rng.standard_normal(150)) + 0.1 * rng.standard_normal(150)
    a = rc.GillijnsDeMoorFilter(G, Q=0.3, R=2.0, P0=0.0).run(y)
    b = rc.DirectInversion(G).run(y)
    np.testing.assert_allclose(a.u_hat[1:], b.u_hat[1:], rtol=1e-9, atol=1e-9)


def test_gdm_refuses_feedthrough_and_relative_degree_two():
    with pytest.raises(ValueError, match="feedthrough"):
        rc.GillijnsDeMoorFilter(ct.ss(0.5, 1.0, 1.0, 1.0, dt=True))
    with pytest.raises(ValueError, match="full column rank"):
        rc.GillijnsDeMoorFilter(systems.mp_siso())           # C B = 0
    with pytest.raises(ValueError, match="`R`"):
        rc.GillijnsDeMoorFilter(systems.ch2_mp(), R=0.0)


def test_gdm_diverges_on_the_nmp_seed_plant():
    """Its error dynamics contain the zero at 1.5: rounding grows like 1.5^k."""
    G = systems.ch2_nmp()
    k = np.arange(200)
    u = np.sin(0.7 * k)
    with pytest.warns(DivergenceWarning, match="diverged at sample"):
        res = rc.GillijnsDeMoorFilter(G, R=1e-6).run(outputs(G, u))
    k = res.diverged_at                  # the run stops where |estimate| passes the run bound
    assert k is not None and 100 < k < 200 and np.all(np.isnan(res.u_hat[k:]))
    e = np.abs(res.u_hat[1:k, 0] - u[:k - 1])
    assert e[:20].max() < 1e-10 and e[-5:].min() > 1.0


# --- a non-square noisy system: unbiasedness and minimum variance ---------------------------
A2 = np.array([[0.5, 0.2], [0.0, 0.3]])
B2 = np.array([[1.0], [0.5]])
C2 = np.eye(2)
Q2 = 0.01 * np.eye(2)
R2 = np.diag([0.04, 0.09])
P02 = 0.1 * np.eye(2)


def test_gdm_is_unbiased_with_the_covariance_it_reports():
    """Monte Carlo over 400 runs: mean error ~ 0 and sample covariance ~ Pd, P (GDM 2007, Thm.)."""
    G = (A2, B2, C2, np.zeros((2, 1)))
    rng = np.random.default_rng(7)
    runs, K = 400, 12
    d_true = np.sin(0.8 * np.arange(K)) + 2.0          # an arbitrary, non-random input
    ed, ex = [], []
    est = rc.GillijnsDeMoorFilter(G, Q=Q2, R=R2, P0=P02, x0=[1.0, -1.0])
    LP, LR, LQ = (np.linalg.cholesky(M) for M in (P02, R2, Q2))
    noise = rng.standard_normal((runs, 2 * K + 1, 2))
    for r in range(runs):
        x = np.array([1.0, -1.0]) + LP @ noise[r, 0]
        est.reset()
        for k in range(K):
            y = C2 @ x + LR @ noise[r, 2 * k + 1]
            d_hat = est.step(y)
            if k == K - 1:
                ed.append(d_hat[0] - d_true[k - 1])
                ex.append(est.x - x)
            x = A2 @ x + B2[:, 0] * d_true[k] + LQ @ noise[r, 2 * k + 2]
    ed, ex = np.array(ed), np.array(ex)
    Pd, P = est.Pd[0, 0], est.P
    # mean within 4 standard errors; variance within 4 standard errors of a chi-square
    assert abs(ed.mean()) < 4 * np.sqrt(Pd / runs)
    assert abs(ed.var(ddof=1) / Pd - 1) < 4 * np.sqrt(2 / runs)
    assert np.all(np.abs(ex.mean(axis=0)) < 4 * np.sqrt(np.diag(P) / runs))
    np.testing.assert_allclose(np.diag(np.cov(ex.T)) / np.diag(P), 1.0,
                               atol=4 * np.sqrt(2 / runs))


def test_gdm_weighting_is_gauss_markov():
    """Pd = (F' Rt^-1 F)^-1, below F^+ Rt F^+' of the unweighted left inverse (Gauss-Markov)."""
    G = (A2, B2, C2, np.zeros((2, 1)))
    est = rc.GillijnsDeMoorFilter(G, Q=Q2, R=R2, P0=P02)
    est.step([0.1, -0.2])                     # k = 0: the Kalman update of x(0), no input
    assert np.all(est.Pd == 0.0)
    for y in np.random.default_rng(3).standard_normal((5, 2)):
        Pp = est.Pp.copy()
        est.step(y)
        Rt = C2 @ Pp @ C2.T + R2
        F = C2 @ B2
        Fp = np.linalg.pinv(F)
        np.testing.assert_allclose(est.Pd, np.linalg.inv(F.T @ np.linalg.solve(Rt, F)),
                                   rtol=1e-12)
        assert est.Pd[0, 0] < (Fp @ Rt @ Fp.T)[0, 0]


def test_gdm_state_gain_minimizes_the_trace(rng):
    """Among unbiased gains L = B M + K (I - F M), the filter's K gives the smallest trace P."""
    G = (A2, B2, C2, np.zeros((2, 1)))
    est = rc.GillijnsDeMoorFilter(G, Q=Q2, R=R2, P0=P02)
    est.step([0.3, 0.1])
    Pp = est.Pp.copy()
    est.step([0.2, -0.4])
    F = C2 @ B2
    Rt = C2 @ Pp @ C2.T + R2
    M = np.linalg.solve(F.T @ np.linalg.solve(Rt, F), np.linalg.solve(Rt, F).T)

    def cov(K):                       # error covariance of x(k|k) for the gain K
        L = B2 @ M + K @ (np.eye(2) - F @ M)
        return Pp - L @ C2 @ Pp - Pp @ C2.T @ L.T + L @ Rt @ L.T

    K_opt = Pp @ C2.T @ np.linalg.inv(Rt)
    np.testing.assert_allclose(est.P, cov(K_opt), rtol=1e-12, atol=1e-15)
    for _ in range(50):
        K = K_opt + 0.3 * rng.standard_normal((2, 2))
        assert np.trace(cov(K)) >= np.trace(est.P) - 1e-15
