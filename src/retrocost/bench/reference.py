"""The speed baseline of `retrocost bench`: one-step RCAC as a plain per-step NumPy loop.

`ReferenceRCAC` is what a competent engineer writes in NumPy without a
compiler: preallocated arrays updated in place, the Kronecker structure
Phi(k) = I_lu kron phi(k)' used rather than built, and the exact RLS update of
the one-step retrospective cost in its cheapest natural form,

- lz = 1 (one row, two with Ru > 0): per row x, g = P x, s = 1 + x' g,
  theta <- theta - g (x' theta - t) / s, P <- P - (g / sqrt s)(g / sqrt s)'
  (a divide, no solve; the outer product keeps P exactly symmetric);
- lz > 1 (lz rows, lz + lu with Ru > 0): the block form with one small solve,
  G = P X', S = I + X G, theta <- theta - G S^-1 (X theta - t), P <- P - G S^-1 G',

both after P <- P / lam, which is the engine's update (`AdaptiveSubsystem`)
written with NumPy calls: the same cost, so the same theta and u to rounding
(tests/test_bench.py). No identity Kronecker products, no 1x1 solves, no
per-step `np.eye`, Python-level sums or symmetrisation; about 20 NumPy calls
per step for SISO. It is the yardstick of
the bench's "x NumPy" ratios and an independent check of the engine.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ReferenceRCAC"]


class ReferenceRCAC:
    """One-step RCAC in NumPy: Rz = I, Ru = ru I, P(0) = I / Rtheta, theta(0) = 0.

    The controller of `retrocost.RCAC` with k0 = 1 and y = z:
    u(k) = Phi(k) theta(k), Phi(k) = I_lu kron phi(k)', with theta the exact
    minimizer of the cumulative retrospective cost for the target filter
    G_f = sum_i Nf[i] q^-i. Here phi(k) = [u(k-1); z(k-1); ...; u(k-nc);
    z(k-nc); g(k)], g(k) = z(0) + ... + z(k-1) when `integrator`: the engine's
    entries, interleaved so that one slice copy shifts the history (theta is
    permuted accordingly; u is the same).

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
        theta[b * lphi + c] multiplies phi[c] in u[b].
    P : ndarray, shape (ltheta, ltheta)
    u : ndarray, shape (lu,)
        The last output.
    """

    def __init__(self, nc, Nf, *, integrator=False, Rtheta=1.0, Ru=0.0, lam=1.0):
        Nf = np.asarray(Nf, dtype=float)
        Nf = Nf.reshape(-1, 1, 1) if Nf.ndim == 1 else Nf
        self.nf, self.lz, self.lu = nf, lz, lu = Nf.shape
        self.nc, self.integrator, self.ru, self.lam = nc, bool(integrator), float(Ru), float(lam)
        self._w = w = lu + lz
        self.lphi = lphi = nc * w + (lz if integrator else 0)
        self.ltheta = lt = lu * lphi
        # Phi_f = sum_i Nf[i] (I kron phi_i') = reshape(Nf_phi @ [phi_1; ...; phi_nf]),
        # u_f = sum_i Nf[i] u_i = Nf_u @ [u_1; ...; u_nf]
        self._Nf_phi = np.ascontiguousarray(Nf.reshape(nf, lz * lu).T)
        self._Nf_u = np.ascontiguousarray(Nf.transpose(1, 0, 2).reshape(lz, nf * lu))
        self.theta = np.zeros(lt)
        self._Theta = self.theta.reshape(lu, lphi)          # u = Theta phi (a view)
        self.P = np.eye(lt) / Rtheta
        self.u = np.zeros(lu)
        # rows 0..nf: phi(k), phi(k-1), ..., phi(k-nf); phi(k)[:lu] = u(k-1)
        self._H = np.zeros((nf + 1, lphi))
        self._uz = np.zeros(w)                               # [u(k-1); z(k-1)]
        rows = lz + (lu if self.ru > 0 else 0)
        self._X = np.zeros((rows, lt))                       # [Phi_f(k); sqrt(ru) Phi(k-1)]
        self._t = np.zeros(rows)                             # [u_f - z; 0]
        # the diagonal blocks of sqrt(ru) Phi(k-1) = sqrt(ru) I kron phi': a (lu, lphi) view
        # into X (the off-diagonal blocks stay zero)
        self._Xu = (np.einsum("bbc->bc", self._X[lz:].reshape(lu, lu, lphi))
                    if self.ru > 0 else None)
        self._sru = np.sqrt(self.ru)
        self._W = np.empty((lt, lt))                         # rank-one downdate

    def step(self, z) -> np.ndarray:
        """Update theta with z(k) and return u(k) = Phi(k) theta(k), shape (lu,)."""
        z = np.asarray(z, dtype=float)
        lz, lu, nc, w = self.lz, self.lu, self.nc, self._w
        H, X, t, P, theta = self._H, self._X, self._t, self.P, self.theta
        # phi(k) into row 0: shift the history, then u(k-1), z(k-1), g(k)
        H[1:] = H[:-1]
        if nc > 1:
            H[0, w:nc * w] = H[1, :(nc - 1) * w]
        H[0, :w] = self._uz
        if self.integrator:
            H[0, nc * w:] += self._uz[lu:]
        # rows of this step's cost term: Phi_f(k) from phi(k-1..k-nf), u_f(k)
        X[:lz] = (self._Nf_phi @ H[1:]).reshape(lz, -1)
        np.subtract(self._Nf_u @ H[:-1, :lu].ravel(), z, out=t[:lz])
        if self._Xu is not None:
            np.multiply(self._sru, H[1], out=self._Xu)
        # exact RLS after the discount
        if self.lam != 1.0:
            P /= self.lam
        if lz == 1:         # one or two rows (Ru > 0): rank-one updates, a divide each
            for j in range(X.shape[0]):
                x = X[j]
                g = P @ x
                s = 1.0 + x @ g
                theta -= ((x @ theta - t[j]) / s) * g
                g *= 1.0 / np.sqrt(s)
                P -= np.multiply(g[:, None], g, out=self._W)
        else:               # lz (+ lu) rows: the block form, one small solve
            G = P @ X.T
            S = X @ G
            S.flat[::S.shape[0] + 1] += 1.0
            K = np.linalg.solve(S, G.T)                      # S^-1 G', S is rows x rows
            theta -= K.T @ (X @ theta - t)
            P -= G @ K
        self.u = u = self._Theta @ H[0]
        self._uz[:lu] = u
        self._uz[lu:] = z
        return u
