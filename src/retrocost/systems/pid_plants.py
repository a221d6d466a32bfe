"""Plants of the chapter XI (adaptive PID) experiments, reconstructed.

The seed gives only the example titles of section 11.4 (integrator, integrator
with windup, ..., MIMO coupled channels); these plants are ours and are
described in docs/ch11-adaptive-pid.md. Each is in controller canonical form
(``ct.ss`` of a transfer function), so two plants of the same order share the
meaning of their states and a run can switch from one to the other.
"""

from __future__ import annotations

import control as ct

from .._validation import check_real, fail

__all__ = ["lightly_damped", "slow_lag"]


def lightly_damped(gain: float = 1.0, wn: float = 1.0, zeta: float = 0.1,
                   dt: float = 0.5) -> ct.StateSpace:
    """ZOH discretization of gain wn^2 / (s^2 + 2 zeta wn s + wn^2).

    Defaults: DC gain 1, wn = 1 rad/s, zeta = 0.1 (peak 5x the DC gain), sampled
    at dt = 0.5 s (about 12.6 samples per period); relative degree 1 with
    H1 = 0.118, H2 = 0.313.
    """
    owner = "lightly_damped"
    gain = _nonzero(owner, "gain", gain)
    wn = check_real(owner, "wn", wn, low=0.0, low_open=True)
    zeta = check_real(owner, "zeta", zeta, low=0.0)
    dt = check_real(owner, "dt", dt, low=0.0, low_open=True)
    Gc = ct.tf([gain * wn ** 2], [1.0, 2.0 * zeta * wn, wn ** 2])
    return ct.ss(ct.c2d(Gc, dt, "zoh"))


def slow_lag(b: float = 0.1, pole: float = 0.95) -> ct.StateSpace:
    """First-order lag b / (q - pole): DC gain b / (1 - pole) = 2, H1 = b = 0.1.

    Slow (time constant about 20 samples) and close to an integrator, so a
    step that saturates the actuator keeps an integrating controller saturated
    for long: the integrator-windup case.
    """
    b = _nonzero("slow_lag", "b", b)
    pole = check_real("slow_lag", "pole", pole)
    return ct.ss(ct.tf([b], [1.0, -pole], dt=True))


def _nonzero(owner, name, value) -> float:
    v = check_real(owner, name, value)
    if v == 0.0:
        raise fail(owner, name, "nonzero", value)
    return v
