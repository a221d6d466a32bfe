"""Dual spring-mass-damper (dissertation ch. VIII, Fig. 8.2; numbers reconstructed).

Two masses in a chain: the wall, spring k1 and damper c1, mass m1, spring k2
and damper c2, mass m2. Forces f1, f2 act on the masses. The state is
x = [q1, q2, q1', q2'] (positions in m, velocities in m/s).

The seed gives only the caption "Dual spring-mass-damper system" and the two
example titles (minimum-phase and nonminimum-phase measurement maps); the
masses, stiffnesses, damping, sample time and measurement maps below are
reconstructed (docs/ch08-state-estimation.md):

- ``"mp"``: y = q1, the position of the mass that the force f1 drives
  (collocated; every discrete zero inside the unit circle);
- ``"nmp"``: y = q1 - 2 q2, a mixed position reading whose map from f1 has
  the continuous-time zero s = +1.28 (the discrete zero 1.90 at the default
  sample time), a nonminimum-phase map.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .._validation import as_real_array, check_real, fail

__all__ = ["dual_smd", "SMD_MASSES", "SMD_STIFFNESS", "SMD_DAMPING", "SMD_DT",
           "SMD_NMP_WEIGHT"]

SMD_MASSES = (1.0, 1.0)        # kg, reconstructed
SMD_STIFFNESS = (1.0, 1.0)     # N/m, reconstructed (modes at 0.618 and 1.618 rad/s)
SMD_DAMPING = (0.5, 0.5)       # N s/m, reconstructed (damping ratios 0.15 and 0.40)
SMD_DT = 0.5                   # s, reconstructed sample time (zero-order hold)
SMD_NMP_WEIGHT = 2.0           # y = q1 - 2 q2 gives the zero s = +1.28 (reconstructed)

_MEASUREMENTS = ("mp", "nmp")


def dual_smd(measurement: str = "mp", *, masses=SMD_MASSES, stiffness=SMD_STIFFNESS,
             damping=SMD_DAMPING, dt: float | None = SMD_DT) -> ct.StateSpace:
    """Dual spring-mass-damper with forces on both masses.

    Parameters
    ----------
    measurement : {"mp", "nmp"}
        ``"mp"``: y = q1 (minimum phase from f1); ``"nmp"``: y = q1 - 2 q2
        (nonminimum phase from f1).
    masses, stiffness, damping : pair of float
        (m1, m2) in kg, (k1, k2) in N/m, (c1, c2) in N s/m; spring and damper
        i sit between mass i and mass i-1 (the wall for i = 1).
    dt : float or None
        Sample time in s of the zero-order-hold discretization; ``None``
        returns the continuous-time system.

    Returns
    -------
    sys : control.StateSpace
        4 states [q1, q2, q1', q2'], 2 inputs [f1, f2] (N), 1 output (m).

    Examples
    --------
    >>> G = rc.systems.dual_smd("nmp")
    >>> bool(np.max(np.abs(ct.zeros(G[0, 0]))) > 1)   # a zero outside the unit circle
    True
    """
    owner = "dual_smd"
    if measurement not in _MEASUREMENTS:
        raise fail(owner, "measurement", "'mp' or 'nmp'", measurement)
    m1, m2 = (_positive(owner, "masses", v) for v in _pair(owner, "masses", masses))
    k1, k2 = (_positive(owner, "stiffness", v) for v in _pair(owner, "stiffness", stiffness))
    c1, c2 = (check_real(owner, "damping", v, low=0.0) for v in _pair(owner, "damping", damping))
    M = np.diag([m1, m2])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    D = np.array([[c1 + c2, -c2], [-c2, c2]])
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ D]])
    B = np.vstack([np.zeros((2, 2)), Mi])
    C = (np.array([[1.0, 0.0, 0.0, 0.0]]) if measurement == "mp"
         else np.array([[1.0, -SMD_NMP_WEIGHT, 0.0, 0.0]]))
    sys = ct.ss(A, B, C, np.zeros((1, 2)), states=["q1", "q2", "q1dot", "q2dot"],
                inputs=["f1", "f2"], outputs=["y"])
    if dt is None:
        return sys
    dt = check_real(owner, "dt", dt, low=0.0, low_open=True)
    return ct.c2d(sys, dt, method="zoh")


def _pair(owner, name, value):
    arr = as_real_array(owner, name, value, finite=False, rule="a pair of numbers").reshape(-1)
    if arr.size != 2:
        raise fail(owner, name, "a pair of numbers", value)
    return [float(v) for v in arr]


def _positive(owner, name, value):
    return check_real(owner, name, value, low=0.0, low_open=True)
