"""Parametric block structures for measured data: free-run simulation and exact sensitivities.

Each structure maps a parameter vector theta and an input record to the
free-run (output-error) simulation yhat, and gives the exact Jacobian
d yhat / d theta from the sensitivity equations of its blocks (the
derivative of each block's recursion, propagated through the blocks after
it); no finite differences. Linear blocks are

    x = B(q) / A(q) v,   A = 1 + a_1 q^-1 + ... + a_na q^-na,
    B = q^-nk (b_0 + b_1 q^-1 + ... + b_{nb-1} q^-(nb-1)),

so dx/da_i = -q^-i x / A and dx/db_j = q^-(nk+j) v / A; static maps are
`PolynomialMap` bases (f = sum c_m phi_m, df/dc_m = phi_m, f' exact).

- `LinearOE`       y = sum_j B_j / A u_j + c                      (theta = [a, b_1..b_lu, c])
- `HammersteinOE`  y = B / A f(u) + c                             (theta = [a, b, coef, c])
- `WienerOE`       y = f(B / A u) + c                             (theta = [a, b, coef, c])
- `WienerHammersteinOE`  y = B2 / A2 f(B1 / A1 u) + c             (theta = [a1, b1, coef, a2, b2, c])
- `FeedbackOE`     A y = B g(u) + D f(y) + e0, D = d_1 q^-1 + ... + d_nd q^-nd, g = identity
                   or an input map (theta = [a, b, d, coef, (gcoef), e0]; the map f acts on
                   the simulated output,
                   a compiled per-sample loop, `_oe_kernels.feedback_run`)

The Jacobians are exact for the simulation from the given initial state with that state
held fixed (fits start from rest). The scalings between blocks (a gain moved from a
linear block into the map, the argument scale of a map) are not identifiable; the
structures leave them free and the Levenberg-Marquardt refinement does not move along them.
"""

from __future__ import annotations

import numpy as np
import scipy.signal as sps

from ...._validation import check_int, fail
from ._oe_kernels import ATOM_CODES, TAIL_CODES, feedback_run
from .poly_map import PolynomialMap

__all__ = ["LinearBlock", "LinearOE", "HammersteinOE", "WienerOE", "WienerHammersteinOE",
           "FeedbackOE", "BLOCK_STRUCTURES"]

_BOUND = 1e6   # a simulated output beyond this many times the data scale counts as diverged


def _shift(X, i):
    """X delayed by i samples (zeros first), along axis 0."""
    if i == 0:
        return X
    out = np.zeros_like(X)
    out[i:] = X[:X.shape[0] - i]
    return out


class LinearBlock:
    """x = B(q) / A(q) v with na poles, nb numerator taps after nk delays.

    Parameters
    ----------
    na, nb, nk : int
        na >= 0, nb >= 1, nk >= 0.

    Attributes
    ----------
    npar : int
        na + nb (parameters [a_1..a_na, b_0..b_{nb-1}]).
    nstate : int
        Size of the filter state (`scipy.signal.lfilter`'s zi).
    """

    def __init__(self, na: int, nb: int, nk: int, owner: str = "LinearBlock"):
        self.na = check_int(owner, "na", na, minimum=0)
        self.nb = check_int(owner, "nb", nb, minimum=1)
        self.nk = check_int(owner, "nk", nk, minimum=0)
        self.npar = self.na + self.nb
        self.L = max(self.na + 1, self.nk + self.nb)
        self.nstate = self.L - 1

    def coefficients(self, p):
        """(b, a) in powers of q^-1, equal lengths, a[0] = 1."""
        a = np.zeros(self.L)
        a[0] = 1.0
        a[1:self.na + 1] = p[:self.na]
        b = np.zeros(self.L)
        b[self.nk:self.nk + self.nb] = p[self.na:self.npar]
        return b, a

    def theta_of(self, b, a) -> np.ndarray:
        """Parameters from (b, a) (a[0] = 1; entries outside the structure must be zero)."""
        b = np.asarray(b, dtype=float)
        a = np.asarray(a, dtype=float)
        pa = np.zeros(self.na)
        pa[:min(self.na, a.size - 1)] = a[1:self.na + 1]
        pb = np.zeros(self.nb)
        seg = b[self.nk:self.nk + self.nb]
        pb[:seg.size] = seg
        return np.concatenate([pa, pb])

    def stable(self, p) -> bool:
        if self.na == 0:
            return True
        return bool(np.all(np.abs(np.roots(np.r_[1.0, p[:self.na]])) < 1.0))

    def output(self, p, v, zi=None):
        """x for input v (N,) or (N, m) (filtered along axis 0), from state zi (zeros)."""
        b, a = self.coefficients(p)
        if zi is None or self.nstate == 0:
            return sps.lfilter(b, a, v, axis=0)
        return sps.lfilter(b, a, v, axis=0, zi=np.asarray(zi, dtype=float))[0]

    def end_state(self, p, v, zi=None):
        """The filter state (`lfilter`'s zf) after input v (N,) from state zi (zeros)."""
        if self.nstate == 0:
            return np.zeros(0)
        b, a = self.coefficients(p)
        zi = np.zeros(self.nstate) if zi is None else np.asarray(zi, dtype=float)
        return sps.lfilter(b, a, np.asarray(v, dtype=float), zi=zi)[1]

    def sensitivity(self, p, v, x):
        """dx/dp, shape (N, npar), for x = B/A v from rest."""
        _, a = self.coefficients(p)
        cols = []
        if self.na:
            xf = sps.lfilter([1.0], a, x)
            cols += [-_shift(xf, i) for i in range(1, self.na + 1)]
        vf = sps.lfilter([1.0], a, v)
        cols += [_shift(vf, self.nk + j) for j in range(self.nb)]
        return np.column_stack(cols)

    def __repr__(self):
        return f"LinearBlock(na={self.na}, nb={self.nb}, nk={self.nk})"


class _Structure:
    """Common parts: parameter layout, residual bound, python-control blocks."""

    name = ""
    siso_input = True

    def __init__(self):
        self.slices = {}
        n = 0
        for key, size in self._layout():
            self.slices[key] = slice(n, n + size)
            n += size
        self.ntheta = n
        self.scale = 1.0      # data scale for the divergence bound (set by the pipeline)

    def part(self, theta, key):
        return np.asarray(theta, dtype=float)[self.slices[key]]

    def stable(self, theta) -> bool:
        return all(blk.stable(self.part(theta, key)) for key, blk in self._blocks())

    def linear_coefficients(self, theta):
        """[(b, a), ...] of the linear blocks, in signal order."""
        return [blk.coefficients(self.part(theta, key)) for key, blk in self._blocks()]

    def static_map(self, theta):
        return None

    def _blocks(self):
        return []

    def _layout(self):
        raise NotImplementedError

    def _check_u(self, U):
        U = np.asarray(U, dtype=float)
        return U.reshape(-1) if self.siso_input else U.reshape(U.shape[0], -1)

    def _rebuilt(self, maps):
        """The same structure with other maps {"coef": fmap, "gcoef": gmap}."""
        raise NotImplementedError

    def with_tail(self, tail: str):
        """The same structure with its map (not an input map) continued by `tail` beyond
        its data range; the parameters are unchanged."""
        st = self._rebuilt({"coef": self.fmap.with_tail(tail)})
        st.scale = self.scale
        return st

    def with_free_knots(self, theta):
        """(structure, theta): the same model with the knots of its maps free (parameters
        of the refinement); the structure itself when they are already free or absent."""
        th = np.asarray(theta, dtype=float)
        maps, parts = {}, []
        for key, sl in self.slices.items():
            old = {"coef": getattr(self, "fmap", None),
                   "gcoef": getattr(self, "gmap", None)}.get(key)
            if old is None:
                parts.append(th[sl])
                continue
            new, p = old.freed(th[sl])
            maps[key] = new
            parts.append(p)
        if all(maps[k] is {"coef": getattr(self, "fmap", None),
                           "gcoef": getattr(self, "gmap", None)}[k] for k in maps):
            return self, th
        st = self._rebuilt(maps)
        st.scale = self.scale
        return st, np.concatenate(parts)


class LinearOE(_Structure):
    """y = sum_j B_j(q) / A(q) u_j + c (common denominator), lu inputs.

    Parameters
    ----------
    na, nb, nk : int
        Orders of the common A and of each B_j.
    nu : int
        Number of inputs.
    """

    name = "linear"
    siso_input = False

    def __init__(self, na, nb, nk, nu: int = 1):
        self.block = LinearBlock(na, nb, nk, "identify")
        self.nu = check_int("identify", "nu", nu, minimum=1)
        super().__init__()
        self.nstate = self.nu * self.block.nstate

    def _layout(self):
        return [("a", self.block.na), ("b", self.nu * self.block.nb), ("c", 1)]

    def _channel(self, theta, j):
        nb = self.block.nb
        return np.concatenate([self.part(theta, "a"), self.part(theta, "b")[j * nb:(j + 1) * nb]])

    def _blocks(self):
        return []

    def stable(self, theta) -> bool:
        return self.block.stable(self._channel(theta, 0))

    def linear_coefficients(self, theta):
        return [self.block.coefficients(self._channel(theta, j)) for j in range(self.nu)]

    def simulate(self, theta, U, state=None, sens=False):
        U = self._check_u(U)
        th = np.asarray(theta, dtype=float)
        ns = self.block.nstate
        y = np.full(U.shape[0], float(self.part(th, "c")[0]))
        xs = []
        for j in range(self.nu):
            zi = None if state is None else np.asarray(state)[j * ns:(j + 1) * ns]
            x = self.block.output(self._channel(th, j), U[:, j], zi)
            xs.append(x)
            y = y + x
        if not sens:
            return y
        na, nb = self.block.na, self.block.nb
        J = np.zeros((U.shape[0], self.ntheta))
        for j in range(self.nu):
            Sj = self.block.sensitivity(self._channel(th, j), U[:, j], xs[j])
            J[:, :na] += Sj[:, :na]
            J[:, na + j * nb:na + (j + 1) * nb] = Sj[:, na:]
        J[:, -1] = 1.0
        return y, J

    def end_state(self, theta, U, state=None):
        """State (the `state` argument of `simulate`) after the record U."""
        U = self._check_u(U)
        ns = self.block.nstate
        return np.concatenate([self.block.end_state(
            self._channel(theta, j), U[:, j],
            None if state is None else np.asarray(state)[j * ns:(j + 1) * ns])
            for j in range(self.nu)] + [np.zeros(0)])


class _BlockAndMap(_Structure):
    """One linear block and one map (Hammerstein, Wiener): theta = [a, b, coef, c]."""

    def __init__(self, na, nb, nk, fmap: PolynomialMap):
        self.block = LinearBlock(na, nb, nk, "identify")
        self.fmap = fmap
        super().__init__()
        self.nstate = self.block.nstate

    def _layout(self):
        return [("lin", self.block.npar), ("coef", self.fmap.nparams), ("c", 1)]

    def _blocks(self):
        return [("lin", self.block)]

    def static_map(self, theta):
        return self.fmap.with_params(self.part(theta, "coef"))

    def _rebuilt(self, maps):
        return type(self)(self.block.na, self.block.nb, self.block.nk, maps["coef"])


class HammersteinOE(_BlockAndMap):
    """y = B(q) / A(q) f(u) + c, f a `PolynomialMap` of degrees 1..p on the input range."""

    name = "hammerstein"

    def simulate(self, theta, U, state=None, sens=False):
        u = self._check_u(U)
        th = np.asarray(theta, dtype=float)
        if sens:
            v, G = self.fmap.evaluate(u, self.part(th, "coef"), gradient=True)
        else:
            v = self.fmap.evaluate(u, self.part(th, "coef"))
        p = self.part(th, "lin")
        x = self.block.output(p, v, state)
        y = x + self.part(th, "c")[0]
        if not sens:
            return y
        J = np.column_stack([self.block.sensitivity(p, v, x), self.block.output(p, G),
                             np.ones(u.size)])
        return y, J

    def end_state(self, theta, U, state=None):
        """State (the `state` argument of `simulate`) after the record U."""
        u = self._check_u(U)
        v = self.fmap.evaluate(u, self.part(theta, "coef"))
        return self.block.end_state(self.part(theta, "lin"), v, state)


class WienerOE(_BlockAndMap):
    """y = f(B(q) / A(q) u) + c, f a `PolynomialMap` of degrees 1..p on the range of x."""

    name = "wiener"

    def simulate(self, theta, U, state=None, sens=False):
        u = self._check_u(U)
        th = np.asarray(theta, dtype=float)
        p = self.part(th, "lin")
        x = self.block.output(p, u, state)
        coef = self.part(th, "coef")
        if not sens:
            return self.fmap.evaluate(x, coef) + self.part(th, "c")[0]
        f, fx, G = self.fmap.evaluate(x, coef, derivative=True, gradient=True)
        y = f + self.part(th, "c")[0]
        J = np.column_stack([fx[:, None] * self.block.sensitivity(p, u, x), G,
                             np.ones(u.size)])
        return y, J

    def end_state(self, theta, U, state=None):
        """State (the `state` argument of `simulate`) after the record U."""
        return self.block.end_state(self.part(theta, "lin"), self._check_u(U), state)


class WienerHammersteinOE(_Structure):
    """y = B2 / A2 f(B1 / A1 u) + c."""

    name = "wiener-hammerstein"

    def __init__(self, block1: LinearBlock, block2: LinearBlock, fmap: PolynomialMap):
        self.block1, self.block2, self.fmap = block1, block2, fmap
        super().__init__()
        self.nstate = block1.nstate + block2.nstate

    def _layout(self):
        return [("lin1", self.block1.npar), ("coef", self.fmap.nparams),
                ("lin2", self.block2.npar), ("c", 1)]

    def _blocks(self):
        return [("lin1", self.block1), ("lin2", self.block2)]

    def static_map(self, theta):
        return self.fmap.with_params(self.part(theta, "coef"))

    def _rebuilt(self, maps):
        return WienerHammersteinOE(self.block1, self.block2, maps["coef"])

    def simulate(self, theta, U, state=None, sens=False):
        u = self._check_u(U)
        th = np.asarray(theta, dtype=float)
        p1, p2 = self.part(th, "lin1"), self.part(th, "lin2")
        z1 = z2 = None
        if state is not None:
            st = np.asarray(state, dtype=float)
            z1, z2 = st[:self.block1.nstate], st[self.block1.nstate:]
        x = self.block1.output(p1, u, z1)
        coef = self.part(th, "coef")
        if not sens:
            return self.block2.output(p2, self.fmap.evaluate(x, coef), z2) + self.part(th, "c")[0]
        v, fx, G = self.fmap.evaluate(x, coef, derivative=True, gradient=True)
        w = self.block2.output(p2, v, z2)
        y = w + self.part(th, "c")[0]
        S1 = fx[:, None] * self.block1.sensitivity(p1, u, x)
        J = np.column_stack([self.block2.output(p2, np.hstack([S1, G])),
                             self.block2.sensitivity(p2, v, w), np.ones(u.size)])
        return y, J

    def end_state(self, theta, U, state=None):
        """State (the `state` argument of `simulate`) after the record U."""
        u = self._check_u(U)
        th = np.asarray(theta, dtype=float)
        z1 = z2 = None
        if state is not None:
            st = np.asarray(state, dtype=float)
            z1, z2 = st[:self.block1.nstate], st[self.block1.nstate:]
        p1 = self.part(th, "lin1")
        x = self.block1.output(p1, u, z1)
        v = self.fmap.evaluate(x, self.part(th, "coef"))
        return np.concatenate([self.block1.end_state(p1, u, z1),
                               self.block2.end_state(self.part(th, "lin2"), v, z2)])


class FeedbackOE(_Structure):
    """A(q) y = B(q) g(u) + D(q) f(y) + e0: LTI dynamics with a static map of the output
    fed back, and optionally a static map g of the input (`gmap`; without it g(u) = u).

    D = d_1 q^-1 + ... + d_nd q^-nd is strictly proper (no algebraic loop); f is a
    `PolynomialMap` of degrees 2..p (its constant and linear parts belong to e0 and A).
    The common denominator A covers y = G (F u - f(y)) with an input filter F
    (anti-alias filtering): B = B_G B_F, D = -B_G A_F, A = A_G A_F.
    """

    name = "feedback"

    def __init__(self, na, nb, nk, nd, fmap: PolynomialMap, gmap: PolynomialMap | None = None):
        self.na = check_int("identify", "na", na, minimum=0)
        self.nb = check_int("identify", "nb", nb, minimum=1)
        self.nk = check_int("identify", "nk", nk, minimum=0)
        self.nd = check_int("identify", "nd", nd, minimum=1)
        self.fmap = fmap
        self.gmap = gmap
        self.block = LinearBlock(self.na, self.nb, self.nk, "identify")
        super().__init__()
        self.ny0 = max(self.na, self.nd)
        self.nu0 = self.nk + self.nb - 1
        self.nstate = self.ny0 + self.nu0

    def _layout(self):
        return [("a", self.na), ("b", self.nb), ("d", self.nd), ("coef", self.fmap.nparams),
                ("gcoef", 0 if self.gmap is None else self.gmap.nparams), ("e0", 1)]

    def tail_slopes(self, theta) -> np.ndarray:
        """Slopes f' of the output map just beyond its range (0 for a constant tail)."""
        fm = self.static_map(theta)
        eps = 1e-6 * fm.half
        return fm.derivative(np.array([fm.lo - eps, fm.hi + eps]))

    def stable(self, theta) -> bool:
        """The loop beyond the map's range is stable: the roots of A(z) - s D(z) lie
        inside the unit circle, s the slopes of a linear tail (`tail_slopes`), s = 0 for a
        constant tail (A itself) and for a polynomial tail.

        Beyond its range the model runs on the map's tails. With a linear or constant
        tail the loop there is linear, and a loop that is unstable there diverges once a
        record leaves the estimation range (an A with roots outside the unit circle held
        only by the map's slope inside the range, as a tank's outflow holds an
        integrator, needs a tail that keeps that slope). A polynomial tail's slope grows
        without bound, so no linearisation holds beyond the range: A alone is checked.
        """
        (_, A), (D, _) = self.linear_coefficients(theta)
        slopes = self.tail_slopes(theta) if self.fmap.tail == "linear" else np.zeros(1)
        for s in slopes:
            if not np.isfinite(s):
                return False
            c = np.trim_zeros(A - s * D, "b")
            if c.size > 1 and not np.all(np.abs(np.roots(c)) < 1.0):
                return False
        return True

    def linear_coefficients(self, theta):
        """[(B, A) from u, (D, A) from f(y)]: the two inputs of the linear part."""
        a = self.part(theta, "a")
        L = max(self.na + 1, self.nk + self.nb, self.nd + 1)
        A = np.zeros(L)
        A[0] = 1.0
        A[1:self.na + 1] = a
        B = np.zeros(L)
        B[self.nk:self.nk + self.nb] = self.part(theta, "b")
        D = np.zeros(L)
        D[1:self.nd + 1] = self.part(theta, "d")
        return [(B, A), (D, A)]

    def static_map(self, theta):
        return self.fmap.with_params(self.part(theta, "coef"))

    def _rebuilt(self, maps):
        return FeedbackOE(self.na, self.nb, self.nk, self.nd, maps.get("coef", self.fmap),
                          gmap=maps.get("gcoef", self.gmap))

    def input_map(self, theta):
        """The input map g (a `PolynomialMap`), or None: y is driven by B g(u)."""
        return None if self.gmap is None else self.gmap.with_params(self.part(theta, "gcoef"))

    def simulate(self, theta, U, state=None, sens=False):
        u = np.ascontiguousarray(self._check_u(U))
        th = np.asarray(theta, dtype=float)
        N = u.size
        yhat = np.zeros(N)
        S = np.zeros((N, self.ntheta)) if sens else np.zeros((1, 1))
        st = np.zeros(self.nstate) if state is None else np.asarray(state, dtype=float)
        fm = self.fmap
        coef, knots, ap = fm._split(self.part(th, "coef"))
        done = feedback_run(self.part(th, "a").copy(), self.part(th, "b").copy(), self.nk,
                            self.part(th, "d").copy(), np.ascontiguousarray(coef),
                            fm.degrees.astype(np.int64),
                            np.ascontiguousarray((knots - fm.centre) / fm.half),
                            bool(fm.free_knots), int(fm.knot_power), fm.centre, fm.half,
                            TAIL_CODES[fm.tail], ATOM_CODES[fm.atom],
                            np.ascontiguousarray(ap, dtype=float), *self._gargs(th),
                            float(self.part(th, "e0")[0]), u,
                            np.ascontiguousarray(st[:self.ny0]),
                            np.ascontiguousarray(st[self.ny0:]), _BOUND * self.scale, bool(sens),
                            yhat, S)
        if done < N:
            yhat[done:] = np.nan
        return (yhat, S) if sens else yhat

    def _gargs(self, th):
        """The input map's arguments of `feedback_run` (a placeholder without one)."""
        gm = self.gmap
        if gm is None:
            z = np.zeros(0)
            return (False, z, np.zeros(0, dtype=np.int64), z, False, 1, 0.0, 1.0, 0, 0, z)
        coef, knots, ap = gm._split(self.part(th, "gcoef"))
        return (True, np.ascontiguousarray(coef), gm.degrees.astype(np.int64),
                np.ascontiguousarray((knots - gm.centre) / gm.half), bool(gm.free_knots),
                int(gm.knot_power), gm.centre, gm.half, TAIL_CODES[gm.tail],
                ATOM_CODES[gm.atom], np.ascontiguousarray(ap, dtype=float))

    def end_state(self, theta, U, state=None):
        """State [y(N-1), y(N-2), ..., u(N-1), u(N-2), ...] after the record U."""
        u = self._check_u(U)
        st = np.zeros(self.nstate) if state is None else np.asarray(state, dtype=float)
        y = self.simulate(theta, u, st)
        # newest first: the record reversed, then the initial history
        ys = np.concatenate([y[::-1], st[:self.ny0]])[:self.ny0]
        us = np.concatenate([u[::-1], st[self.ny0:]])[:self.nu0]
        return np.concatenate([ys, us])


BLOCK_STRUCTURES = {"linear": LinearOE, "hammerstein": HammersteinOE, "wiener": WienerOE,
                    "wiener-hammerstein": WienerHammersteinOE, "feedback": FeedbackOE}


def _check_structure(owner, structure):
    if structure not in BLOCK_STRUCTURES:
        raise fail(owner, "structure", f"one of {sorted(BLOCK_STRUCTURES)}", structure)
    return structure
