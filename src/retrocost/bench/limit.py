"""The "limit" of `retrocost bench`: a minimal compiled loop of the engine's update.

What the hardware allows for one-step RCAC (k0 = 1, y = z, Rz = I,
Ru = ru I, P(0) = I / Rtheta) when nothing but the arithmetic is left: the
whole controller state in **one packed float64 array** (`pack`), one compiled
function per step and no validation, no Python objects, no allocation but the
returned u. Two variants:

- streaming, ``u = limit_step(state, z)``: called from the same Python plant
  loop as the other streaming paths;
- whole run, ``limit_run(state, A, B, C, R, Z, U)``: the plant
  x <- A x + B u, z = C x - r inside the compiled loop.

The arithmetic is the engine's (`core._kernels`): phi(k) = [u(k-1..k-nc);
z(k-1..k-nc); g(k)], Phi = I kron phi', filtered rows X = [Phi_f(k);
sqrt(ru) Phi(k-1)] with t = [-(z - u_f); 0], P <- P / lam, then one exact
rank-one update per row (g = P x summed column by column, s = 1 + x' g,
theta <- theta - g (x' theta - t) / s, P[a, b] -= g[a] g[b] / s on full rows,
so P stays exactly symmetric), u = Phi(k) theta. The RLS step is the engine's
own function (`core._kernels._rls_rows_next`), and the whole run carries its
last pass over P into the next step where the engine's does (lam = 1,
ltheta >= 16): the limit is a bar for everything the engine does around
the RLS, not a different RLS. The rows are built from the
history of phi rather than of Phi (the same numbers: the skipped terms are
exact zeros). tests/test_bench.py checks that u equals `RCAC`'s to rounding.

The functions are plain Python until `compiled()` compiles them with numba;
without numba the bench leaves the limit out rather than timing the
plain-Python form.
"""

from __future__ import annotations

import numpy as np

from ..core._kernels import _FUSE_FROM, _rls_rows_next, shaped

__all__ = ["pack", "layout", "limit_step", "stepper", "limit_run", "compiled", "available",
           "HEADER", "PLAIN_UPDATE", "PLAIN_RUN"]

#: Slots at the start of the state: nc, lu, lz, nf, integrator, lam, sqrt(ru), rows.
HEADER = 8


def layout(nc: int, lu: int, lz: int, nf: int, integrator: bool, rows: int) -> dict:
    """Offsets of the blocks of the packed state: name -> (start, size)."""
    lphi = nc * (lu + lz) + (lz if integrator else 0)
    lt = lu * lphi
    sizes = [("Nf", nf * lz * lu), ("theta", lt), ("P", lt * lt), ("phi", lphi),
             ("phi_hist", nf * lphi), ("u_hist", nf * lu), ("u", lu), ("z_prev", lz),
             ("X", rows * lt), ("t", rows), ("g", 2 * lt), ("x_next", lt)]
    out, o = {}, HEADER
    for name, n in sizes:
        out[name] = (o, n)
        o += n
    out["end"] = (o, 0)
    return out


def pack(nc: int, Nf, *, integrator: bool = False, Rtheta: float = 1.0, Ru: float = 0.0,
         lam: float = 1.0) -> np.ndarray:
    """The packed initial state of the controller (theta = 0, P = I / Rtheta).

    Parameters
    ----------
    nc : int
        Controller order.
    Nf : array_like, shape (nf,) or (nf, lz, lu)
        Target-filter numerators.
    integrator, Rtheta, Ru, lam
        As in `retrocost.RCAC` (scalar weights).

    Returns
    -------
    state : ndarray, shape (n,)
        Header (`HEADER` slots), then the blocks of `layout`.
    """
    Nf = np.asarray(Nf, dtype=float)
    Nf = Nf.reshape(-1, 1, 1) if Nf.ndim == 1 else Nf
    nf, lz, lu = Nf.shape
    rows = lz + (lu if Ru > 0 else 0)
    lay = layout(nc, lu, lz, nf, integrator, rows)
    s = np.zeros(lay["end"][0])
    s[:HEADER] = [nc, lu, lz, nf, 1.0 if integrator else 0.0, lam, np.sqrt(Ru), rows]
    o, n = lay["Nf"]
    s[o:o + n] = Nf.ravel()
    o, n = lay["P"]
    lt = lay["theta"][1]
    s[o:o + n] = (np.eye(lt) / Rtheta).ravel()
    return s


def _update(s, z, ready=False, fuse=False):
    """One step on the packed state `s` with z(k) (lz,); u(k) is left in s.

    With `fuse` (whole runs, lam = 1) the last pass over P also leaves the
    next step's g = P x_0, and that step is called with `ready` (the engine's
    `core._kernels._rls_rows_next`, the same numbers). Returns the offset of
    u(k) in `s`. The blocks are taken as views of `s`
    (no copy; `shaped`, as the engine's), so the loops index arrays with
    non-negative loop counters.
    """
    nc = int(s[0])
    lu = int(s[1])
    lz = int(s[2])
    nf = int(s[3])
    integ = s[4] != 0.0
    lam = s[5]
    sru = s[6]
    rows = int(s[7])
    lphi = nc * (lu + lz) + (lz if integ else 0)
    lt = lu * lphi
    o = HEADER
    Nf = shaped(s[o:o + nf * lz * lu], (nf, lz, lu))
    o += nf * lz * lu
    theta = s[o:o + lt]
    o += lt
    P = shaped(s[o:o + lt * lt], (lt, lt))
    o += lt * lt
    phi = s[o:o + lphi]
    o += lphi
    ph = shaped(s[o:o + nf * lphi], (nf, lphi))
    o += nf * lphi
    uh = shaped(s[o:o + nf * lu], (nf, lu))
    o += nf * lu
    ou = o
    u = s[o:o + lu]
    o += lu
    zp = s[o:o + lz]
    o += lz
    X = shaped(s[o:o + rows * lt], (rows, lt))
    o += rows * lt
    t = s[o:o + rows]
    o += rows
    g = s[o:o + 2 * lt]
    o += 2 * lt
    xn = shaped(s[o:o + (lt if fuse else 0)], (1 if fuse else 0, lt))
    # filter histories: shift in phi(k-1) and u(k-1)
    for i in range(nf - 1, 0, -1):
        for c in range(lphi):
            ph[i, c] = ph[i - 1, c]
        for b in range(lu):
            uh[i, b] = uh[i - 1, b]
    for c in range(lphi):
        ph[0, c] = phi[c]
    for b in range(lu):
        uh[0, b] = u[b]
    # rows X = [Phi_f(k); sqrt(ru) Phi(k-1)], t = [-(z - u_f); 0]
    for r in range(rows):
        for c in range(lt):
            X[r, c] = 0.0
    for a in range(lz):
        uf = 0.0
        for i in range(nf):
            for b in range(lu):
                uf += Nf[i, a, b] * uh[i, b]
        t[a] = -(z[a] - uf)
        for b in range(lu):
            for c in range(lphi):
                acc = 0.0
                for i in range(nf):
                    acc += Nf[i, a, b] * ph[i, c]
                X[a, b * lphi + c] = acc
    for r in range(rows - lz):
        t[lz + r] = 0.0
        for c in range(lphi):
            X[lz + r, r * lphi + c] = sru * ph[0, c]
    # phi(k): shift in u(k-1), z(k-1) and the integrator
    for i in range(nc - 1, 0, -1):
        for b in range(lu):
            phi[i * lu + b] = phi[(i - 1) * lu + b]
        for a in range(lz):
            phi[nc * lu + i * lz + a] = phi[nc * lu + (i - 1) * lz + a]
    if nc > 0:
        for b in range(lu):
            phi[b] = u[b]
        for a in range(lz):
            phi[nc * lu + a] = zp[a]
    if integ:
        for a in range(lz):
            phi[nc * (lu + lz) + a] += zp[a]
    if fuse:        # the next step's first row: sum_i N_i[0] [phi(k), phi(k-1), ...]
        for b in range(lu):
            for c in range(lphi):
                acc = 0.0
                acc += Nf[0, 0, b] * phi[c]
                for i in range(1, nf):
                    acc += Nf[i, 0, b] * ph[i - 1, c]
                xn[0, b * lphi + c] = acc
    # P <- P / lam, then one exact rank-one update per row: the engine's own
    # RLS step (`core._kernels._rls_rows_next`), so the limit is a bar for
    # everything around it, never a different RLS arithmetic
    _rls_rows_next(theta, P, X, t, rows, lam, 0.0, g[:lt], g[lt:], ready, xn)
    # u(k) = Phi(k) theta
    for a in range(lz):
        zp[a] = z[a]
    for b in range(lu):
        acc = 0.0
        for c in range(lphi):
            acc += theta[b * lphi + c] * phi[c]
        u[b] = acc
    return ou


#: the plain-Python update (`compiled` rebinds ``_update`` to its compiled form).
PLAIN_UPDATE = _update


def limit_step(s, z):
    """Streaming limit: one step with z(k) (lz,); returns a copy of u(k) (lu,)."""
    ou = _update(s, z)
    return s[ou:ou + int(s[1])].copy()


def stepper(s):
    """The streaming limit as ``step(z) -> u`` on the packed state `s` (the bench's column).

    One compiled call of the update (no reference counting, as the engine's
    kernels), then a copy of u made in Python, which is the cheapest way to
    hand out a fresh u per call (a compiled function that allocates and
    returns the array costs more), the same contract and the same copy as
    `RCAC.step`. Plain Python when numba is not available.
    """
    compiled()
    nc, lu, lz, nf, integ, rows = (int(v) for v in s[[0, 1, 2, 3, 4, 7]])
    o = layout(nc, lu, lz, nf, bool(integ), rows)["u"][0]
    u = s[o:o + lu]
    update = _update

    def step(z):
        update(s, z)
        return u.copy()
    return step


def limit_run(s, A, B, C, R, Z, U):
    """Whole-run limit: y = C x, z = y - R[i], u = step(z), x <- A x + B u.

    `R` (nsteps, lz) is the command; `Z` and `U` (nsteps, lz) and (nsteps, lu)
    receive z and u. The plant starts from rest; returns the final x.
    """
    x = np.zeros(A.shape[0])
    _run(s, A, B, C, R, Z, U, x, np.empty(A.shape[0]), np.empty(C.shape[0]))
    return x


def _run(s, A, B, C, R, Z, U, x, xn, z):
    """The loop of `limit_run` on the work arrays x (the state), xn, z (allocates nothing)."""
    n = A.shape[0]
    m = B.shape[1]
    p = C.shape[0]
    nc, lu, lz = int(s[0]), int(s[1]), int(s[2])
    lt = lu * (nc * (lu + lz) + (lz if s[4] != 0.0 else 0))
    fuse = s[5] == 1.0 and lt >= _FUSE_FROM     # as the engine's whole run
    for i in range(R.shape[0]):
        for a in range(p):
            acc = 0.0
            for b in range(n):
                acc += C[a, b] * x[b]
            z[a] = acc - R[i, a]
            Z[i, a] = z[a]
        ou = _update(s, z, fuse and i > 0, fuse)
        for b in range(m):
            U[i, b] = s[ou + b]
        for a in range(n):
            acc = 0.0
            for b in range(n):
                acc += A[a, b] * x[b]
            acc2 = 0.0
            for b in range(m):
                acc2 += B[a, b] * s[ou + b]
            xn[a] = acc + acc2
        for a in range(n):
            x[a] = xn[a]


#: the plain-Python loop of `limit_run` (`compiled` rebinds ``_run``).
PLAIN_RUN = _run

_COMPILED = None


def available() -> bool:
    """True when numba can be imported (and is not disabled for retrocost)."""
    from ..core._kernels import NUMBA_ENABLED
    return bool(NUMBA_ENABLED)


def compiled():
    """(limit_step, limit_run) compiled with numba, or None without numba.

    numba is imported here, not with this module; the first call compiles
    (or loads the cache next to this file).
    """
    global _COMPILED, _update, _run
    if _COMPILED is None and available():
        import numba
        jit = numba.njit(cache=True, nogil=True)
        # the loops that allocate nothing without reference counting, as the
        # engine's kernels (`core._kernels.jit_nonrt`)
        nonrt = numba.njit(cache=True, nogil=True, _nrt=False)
        if not isinstance(_update, numba.core.dispatcher.Dispatcher):
            _update = nonrt(_update)     # the callers below resolve them when compiled
            _run = nonrt(_run)
        _COMPILED = (jit(limit_step), jit(limit_run))
    return _COMPILED
