"""The target filter G_f(q) of the retrospective cost."""

from __future__ import annotations

import control as ct
import numpy as np

from .._validation import check_real_kind, fail
from .lti import as_discrete_ss, markov_parameters

__all__ = ["TargetFilter", "as_target_filter"]


class TargetFilter:
    """FIR target filter G_f(q) = N_1 q^-1 + ... + N_nf q^-nf.

    G_f carries the modeling information RCAC needs: the sign and size of the
    leading Markov parameter, the relative degree (leading zero taps) and any
    nonminimum-phase zeros of G_zu (ALGORITHMS.md, "RCAC, the one-step form").

    Parameters
    ----------
    Nf : array_like, shape (nf,) or (nf, lz, lu)
        Numerator coefficients N_1..N_nf. A 1-D array is SISO: ``[1, -1.2]``
        is G_f = q^-1 - 1.2 q^-2 (a zero at 1.2). A scalar is ``[Nf]``.

    Attributes
    ----------
    Nf : ndarray, shape (nf, lz, lu)
    nf, lz, lu : int
    """

    def __init__(self, Nf, *, owner: str = "TargetFilter"):
        N = _as_numerators(Nf, owner)
        self.Nf = N
        self.nf, self.lz, self.lu = N.shape

    @classmethod
    def from_markov(cls, sys, nf: int, *, owner: str = "TargetFilter") -> "TargetFilter":
        """G_f with N_i = H_i, the first `nf` Markov parameters of `sys`."""
        return cls(markov_parameters(sys, nf), owner=owner)

    def frequency_response(self, omega) -> np.ndarray:
        """G_f(e^{j omega}) for each omega (rad/sample); shape (len(omega), lz, lu)."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        i = np.arange(1, self.nf + 1)
        E = np.exp(-1j * np.outer(omega, i))           # (nw, nf)
        return np.einsum("wi,iab->wab", E, self.Nf)

    def to_control(self, dt=True) -> ct.StateSpace:
        """G_f as a `control.StateSpace` (a shift register of lu * nf states)."""
        nf, lz, lu = self.Nf.shape
        n = nf * lu
        A = np.zeros((n, n))
        A[lu:, :-lu] = np.eye(n - lu)
        B = np.zeros((n, lu))
        B[:lu] = np.eye(lu)
        C = np.hstack(list(self.Nf))
        return ct.ss(A, B, C, np.zeros((lz, lu)), dt=dt)

    def __repr__(self) -> str:
        if self.lz == self.lu == 1:
            return f"TargetFilter({np.array2string(self.Nf[:, 0, 0], precision=4)})"
        return f"TargetFilter(nf={self.nf}, lz={self.lz}, lu={self.lu})"


def as_target_filter(Nf, owner: str = "RCAC") -> TargetFilter:
    """Accept numerators, a `TargetFilter` or an FIR python-control system."""
    if isinstance(Nf, TargetFilter):
        return Nf
    return TargetFilter(Nf, owner=owner)


def _as_numerators(Nf, owner: str) -> np.ndarray:
    if isinstance(Nf, ct.LTI) or (isinstance(Nf, tuple) and len(Nf) == 4):
        N = _fir_coefficients(Nf, owner)
    else:
        check_real_kind(owner, "Nf", Nf, "an array of shape (nf,) or (nf, lz, lu)")
        try:
            N = np.asarray(Nf, dtype=float)
        except (TypeError, ValueError):
            raise fail(owner, "Nf", "an array of shape (nf,) or (nf, lz, lu), or an FIR system",
                       Nf) from None
        if N.ndim == 0:
            N = N.reshape(1, 1, 1)
        elif N.ndim == 1:
            N = N.reshape(-1, 1, 1)
        elif N.ndim != 3:
            raise fail(owner, "Nf", "an array of shape (nf,) or (nf, lz, lu)", f"shape {N.shape}")
    if N.shape[0] < 1 or N.shape[1] < 1 or N.shape[2] < 1:
        raise fail(owner, "Nf", "nonempty, shape (nf,) or (nf, lz, lu)", f"shape {N.shape}")
    if not np.all(np.isfinite(N)):
        raise fail(owner, "Nf", "finite", N)
    if not np.any(N):
        raise fail(owner, "Nf", "not all zero (G_f = 0 carries no information)", N)
    return np.ascontiguousarray(N)


def _fir_coefficients(sys, owner: str) -> np.ndarray:
    """Exact FIR taps of a strictly proper system whose poles are all at 0."""
    ss = as_discrete_ss(sys, owner, "Nf")
    if np.any(ss.D):
        raise fail(owner, "Nf", "strictly proper (G_f = N_1 q^-1 + ...)", "a system with D != 0")
    n = ss.nstates
    if n and np.any(np.linalg.matrix_power(ss.A, n)):
        raise fail(owner, "Nf",
                   "an FIR system (all poles at 0); for an IIR model pass "
                   "rc.markov_parameters(sys, nf)", "a system with nonzero poles")
    H = markov_parameters(ss, max(n, 1))
    nz = np.flatnonzero(np.any(H.reshape(H.shape[0], -1), axis=1))
    return H[: (nz[-1] + 1 if nz.size else 1)]
