"""TwoStepRCAC against an independent recomputation of both steps, every step.

Step 1 (optimized past controls) is recomputed from its closed form,
Uhat* = (Hbar' Hbar + eta I)^+ Hbar' (Hbar U - Z), from the recorded signals;
step 2 (the fit of theta) by a dense least-squares solve of the cumulative
(``fit="rls"``, forgetting lam, prior lam^n (theta - theta0)' Rtheta (theta -
theta0)) or windowed (``fit="batch"``, prior (theta - theta0)' Rtheta (theta -
theta0)) cost over the fitting rows Phi(k - i_j) theta = uhat_j of the fitted
delays. Several Markov blocks, both stackings, MIMO blocks, a nonzero prior mean
and a full Rtheta: a fit that uses fewer delays than asked for, or a prior
without its Rtheta factor, fails here.
"""

import numpy as np
import pytest

import retrocost as rc
from _helpers import Phi_reference, phi_reference, random_spd

N = 30


def _drive(ctl, z):
    n = z.shape[0]
    u = np.zeros((n, ctl.lu))
    thetas = np.zeros((n, ctl.ltheta))
    uhats = np.zeros((n,) + ctl.Uhat.shape)
    for k in range(n):
        u[k] = ctl.step(z[k])
        thetas[k] = ctl.theta
        uhats[k] = ctl.Uhat
    return u, thetas, uhats


def _past(a, k, i):
    """a(k - i), zero before the start."""
    return a[k - i] if k - i >= 0 else np.zeros(a.shape[1])


def reference(blocks, delays, stack, eta0, fit, fit_delays, window, nc, k0, integrator,
              Rtheta, theta0, lam, hold, z, u):
    """(theta after each step, Uhat after each step) recomputed from the definitions."""
    s, lz, lu = blocks.shape
    n = z.shape[0]
    Phis = np.array([Phi_reference(phi_reference(k, u, z, z, nc, k0, integrator), lu)
                     for k in range(n)])
    lt = Phis.shape[2]
    d = list(delays)
    dmax = max(d)
    if stack == "performance":
        fitted = [d.index(dmax)]
    elif fit_delays == "all":
        fitted = list(range(s))
    elif fit_delays == "newest":
        fitted = [d.index(min(d))]
    else:
        fitted = [d.index(x) for x in fit_delays]
    rows_per_step, uhats = [], []
    for k in range(n):
        eta = eta0 * float(z[k] @ z[k])
        if stack == "controls":
            H = np.hstack(list(blocks))                          # lz x s lu
            U = np.concatenate([_past(u, k, i) for i in d])
            Z = z[k]
        else:
            H = np.vstack(list(blocks))                          # s lz x lu
            U = _past(u, k, dmax)
            Z = np.concatenate([_past(z, k, dmax - i) for i in d])
        # minimum-norm solution when eta = 0 leaves it underdetermined (pinv(H'H) H' = pinv(H))
        sol = np.linalg.pinv(H.T @ H + eta * np.eye(H.shape[1])) @ (H.T @ (H @ U - Z))
        if stack == "controls":
            Uhat = sol.reshape(s, lu)
        else:
            Uhat = np.zeros((s, lu))
            Uhat[fitted[0]] = sol
        uhats.append(Uhat)
        Phi_at = [Phis[k - d[j]] if k - d[j] >= 0 else np.zeros((lu, lt)) for j in fitted]
        X = np.vstack(Phi_at)
        t = np.concatenate([Uhat[j] for j in fitted])
        rows_per_step.append((X, t))
    thetas = []
    for k in range(n):
        steps = [i for i in range(hold, k + 1)]
        if fit == "batch":
            if not steps:
                thetas.append(theta0.copy())
                continue
            rows = [r for i in steps for r in zip(*rows_per_step[i])][-window * len(fitted):]
            A = np.vstack([np.array([r[0] for r in rows]), np.linalg.cholesky(Rtheta).T])
            b = np.concatenate([np.array([r[1] for r in rows]),
                                np.linalg.cholesky(Rtheta).T @ theta0])
            thetas.append(np.linalg.lstsq(A, b, rcond=None)[0])
            continue
        Hm = lam ** len(steps) * Rtheta
        g = lam ** len(steps) * Rtheta @ theta0
        for i in steps:
            X, t = rows_per_step[i]
            w = lam ** (k - i)
            Hm = Hm + w * X.T @ X
            g = g + w * X.T @ t
        thetas.append(np.linalg.solve(Hm, g))
    return np.array(thetas), np.array(uhats), Phis


CASES = [
    # blocks (s, lz, lu), delays, stack, fit, fit_delays, k0, integrator, eta0, hold
    ((3, 1, 1), [3, 2, 1], "controls", "rls", "all", 1, False, 0.5, 0),
    ((3, 1, 1), [3, 2, 1], "controls", "rls", "newest", 1, True, 0.0, 2),
    ((3, 1, 1), [1, 4, 2], "controls", "rls", [4, 1], 0, False, 1.0, 0),
    ((2, 2, 2), [2, 1], "controls", "rls", "all", 1, True, 0.3, 1),
    ((3, 1, 1), [3, 2, 1], "controls", "batch", "all", 1, False, 0.5, 0),
    ((2, 2, 1), [2, 1], "controls", "batch", "newest", 0, True, 0.2, 3),
    ((3, 1, 1), [3, 2, 1], "performance", "rls", "all", 1, False, 0.5, 0),
    ((2, 1, 2), [1, 3], "performance", "rls", "all", 1, True, 0.0, 2),
    ((3, 1, 1), [3, 2, 1], "performance", "batch", "all", 0, False, 1.0, 0),
]


@pytest.mark.parametrize("shape, delays, stack, fit, fit_delays, k0, integrator, eta0, hold",
                         CASES)
def test_two_step_fit_equals_its_definition(rng, shape, delays, stack, fit, fit_delays, k0,
                                            integrator, eta0, hold):
    s, lz, lu = shape
    blocks = rng.standard_normal(shape)
    nc, lam, window = 2, 0.93, 6
    lt = lu * (nc * (lu + lz) + (lz if integrator else 0))
    Rtheta = random_spd(rng, lt, 2.0)
    theta0 = 0.3 * rng.standard_normal(lt)
    ctl = rc.TwoStepRCAC(nc, blocks, delays=delays, stack=stack, eta0=eta0, fit=fit,
                         fit_delays=fit_delays, window=window, k0=k0, integrator=integrator,
                         Rtheta=Rtheta, theta0=theta0, lam=lam, hold=hold)
    assert ctl.ltheta == lt
    z = rng.standard_normal((N, lz))
    u, thetas, uhats = _drive(ctl, z)
    ref_theta, ref_uhat, Phis = reference(blocks, delays, stack, eta0, fit, fit_delays, window,
                                          nc, k0, integrator, Rtheta, theta0, lam, hold, z, u)
    np.testing.assert_allclose(uhats, ref_uhat, rtol=1e-9, atol=1e-10)
    for k in range(N):
        np.testing.assert_allclose(thetas[k], ref_theta[k], rtol=1e-8, atol=1e-9,
                                   err_msg=f"theta after step {k}")
        np.testing.assert_allclose(u[k], Phis[k] @ thetas[k], rtol=1e-10, atol=1e-12)


def test_the_prior_matters_in_this_test(rng):
    """The cases above are sensitive to the prior: without Rtheta's factor theta differs."""
    blocks = rng.standard_normal((3, 1, 1))
    lt = 4
    Rtheta = random_spd(rng, lt, 2.0)
    theta0 = 0.3 * rng.standard_normal(lt)
    make = lambda R: rc.TwoStepRCAC(2, blocks, fit="batch", window=6, Rtheta=R,  # noqa: E731
                                    theta0=theta0, eta0=0.5)
    z = rng.standard_normal((N, 1))
    a = _drive(make(Rtheta), z)[1]
    b = _drive(make(np.eye(lt)), z)[1]
    assert np.max(np.abs(a - b)) > 1e-3


def test_fitting_all_delays_differs_from_the_newest(rng):
    blocks = rng.standard_normal((3, 1, 1))
    z = rng.standard_normal((N, 1))
    all_ = _drive(rc.TwoStepRCAC(2, blocks, eta0=0.5, fit_delays="all"), z)[1]
    new = _drive(rc.TwoStepRCAC(2, blocks, eta0=0.5, fit_delays="newest"), z)[1]
    assert np.max(np.abs(all_ - new)) > 1e-3
