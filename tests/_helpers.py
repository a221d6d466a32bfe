"""Independent reference computations for the tests (written from the definitions).

Nothing here imports the library's kernels: the regressor, the filtered
signals and the cumulative cost are rebuilt from ALGORITHMS.md.
"""

from __future__ import annotations

import numpy as np


def phi_reference(k, u, y, z, nc, k0, integrator):
    """phi(k) = [u(k-1..k-nc); y(k-k0..k-k0-nc+1); sum_{i<=k-k0} z(i)], zeros before 0."""
    lu, ly, lz = u.shape[1], y.shape[1], z.shape[1]
    parts = []
    for i in range(1, nc + 1):
        parts.append(u[k - i] if k - i >= 0 else np.zeros(lu))
    for i in range(nc):
        j = k - k0 - i
        parts.append(y[j] if j >= 0 else np.zeros(ly))
    if integrator:
        parts.append(z[: max(k - k0 + 1, 0)].sum(axis=0) if k - k0 >= 0 else np.zeros(lz))
    return np.concatenate(parts)


def Phi_reference(phi, lu):
    return np.kron(np.eye(lu), phi[None, :])


def batch_theta(Nf, Phis, z, ua, Rz, Ru, Rtheta, theta0, lam, k, hold=0):
    """Minimizer of J_k over steps hold+1..k (1-based), by a dense solve.

    Phis[i] is Phi(i) (0-based sample i), z[i] and ua[i] the performance and the
    applied control; Phi(-1) = 0 and signals before 0 are zero. Constant
    forgetting: `batch_theta_weighted` with lam on every updating step. `Nf` is
    (nf, lz, lu), or (nsteps, nf, lz, lu) for numerators that change: Nf[i]
    builds the term of sample i (a target filter that adapts).
    """
    lams = np.concatenate([np.ones(hold), np.full(max(k - hold, 0), lam)])
    return batch_theta_weighted(Nf, Phis, z, ua, Rz, Ru, Rtheta, theta0, lams, k, hold)


def batch_theta_weighted(Nf, Phis, z, ua, Rz, Ru, Rtheta, theta0, lams, k, hold=0):
    """argmin J_k over the steps hold+1..k with per-step forgetting factors lams (dense solve).

    Sample i (0-based, step i+1) enters with weight prod(lams[i+1:k]); the prior
    with prod(lams[:k]) (lams[i] = 1 for the steps without an update).
    """
    per_step = Nf.ndim == 4             # numerators of each sample (an adaptive filter)
    nf, lz, lu = Nf.shape[-3:]
    lt = Phis.shape[2]
    H = np.zeros((lt, lt))
    g = np.zeros(lt)
    for i in range(hold, k):            # 0-based sample i is step i+1
        Phi_f = np.zeros((lz, lt))
        u_f = np.zeros(lz)
        N = Nf[i] if per_step else Nf
        for j in range(1, nf + 1):
            if i - j >= 0:
                Phi_f += N[j - 1] @ Phis[i - j]
                u_f += N[j - 1] @ ua[i - j]
        Phi_prev = Phis[i - 1] if i >= 1 else np.zeros((lu, lt))
        wgt = np.prod(lams[i + 1:k])
        H += wgt * (Phi_f.T @ Rz @ Phi_f + Phi_prev.T @ Ru @ Phi_prev)
        g += wgt * (Phi_f.T @ Rz @ (z[i] - u_f))
    w0 = np.prod(lams[:k])
    H += w0 * Rtheta
    g -= w0 * Rtheta @ theta0
    return np.linalg.solve(H, -g), np.linalg.cond(H)


def assert_close_to_rounding(actual, expected, cond, msg=""):
    """||actual - expected|| <= 100 eps cond(H) ||expected||: equal to rounding.

    The forward error of any backward-stable solve is bounded by eps * cond(H);
    the factor 100 covers the accumulation over the steps of the recursion.
    """
    err = np.linalg.norm(np.asarray(actual) - expected)
    bound = 100 * np.finfo(float).eps * cond * max(np.linalg.norm(expected), 1e-300)
    assert err <= bound, f"{msg}: error {err:.3e} > bound {bound:.3e} (cond {cond:.2e})"


def random_spd(rng, n, scale=1.0):
    M = rng.standard_normal((n, n))
    return scale * (M @ M.T / n + np.eye(n))
