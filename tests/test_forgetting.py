"""Trace-bounded (variable-rate) forgetting: the engine option ``forgetting="bounded"``.

Update k discounts the past by lam_k, the smallest value in [lam, 1] with
trace(P / lam_k) <= trace_max. theta is then the exact minimizer of J_k with
the weights lam^(k-i) replaced by lam_(i+1) ... lam_k (checked against a dense
solve at every step), trace(P) never exceeds trace_max, and without excitation
P stops growing where constant forgetting winds it up geometrically.
"""

import numpy as np
import pytest

import retrocost as rc
from _helpers import (Phi_reference, assert_close_to_rounding, batch_theta_weighted,
                      phi_reference, random_spd)
from protocol import protocol_suite
from retrocost import systems


def weighted_batch_theta(Nf, Phis, z, ua, Rz, Ru, Rtheta, theta0, lams, k):
    """Minimizer of J_k with per-step forgetting factors lams[0..k-1] (dense solve).

    Term i (0-based sample i, step i+1) has weight prod(lams[i+1:k]); the prior
    prod(lams[:k]). Built from the definitions (ALGORITHMS.md), not the kernels.
    """
    return batch_theta_weighted(Nf, Phis, z, ua, Rz, Ru, Rtheta, theta0, lams, k)


@pytest.mark.parametrize("lz, lu, nf, nc, integrator", [(1, 1, 2, 2, True), (2, 2, 1, 2, False)])
def test_bounded_forgetting_is_the_exact_minimizer_with_its_weights(rng, lz, lu, nf, nc,
                                                                    integrator):
    Nf = rng.standard_normal((nf, lz, lu))
    lphi = nc * (lu + lz) + (lz if integrator else 0)
    lt = lu * lphi
    Rz, Ru, Rtheta = random_spd(rng, lz), random_spd(rng, lu, 0.2), random_spd(rng, lt)
    theta0 = 0.1 * rng.standard_normal(lt)
    trace_max = 1.5 * np.trace(np.linalg.inv(Rtheta))
    ctl = rc.RCAC(nc, Nf, integrator=integrator, Rz=Rz, Ru=Ru, Rtheta=Rtheta, theta0=theta0,
                  lam=0.8, forgetting="bounded", trace_max=trace_max)
    n = 40
    # weak, then strong, then no excitation: lam_k moves between lam and 1
    scale = np.concatenate([np.full(12, 1e-3), np.ones(14), np.zeros(14)])
    z = scale[:, None] * rng.standard_normal((n, lz))
    u = np.zeros((n, lu))
    thetas = np.zeros((n, lt))
    lams = np.zeros(n)
    for k in range(n):
        u[k] = ctl.step(z[k])
        thetas[k] = ctl.theta
        lams[k] = ctl.lam_k
        assert np.trace(ctl.P) <= trace_max * (1 + 1e-12)
        assert np.array_equal(ctl.P, ctl.P.T)
    assert lams.min() == pytest.approx(0.8) and lams.max() > 0.99   # both regimes visited
    Phis = np.array([Phi_reference(phi_reference(k, u, z, z, nc, 1, integrator), lu)
                     for k in range(n)])
    for k in range(1, n + 1):
        expected, cond = weighted_batch_theta(Nf, Phis, z, u, Rz, Ru, Rtheta, theta0, lams, k)
        assert_close_to_rounding(thetas[k - 1], expected, cond, f"step {k}")


def test_lam_k_follows_its_definition(rng):
    """lam_k = min(1, max(lam, trace(P_before) / trace_max)), P_before the previous P."""
    ctl = rc.RCAC(2, [1.0, 0.5], lam=0.9, forgetting="bounded", trace_max=12.0, Rtheta=0.5)
    for k in range(80):
        tr_before = np.trace(ctl.P)
        ctl.step(rng.standard_normal() * (1.0 if k < 30 else 0.0))
        assert ctl.lam_k == pytest.approx(min(1.0, max(0.9, tr_before / 12.0)), rel=1e-15)


def test_without_excitation_P_stops_at_the_bound():
    """z = 0: constant forgetting gives P = P0 / lam^k; bounded stops at trace_max."""
    n, lam = 400, 0.97
    const = rc.RCAC(2, [1.0], lam=lam)
    bounded = rc.RCAC(2, [1.0], lam=lam, forgetting="bounded", trace_max=40.0)
    for _ in range(n):
        const.step(0.0)
        bounded.step(0.0)
    lt = const.ltheta
    np.testing.assert_allclose(const.P, np.eye(lt) * lam ** -n, rtol=1e-12)
    np.testing.assert_allclose(np.trace(bounded.P), 40.0, rtol=1e-12)
    np.testing.assert_allclose(bounded.P, np.eye(lt) * 40.0 / lt, rtol=1e-12)
    assert bounded.lam_k == 1.0


def test_default_bound_is_the_initial_trace():
    ctl = rc.RCAC(2, [1.0], lam=0.9, Rtheta=4.0, forgetting="bounded")
    for _ in range(50):
        ctl.step(0.0)
    np.testing.assert_array_equal(ctl.P, 0.25 * np.eye(ctl.ltheta))


def test_a_bound_never_reached_changes_nothing(rng):
    """With trace_max far above trace(P), lam_k = lam: the constant scheme bit for bit."""
    kw = dict(integrator=True, lam=0.98, Ru=0.1)
    a = rc.RCAC(3, [1.0, -0.4], **kw)
    b = rc.RCAC(3, [1.0, -0.4], forgetting="bounded", trace_max=1e12, **kw)
    for _ in range(200):
        z = rng.standard_normal()
        np.testing.assert_array_equal(a.step(z), b.step(z))
    np.testing.assert_array_equal(a.P, b.P)


def test_long_run_without_excitation_keeps_P_bounded_and_definite():
    """A quick form of the soak (`retrocost bench --soak`): a regulated loop at rest.

    The loop settles after a step command; afterwards z decays to zero and
    constant forgetting would wind P up (overflow near k = ln(realmax / tr P0) /
    -ln(lam)); bounded forgetting keeps P symmetric, definite and bounded.
    """
    G = systems.mp_siso()
    ctl = rc.RCAC(4, rc.markov_parameters(G, 2), integrator=True, lam=0.99,
                  forgetting="bounded", trace_max=100.0)
    r = np.zeros(6000)
    r[:500] = 1.0
    rc.simulate(G, ctl, r)
    P = ctl.P
    assert np.all(np.isfinite(P)) and np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.trace(P) <= 100.0 * (1 + 1e-12)


@pytest.mark.parametrize("kw, name", [
    (dict(forgetting="fast"), "forgetting"),
    (dict(forgetting=None), "forgetting"),
    (dict(trace_max=10.0), "trace_max"),
    (dict(forgetting="bounded", trace_max=-1.0), "trace_max"),
    (dict(forgetting="bounded", trace_max=np.inf), "trace_max"),
])
def test_bad_forgetting_settings(kw, name):
    with pytest.raises(ValueError, match=f"`{name}`"):
        rc.RCAC(2, [1.0], **kw)


def test_forgetting_settings_are_parameters():
    ctl = rc.RCAC(2, [1.0], lam=0.9, forgetting="bounded", trace_max=3.0)
    assert ctl.get_params()["forgetting"] == "bounded"
    assert ctl.clone().trace_max == 3.0
    assert "forgetting='bounded'" in repr(ctl)


test_protocol_bounded = protocol_suite({
    "RCAC-bounded": (lambda: rc.RCAC(2, [1.0, -0.5], integrator=True, lam=0.9,
                                     forgetting="bounded", trace_max=8.0),
                     lambda: [dict(z=np.sin(0.3 * k)) for k in range(30)]),
})
