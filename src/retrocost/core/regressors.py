"""Regressors: the signal history that builds Phi(k), with u(k) = Phi(k) theta.

A regressor owns a vector phi(k) of past signals and a *structure map* ``S`` of
shape (lu, ltheta): ``Phi[a, t] = phi[S[a, t]]`` where ``S[a, t] >= 0`` and 0
elsewhere. The dense RCAC structure Phi = I_lu kron phi' is one map; PID-like
and sparse structures are others, so the engine never needs to know which.
"""

from __future__ import annotations

import numpy as np

from .._validation import check_int, fail
from ._kernels import REG_DENSE, dense_phi
from .base import StateAttributes

__all__ = ["Regressor", "DenseRegressor", "kron_structure", "diagonal_structure"]


def kron_structure(lu: int, lphi: int) -> np.ndarray:
    """Structure map of Phi = I_lu kron phi' (ltheta = lu * lphi)."""
    S = -np.ones((lu, lu * lphi), dtype=np.int64)
    for a in range(lu):
        S[a, a * lphi:(a + 1) * lphi] = np.arange(lphi)
    return S


def diagonal_structure(nc: int, n: int, integrator: bool) -> np.ndarray:
    """Structure map of a decentralized dense regressor (lu = ly = lz = n).

    Output a sees only its own channel: u_a(k-1..k-nc), y_a(k-k0..), g_a(k); each
    channel has 2 nc + integrator parameters (ltheta = n (2 nc + integrator)).
    """
    per = 2 * nc + (1 if integrator else 0)
    S = -np.ones((n, n * per), dtype=np.int64)
    for a in range(n):
        idx = [i * n + a for i in range(nc)] + [nc * n + i * n + a for i in range(nc)]
        if integrator:
            idx.append(2 * nc * n + a)
        S[a, a * per:(a + 1) * per] = idx
    return S


class Regressor(StateAttributes):
    """Base class: holds signal history and produces phi(k).

    Subclasses set ``lu``, ``ly``, ``lz``, ``lphi``, ``S`` and implement
    `reset` and `advance`. ``ltheta = S.shape[1]``.

    The state is the float arrays named in ``_state_names``. Inside an
    `AdaptiveSubsystem` they live in the engine's packed buffer: after the
    engine's `reset` the attributes are views of it, so `advance` must update
    them in place (``self.h[1:] = self.h[:-1]``); an array replaced by a new
    one is copied back into the buffer after each step (slower, still exact).
    `get_state` / `set_state` / `state_vector` come from `StateAttributes`
    (``set_state`` writes in place).
    """

    lu: int
    ly: int
    lz: int
    lphi: int
    S: np.ndarray
    _state_names: tuple = ()

    @property
    def ltheta(self) -> int:
        return self.S.shape[1]

    def reset(self) -> None:
        raise NotImplementedError

    def advance(self, u_prev: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Take u(k-1), y(k), z(k); return phi(k) (a view kept by the regressor)."""
        raise NotImplementedError

    def Phi_of(self, phi: np.ndarray) -> np.ndarray:
        """Phi for a given phi, shape (lu, ltheta)."""
        Phi = np.zeros(self.S.shape)
        mask = self.S >= 0
        Phi[mask] = phi[self.S[mask]]
        return Phi

    def kernel_spec(self):
        """How the compiled kernels advance this regressor, or None (Python `advance`).

        A tuple (kind, (p0, p1, p2), array names) for the kernel's own
        implementation (`core._kernels`); subclasses that override `advance`
        must return None.
        """
        return None

    def _state_attr_names(self) -> tuple:
        return tuple(self._state_names)

    def _assign_state(self, name: str, value) -> None:
        getattr(self, name)[...] = value          # in place: may be a view of an engine


class DenseRegressor(Regressor):
    """phi(k) = [u(k-1); ...; u(k-nc); y(k-k0); ...; y(k-k0-nc+1); g(k)].

    The controller is u(k) = sum_i P_i u(k-i) + sum_i Q_i y(k-k0-i+1) (+ K g(k)),
    Phi(k) = I_lu kron phi(k)' (ALGORITHMS.md, one-step form).

    Parameters
    ----------
    nc : int
        Controller order (number of u taps and of y taps), nc >= 0; nc = 0
        needs the integrator (phi = g: the parameter estimator of RCMR).
    lu, ly, lz : int
        Sizes of u, y and z.
    k0 : {0, 1}
        1: strictly proper (newest y tap is y(k-1)); 0: exactly proper (y(k)).
    integrator : bool
        Append g(k) = sum_{i <= k-k0} z(i) (lz entries).
    structure : {"full", "diagonal"}
        "full": Phi = I_lu kron phi'. "diagonal" (lu = ly = lz): each output
        sees only its own channel's signals, a decentralized controller or
        estimator (`diagonal_structure`); the coupling then lives only in G_f.
    """

    _state_names = ("uh", "yh", "g", "phi")

    def __init__(self, nc: int, lu: int, ly: int, lz: int, k0: int = 1,
                 integrator: bool = False, *, structure: str = "full",
                 owner: str = "DenseRegressor"):
        self.nc = check_int(owner, "nc", nc, minimum=0)
        self.lu = check_int(owner, "lu", lu, minimum=1)
        self.ly = check_int(owner, "ly", ly, minimum=1)
        self.lz = check_int(owner, "lz", lz, minimum=1)
        if k0 not in (0, 1) or isinstance(k0, bool):
            raise fail(owner, "k0", "0 (exactly proper) or 1 (strictly proper)", k0)
        self.k0 = int(k0)
        if not isinstance(integrator, (bool, np.bool_)):
            raise fail(owner, "integrator", "True or False", integrator)
        self.integrator = bool(integrator)
        self.lphi = self.nc * (self.lu + self.ly) + (self.lz if self.integrator else 0)
        if self.lphi == 0:
            raise fail(owner, "nc", ">= 1 unless integrator=True (phi would be empty)", nc)
        if structure not in ("full", "diagonal"):
            raise fail(owner, "structure", "'full' or 'diagonal'", structure)
        self.structure = structure
        if structure == "full":
            self.S = kron_structure(self.lu, self.lphi)
        else:
            if not self.lu == self.ly == self.lz:
                raise fail(owner, "structure", "'full' unless lu = ly = lz (diagonal)",
                           f"lu={lu}, ly={ly}, lz={lz}")
            self.S = diagonal_structure(self.nc, self.lu, self.integrator)
        self.reset()

    def reset(self) -> None:
        self.uh = np.zeros((self.nc, self.lu))
        self.yh = np.zeros((self.nc, self.ly))
        self.g = np.zeros(self.lz)
        self.phi = np.zeros(self.lphi)

    def advance(self, u_prev, y, z):
        dense_phi(self.uh, self.yh, self.g, u_prev, y, z, self.k0, self.integrator, self.phi)
        return self.phi

    def kernel_spec(self):
        if type(self).advance is not DenseRegressor.advance:
            return None
        return REG_DENSE, (self.nc, self.k0, int(self.integrator)), ("uh", "yh", "g", "phi")
