"""The speed baseline of `retrocost bench`: one-step RCAC as a plain per-step NumPy loop.

`ReferenceRCAC` is what a competent engineer writes in NumPy without a
compiler: preallocated arrays updated in place, the Kronecker structure
Phi(k) = I_lu kron phi(k)' used rather than built, and the exact RLS update of
the one-step retrospective cost in its cheapest natural form,

- one row (lz = 1, Ru = 0): P <- P / lam, g = P x, s = 1 + x' g,
  theta <- theta - g (x' theta - t) / s, P <- P - (g / sqrt s)(g / sqrt s)'
  (a divide, no solve; the outer product keeps P exactly symmetric);
- several rows X (lz > 1 or Ru > 0): the block form with one small solve,
  G = P X', S = I + X G, theta <- theta - G S^-1 (X theta - t), P <- P - G S^-1 G',

both after P <- P / lam, which is the engine's update (`AdaptiveSubsystem`)
written with NumPy calls: the same cost, so the same theta and u to rounding
(tests/test_bench.py). No identity Kronecker products, no 1x1 solves, no
per-step `np.eye`, Python-level sums or symmetrisation. It is the yardstick of
the bench's "x NumPy" ratios and an independent check of the engine.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ReferenceRCAC"]


class ReferenceRCAC:
    """One-step RCAC in NumPy: Rz = I, Ru = ru I, P(0) = I / Rtheta, theta(0) = 0.

    The controller of `retrocost.RCAC` with k0 = 1 and y = z:
    u(k) = Phi(k) theta(k), phi(k) = [u(k-1); ...; u(k-nc); z(k-1); ...;
    z(k-nc); g(k)] with g(k) = z(0) + ... + z(k-1) when `integrator`, and theta
    the exact minimizer of the cumulative retrospective cost with target filter
    G_f = sum_i Nf[i] q^-i.

    Parameters
    ----------
    nc : int
        Controller order.
    Nf : array_like, shape (nf,) or (nf, lz, lu)
        Target-filter numerators.
    integrator : bool
        Append the integrator state g (lz entries) to phi.
    Rtheta : float
        P(0) = I / Rtheta.
    Ru : float
        Control weight Ru = ru I (>= 0).
    lam : float
        Forgetting factor in (0, 1].

    Attributes
    ----------
    theta : ndarray, shape (ltheta,)
        In the engine's order: theta[b * lphi + c] multiplies phi[c] in u[b].
    P : ndarray, shape (ltheta, ltheta)
    u : ndarray, shape (lu,)
        The last output.
    """

    def __init__(self, nc, Nf, *, integrator=False, Rtheta=1.0, Ru=0.0, lam=1.0):
        Nf = np.asarray(Nf, dtype=float)
        Nf = Nf.reshape(-1, 1, 1) if Nf.ndim == 1 else Nf
        self.nf, self.lz, self.lu = nf, lz, lu = Nf.shape
        self.nc, self.integrator, self.ru, self.lam = nc, bool(integrator), float(Ru), float(lam)
        self.lphi = lphi = nc * (lu + lz) + (lz if integrator else 0)
        self.ltheta = lt = lu * lphi
        # Phi_f = sum_i Nf[i] (I kron phi_i') = reshape(Nf_phi @ phi_hist), Nf_phi (lz lu, nf);
        # u_f = sum_i Nf[i] u_i = Nf_u @ u_hist.ravel(), Nf_u (lz, nf lu)
        self._Nf_phi = np.ascontiguousarray(Nf.reshape(nf, lz * lu).T)
        self._Nf_u = np.ascontiguousarray(Nf.transpose(1, 0, 2).reshape(lz, nf * lu))
        self.theta = np.zeros(lt)
        self.P = np.eye(lt) / Rtheta
        self.u = np.zeros(lu)
        self._phi = np.zeros(lphi)              # phi(k-1) on entry to step, then phi(k)
        self._z_prev = np.zeros(lz)
        self._phi_hist = np.zeros((nf, lphi))   # phi(k-1-i), i = 0..nf-1
        self._u_hist = np.zeros((nf, lu))       # u(k-1-i)
        rows = lz + (lu if self.ru > 0 else 0)
        self._X = np.zeros((rows, lt))          # [Phi_f(k); sqrt(ru) Phi(k-1)]
        self._t = np.zeros(rows)                # [u_f - z; 0]
        # the diagonal blocks of sqrt(ru) Phi(k-1) = sqrt(ru) I kron phi' (a view into X)
        self._Xu = self._X[lz:].reshape(lu, lu, lphi) if self.ru > 0 else None
        self._diag = np.arange(lu)
        self._sru = np.sqrt(self.ru)
        self._W = np.empty((lt, lt))            # work array of the rank-one downdate

    def step(self, z) -> np.ndarray:
        """Update theta with z(k) and return u(k) = Phi(k) theta(k), shape (lu,)."""
        z = np.asarray(z, dtype=float).reshape(self.lz)
        lz, lu, nc, lt = self.lz, self.lu, self.nc, self.ltheta
        phi, X, t, P, theta = self._phi, self._X, self._t, self.P, self.theta
        # filter histories: shift in phi(k-1) and u(k-1); Phi_f(k), u_f(k)
        ph, uh = self._phi_hist, self._u_hist
        if self.nf > 1:
            ph[1:] = ph[:-1]
            uh[1:] = uh[:-1]
        ph[0] = phi
        uh[0] = self.u
        X[:lz] = (self._Nf_phi @ ph).reshape(lz, lt)
        np.subtract(self._Nf_u @ uh.ravel(), z, out=t[:lz])
        if self.ru > 0:
            self._Xu[self._diag, self._diag] = self._sru * phi
        # exact RLS after the discount
        if self.lam != 1.0:
            P /= self.lam
        if X.shape[0] == 1:
            x = X[0]
            g = P @ x
            s = 1.0 + x @ g
            theta -= ((x @ theta - t[0]) / s) * g
            g *= 1.0 / np.sqrt(s)
            P -= np.outer(g, g, out=self._W)
        else:
            G = P @ X.T
            S = X @ G
            S.flat[::S.shape[0] + 1] += 1.0
            K = np.linalg.solve(S, G.T)                      # S^-1 G', S is rows x rows
            theta -= K.T @ (X @ theta - t)
            P -= G @ K
        # phi(k): shift in u(k-1), z(k-1) and the integrator
        if nc > 1:
            phi[lu:nc * lu] = phi[:(nc - 1) * lu]
            o = nc * lu
            phi[o + lz:o + nc * lz] = phi[o:o + (nc - 1) * lz]
        if nc > 0:
            phi[:lu] = self.u
            phi[nc * lu:nc * lu + lz] = self._z_prev
        if self.integrator:
            phi[nc * (lu + lz):] += self._z_prev
        self._z_prev[:] = z
        self.u = theta.reshape(lu, self.lphi) @ phi
        return self.u
