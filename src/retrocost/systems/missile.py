"""Pitch-plane missile benchmark: airframe, fin actuator, three-loop autopilot, PN guidance.

The airframe is the tail-controlled pitch-axis model of Mracek & Cloutier
(1997), with the coefficients and constants listed in ALGORITHMS.md
("Benchmark facts"):

    Cz = cz_scale * (an a^3 + bn a|a| + cn (2 - M/3) a + dn delta) + cz_bias
    Cm = am a^3 + bm a|a| + cm (-7 + 8 M / 3) a + dm delta + em q

(``cz_scale`` = 1 and ``cz_bias`` = 0 nominally: the affine perturbation of the
chapter X captions). Angles are in rad, q in rad/s, lengths in m, time in s.
The point-mass equations in wind axes, with Qbar = rho V^2 / 2, V = Vs M, the
body-z force Fz = Qbar S Cz (z_b down) and the axial drag Fa = Qbar S Ca:

    gamma' = -(Fz cos a + Fa sin a) / (m V) - g cos(gamma) / V
    alpha' = q - gamma'
    q'     = Qbar S d Cm / Iyy
    M'     = [(Fz sin a - Fa cos a) / m - g sin(gamma)] / Vs
    h' = V sin(gamma),  x' = V cos(gamma)

The fin actuator is w^2 / (s^2 + 2 zeta w s + w^2) with rate and position
limits; the whole is integrated by fixed-step RK4 at the autopilot rate with
the fin command held (zero-order hold). See docs/ch10-missile.md for what is
transcribed and what is reconstructed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import control as ct
import numpy as np

from .._validation import as_finite_vector, check_real, fail
from ..core.base import StreamingBase
from ..plotting import new_figure
from . import _missile_kernels as K

__all__ = ["G0", "Aerodynamics", "ExponentialAtmosphere", "FinActuator", "PitchMissile",
           "ThreeLoopAutopilot", "ProportionalNavigation", "EngagementGeometry",
           "EngagementResult", "linear_closed_loop", "simulate_engagement", "plot_engagements"]

G0 = 9.80665
"""Standard gravity, m/s^2."""

DEFAULT_REAL_POLE = -5.0        # 1/s: time constant 0.2 s (reconstructed)
DEFAULT_POLES = (20.0, 0.8)     # rad/s, damping of the fast pair (reconstructed)

_OWNER = "missile"


def _real(owner, name, value, **kw) -> float:
    return check_real(owner, name, value, **kw)


@dataclass(frozen=True)
class Aerodynamics:
    """Aerodynamic coefficients of the Mracek-Cloutier pitch-axis missile.

    Parameters
    ----------
    an, bn, cn, dn : float
        Normal-force coefficients (Cz, body-z positive down; dimensionless).
    am, bm, cm, dm, em : float
        Pitching-moment coefficients (em multiplies q in rad/s).
    Ca : float
        Axial drag coefficient (acts along -x_b).
    cz_scale, cz_bias : float
        Affine perturbation Cz -> cz_scale Cz + cz_bias (1 and 0 nominally).

    Examples
    --------
    >>> aero = rc.systems.missile.Aerodynamics()
    >>> round(float(aero.Cz(0.1, 3.0, 0.0)), 4)
    -1.2626
    """

    an: float = 19.373
    bn: float = -31.023
    cn: float = -9.717
    dn: float = -1.948
    am: float = 40.44
    bm: float = -64.015
    cm: float = 2.922
    dm: float = -11.803
    em: float = -1.719
    Ca: float = 0.3
    cz_scale: float = 1.0
    cz_bias: float = 0.0

    def __post_init__(self):
        for name in ("an", "bn", "cn", "dn", "am", "bm", "cm", "dm", "em", "Ca", "cz_bias"):
            _real("Aerodynamics", name, getattr(self, name))
        _real("Aerodynamics", "cz_scale", self.cz_scale, low=0.0, low_open=True)

    def Cz(self, alpha, mach, delta):
        """Normal-force coefficient (array_like inputs broadcast)."""
        a = np.asarray(alpha, dtype=float)
        cz = (self.an * a ** 3 + self.bn * a * np.abs(a)
              + self.cn * (2.0 - np.asarray(mach) / 3.0) * a + self.dn * np.asarray(delta))
        return self.cz_scale * cz + self.cz_bias

    def Cm(self, alpha, mach, delta, q):
        """Pitching-moment coefficient (array_like inputs broadcast)."""
        a = np.asarray(alpha, dtype=float)
        return (self.am * a ** 3 + self.bm * a * np.abs(a)
                + self.cm * (-7.0 + 8.0 * np.asarray(mach) / 3.0) * a
                + self.dm * np.asarray(delta) + self.em * np.asarray(q))

    def perturbed(self, *, cz_scale: float = 1.0, cz_bias: float = 0.0,
                  cm_scale=1.0) -> "Aerodynamics":
        """Off-nominal coefficients: Cz affine, Cm terms scaled.

        Parameters
        ----------
        cz_scale, cz_bias : float
            Cz_true = cz_scale * Cz + cz_bias (composed with the current ones).
        cm_scale : float or sequence of 5 floats
            Factors on (am, bm, cm, dm, em); one number scales all five.
        """
        s = np.broadcast_to(np.asarray(cm_scale, dtype=float), (5,)) \
            if np.ndim(cm_scale) == 0 else np.asarray(cm_scale, dtype=float)
        if s.shape != (5,) or not np.all(np.isfinite(s)):
            raise fail("Aerodynamics.perturbed", "cm_scale", "a number or 5 finite numbers",
                       cm_scale)
        _real("Aerodynamics.perturbed", "cz_scale", cz_scale, low=0.0, low_open=True)
        _real("Aerodynamics.perturbed", "cz_bias", cz_bias)
        return replace(self, am=self.am * s[0], bm=self.bm * s[1], cm=self.cm * s[2],
                       dm=self.dm * s[3], em=self.em * s[4],
                       cz_scale=self.cz_scale * cz_scale,
                       cz_bias=self.cz_bias * cz_scale + cz_bias)

    def as_array(self) -> np.ndarray:
        """[an, bn, cn, dn, am, bm, cm, dm, em, Ca, cz_scale, cz_bias]."""
        return np.array([self.an, self.bn, self.cn, self.dn, self.am, self.bm, self.cm,
                         self.dm, self.em, self.Ca, self.cz_scale, self.cz_bias])


@dataclass(frozen=True)
class ExponentialAtmosphere:
    """rho(h) = rho0 exp(-h / scale_height), with a constant speed of sound.

    Parameters
    ----------
    rho0 : float
        Sea-level density, kg/m^3.
    scale_height : float
        m; 9300 m follows the standard atmosphere within a few percent below 11 km.
    sound_speed : float
        Speed of sound Vs, m/s (315.9 m/s, the benchmark's 20 000 ft value).
    """

    rho0: float = 1.225
    scale_height: float = 9300.0
    sound_speed: float = 315.9

    def __post_init__(self):
        for name in ("rho0", "scale_height", "sound_speed"):
            _real("ExponentialAtmosphere", name, getattr(self, name), low=0.0, low_open=True)

    def density(self, h):
        """Air density at altitude h (m), kg/m^3."""
        return self.rho0 * np.exp(-np.asarray(h, dtype=float) / self.scale_height)


@dataclass(frozen=True)
class FinActuator:
    """Second-order fin actuator w^2 / (s^2 + 2 zeta w s + w^2) with limits.

    Parameters
    ----------
    omega : float
        Natural frequency, rad/s (150 in the benchmark).
    zeta : float
        Damping ratio (0.7).
    rate_limit : float
        |delta'| limit, rad/s (500 deg/s, reconstructed).
    limit : float
        |delta| limit, rad (30 deg); the command is limited too.
    """

    omega: float = 150.0
    zeta: float = 0.7
    rate_limit: float = math.radians(500.0)
    limit: float = math.radians(30.0)

    def __post_init__(self):
        for name in ("omega", "zeta", "rate_limit", "limit"):
            _real("FinActuator", name, getattr(self, name), low=0.0, low_open=True)


@dataclass(frozen=True)
class PitchMissile:
    """Nonlinear pitch-plane missile with its fin actuator (8 states).

    State x = [alpha (rad), q (rad/s), M, gamma (rad), h (m), x (m), delta (rad),
    delta' (rad/s)]; input the fin command delta_c (rad); outputs
    [a_n (m/s^2), q (rad/s)], with a_n = -Qbar S Cz / m the body-normal specific
    force an accelerometer at the centre of mass reads (positive nose-up side).

    Parameters
    ----------
    aero : Aerodynamics
    atmosphere : ExponentialAtmosphere
    actuator : FinActuator
    S : float
        Reference area, m^2 (0.0409).
    d : float
        Reference length (diameter), m (0.2286).
    mass : float
        kg (204.02).
    Iyy : float
        Pitch moment of inertia, kg m^2 (247.438).
    g : float
        Gravity, m/s^2.

    Examples
    --------
    >>> msl = rc.systems.missile.PitchMissile()
    >>> x0 = msl.initial_state(mach=3.0, altitude=6000.0)
    >>> msl.dynamics(0.0, x0, 0.0).shape
    (8,)
    """

    aero: Aerodynamics = field(default_factory=Aerodynamics)
    atmosphere: ExponentialAtmosphere = field(default_factory=ExponentialAtmosphere)
    actuator: FinActuator = field(default_factory=FinActuator)
    S: float = 0.0409
    d: float = 0.2286
    mass: float = 204.02
    Iyy: float = 247.438
    g: float = G0

    state_names = ("alpha", "q", "mach", "gamma", "h", "x", "delta", "delta_dot")
    nstates = 8

    def __post_init__(self):
        for name, cls in (("aero", Aerodynamics), ("atmosphere", ExponentialAtmosphere),
                          ("actuator", FinActuator)):
            if not isinstance(getattr(self, name), cls):
                raise fail("PitchMissile", name, f"a {cls.__name__}",
                           type(getattr(self, name)).__name__)
        for name in ("S", "d", "mass", "Iyy"):
            _real("PitchMissile", name, getattr(self, name), low=0.0, low_open=True)
        _real("PitchMissile", "g", self.g, low=0.0)
        object.__setattr__(self, "_p", self._pvec())

    def _pvec(self) -> np.ndarray:
        a, act, atm = self.aero, self.actuator, self.atmosphere
        p = np.zeros(K.NP)
        p[:12] = a.as_array()
        p[K.S_], p[K.D_], p[K.MASS], p[K.IYY], p[K.GRAV] = self.S, self.d, self.mass, \
            self.Iyy, self.g
        p[K.RHO0], p[K.HSCALE], p[K.VS] = atm.rho0, atm.scale_height, atm.sound_speed
        p[K.WACT], p[K.ZACT], p[K.RATE], p[K.LIM] = act.omega, act.zeta, act.rate_limit, \
            act.limit
        return p

    @property
    def params(self) -> np.ndarray:
        """The parameter vector the compiled kernels read (a copy)."""
        return self._p.copy()

    def with_changes(self, **changes) -> "PitchMissile":
        """A copy with some fields replaced (e.g. ``aero=...``, ``actuator=...``)."""
        return replace(self, **changes)

    # -- dynamics -------------------------------------------------------
    def initial_state(self, *, mach: float, altitude: float, gamma: float = 0.0,
                      alpha: float = 0.0, q: float = 0.0, x: float = 0.0) -> np.ndarray:
        """State vector with the fin at rest at zero."""
        _real("PitchMissile", "mach", mach, low=0.0, low_open=True)
        return np.array([alpha, q, mach, gamma, altitude, x, 0.0, 0.0], dtype=float)

    def dynamics(self, t, x, u, params=None) -> np.ndarray:
        """x' for state `x` (8,) and fin command `u` (rad); python-control signature."""
        x = np.asarray(x, dtype=float).reshape(self.nstates)
        out = np.empty(self.nstates)
        K.missile_rhs(self._p, x, float(np.asarray(u, dtype=float).reshape(-1)[0]), out)
        return out

    def output(self, t, x, u=None, params=None) -> np.ndarray:
        """[a_n (m/s^2), q (rad/s)]."""
        x = np.asarray(x, dtype=float).reshape(self.nstates)
        return np.array([K.normal_acceleration(self._p, x), x[1]])

    def step(self, x, delta_c: float, dt: float) -> np.ndarray:
        """One RK4 step of length dt with the fin command held; returns the new state."""
        x = np.array(x, dtype=float).reshape(self.nstates)
        K.rk4_step(self._p, x, float(delta_c), float(dt), np.empty((5, self.nstates)))
        return x

    def nlsys(self, name: str = "missile") -> ct.NonlinearIOSystem:
        """The airframe as a continuous-time `control.NonlinearIOSystem` (no limits projection)."""
        return ct.nlsys(self.dynamics, self.output, inputs=["delta_c"], outputs=["a_n", "q"],
                        states=list(self.state_names), name=name)

    def linearize(self, *, mach: float, altitude: float, alpha: float = 0.0,
                  delta: float = 0.0, gamma: float = 0.0, eps: float = 1e-7) -> ct.StateSpace:
        """Short-period linearization with the actuator, at a flight condition.

        States [alpha, q, delta, delta'], input delta_c, outputs [a_n, q]; Mach,
        altitude and flight-path angle are frozen (the short-period
        approximation). Central differences of the nonlinear model.

        Returns
        -------
        sys : control.StateSpace (continuous time)
        """
        _real("PitchMissile.linearize", "mach", mach, low=0.0, low_open=True)
        _real("PitchMissile.linearize", "altitude", altitude)
        x0 = self.initial_state(mach=mach, altitude=altitude, gamma=gamma, alpha=alpha)
        x0[6] = delta
        idx = [0, 1, 6, 7]

        def f(xs, u):
            x = x0.copy()
            x[idx] = xs
            return self.dynamics(0.0, x, u)[idx]

        def h(xs, u):
            x = x0.copy()
            x[idx] = xs
            return self.output(0.0, x)

        xs0 = x0[idx]
        A = np.zeros((4, 4))
        C = np.zeros((2, 4))
        for j in range(4):
            e = np.zeros(4)
            e[j] = eps
            A[:, j] = (f(xs0 + e, delta) - f(xs0 - e, delta)) / (2 * eps)
            C[:, j] = (h(xs0 + e, delta) - h(xs0 - e, delta)) / (2 * eps)
        B = ((f(xs0, delta + eps) - f(xs0, delta - eps)) / (2 * eps)).reshape(4, 1)
        return ct.ss(A, B, C, np.zeros((2, 1)), states=["alpha", "q", "delta", "delta_dot"],
                     inputs=["delta_c"], outputs=["a_n", "q"])

    def speed(self, mach: float) -> float:
        """V = Vs M, m/s."""
        return self.atmosphere.sound_speed * mach


class ThreeLoopAutopilot(StreamingBase):
    """Classical three-loop acceleration autopilot (rate, synthetic attitude, acceleration).

    delta_c(k) = KR (wI xi(k) - q(k)),
    xi(k+1) = xi(k) + dt (KA (KDC a_c(k) - a_n(k)) - q(k)).

    Parameters
    ----------
    KA : float
        Acceleration-loop gain, rad/s per m/s^2.
    wI : float
        Synthetic-attitude integrator gain, 1/s.
    KR : float
        Rate-loop gain, rad of fin per rad/s (sign included).
    KDC : float
        Command gain for unit steady-state acceleration.
    dt : float
        Autopilot sample time, s.

    Attributes
    ----------
    xi : float
        Integrator state (rad).
    design_info : dict
        Filled by `design` (flight condition, placed poles).
    """

    _state_attrs = ("xi",)

    def __init__(self, KA, wI, KR, KDC, dt):
        own = "ThreeLoopAutopilot"
        self.KA = _real(own, "KA", KA)
        self.wI = _real(own, "wI", wI)
        self.KR = _real(own, "KR", KR)
        self.KDC = _real(own, "KDC", KDC)
        self.dt = _real(own, "dt", dt, low=0.0, low_open=True)
        self.design_info: dict = {}
        self.reset()

    def reset(self) -> None:
        """Zero the integrator."""
        self.xi = 0.0

    def step(self, a_c: float, a_n: float, q: float) -> float:
        """Fin command for command a_c, measured a_n (m/s^2) and q (rad/s)."""
        a_c, a_n, q = (float(as_finite_vector("ThreeLoopAutopilot", name, v, 1)[0])
                       for name, v in (("a_c", a_c), ("a_n", a_n), ("q", q)))
        dc = self.KR * (self.wI * self.xi - q)
        self.xi += self.dt * (self.KA * (self.KDC * a_c - a_n) - q)
        return float(dc)

    def gains(self) -> np.ndarray:
        """[KA, wI, KR, KDC]."""
        return np.array([self.KA, self.wI, self.KR, self.KDC])

    def to_control(self) -> ct.StateSpace:
        """The autopilot as a discrete `control.StateSpace`: [a_c, a_n, q] -> delta_c."""
        A = [[1.0]]
        B = [[self.dt * self.KA * self.KDC, -self.dt * self.KA, -self.dt]]
        C = [[self.KR * self.wI]]
        D = [[0.0, 0.0, -self.KR]]
        return ct.ss(A, B, C, D, dt=self.dt, inputs=["a_c", "a_n", "q"], outputs=["delta_c"],
                     states=["xi"], name="autopilot")

    @classmethod
    def design(cls, missile: PitchMissile, *, mach: float = 3.0, altitude: float = 6096.0,
               poles=None, dt: float = 0.005) -> "ThreeLoopAutopilot":
        """Place the poles of the three-loop autopilot at a trim point.

        The short-period model (actuator neglected) in states [alpha, q, theta],
        theta' = q, with a_n = V (theta' - alpha') (the flight-path rate), makes
        the three-loop law a full state feedback delta = -K [alpha, q, theta]
        (Mracek & Ridgely's equivalence); `control.place` gives K and

            KR = k_q,  wI = (k_theta + k_alpha) / k_q,
            KA = -k_alpha / (V (k_theta + k_alpha)).

        KDC then makes the steady-state gain of the linearized loop (with
        actuator) from a_c to a_n equal to one.

        Parameters
        ----------
        missile : PitchMissile
        mach, altitude : float
            Trim point (alpha = 0, delta = 0).
        poles : array_like of 3 complex, optional
            Closed-loop poles, rad/s (default: -5 and 20 rad/s at zeta 0.8,
            which the actuator and the sampling move to about zeta 0.67).
        dt : float
            Sample time, s.
        """
        own = "ThreeLoopAutopilot.design"
        if poles is None:
            wn, zeta = DEFAULT_POLES
            poles = [DEFAULT_REAL_POLE, complex(-zeta * wn, wn * math.sqrt(1 - zeta ** 2)),
                     complex(-zeta * wn, -wn * math.sqrt(1 - zeta ** 2))]
        poles = np.asarray(poles, dtype=complex)
        if poles.shape != (3,) or np.any(poles.real >= 0):
            raise fail(own, "poles", "3 poles in the open left half plane", poles)
        lin = missile.linearize(mach=mach, altitude=altitude)
        A4 = np.asarray(lin.A)
        Za, Zd = A4[0, 0], A4[0, 2]
        Ma, Mq, Md = A4[1, 0], A4[1, 1], A4[1, 2]
        A = np.array([[Za, 1.0, 0.0], [Ma, Mq, 0.0], [0.0, 1.0, 0.0]])
        B = np.array([[Zd], [Md], [0.0]])
        Kf = np.asarray(ct.place(A, B, poles)).ravel()
        ka, kq, kth = Kf
        V = missile.speed(mach)
        KR = kq
        wI = (kth + ka) / kq
        KA = -ka / (V * (kth + ka))
        ap = cls(KA, wI, KR, 1.0, dt)
        cl = linear_closed_loop(lin, ap)
        dc = float(np.asarray(ct.dcgain(cl[0, 0])).real)
        if not np.isfinite(dc) or dc == 0.0:
            raise fail(own, "poles", "poles giving a finite nonzero DC gain", poles)
        ap.KDC = 1.0 / dc
        ap.design_info = {"mach": mach, "altitude": altitude, "poles": poles,
                          "K": Kf, "speed": V, "design_A": A, "design_B": B}
        return ap

    def __repr__(self) -> str:
        return (f"ThreeLoopAutopilot(KA={self.KA:.4g}, wI={self.wI:.4g}, KR={self.KR:.4g}, "
                f"KDC={self.KDC:.4g}, dt={self.dt:g})")


def linear_closed_loop(lin: ct.StateSpace, autopilot: ThreeLoopAutopilot) -> ct.StateSpace:
    """Discrete linear closed loop of the autopilot and a linearized missile.

    The continuous model `lin` (from `PitchMissile.linearize`) is sampled with
    a zero-order hold at the autopilot's dt and closed with the autopilot.

    Returns
    -------
    sys : control.StateSpace, discrete
        Inputs [a_c, u] (u is added to the fin command), outputs [a_n, q,
        delta_c] (delta_c the total fin command).
    """
    if not isinstance(lin, ct.StateSpace) or not ct.isctime(lin, strict=True):
        raise fail("linear_closed_loop", "lin", "a continuous-time control.StateSpace",
                   type(lin).__name__)
    plant = ct.sample_system(lin, autopilot.dt, method="zoh")
    plant = ct.ss(plant.A, plant.B, plant.C, plant.D, dt=autopilot.dt, inputs=["delta_c"],
                  outputs=["a_n", "q"], name="airframe")
    ap = autopilot.to_control()
    ap = ct.ss(ap.A, ap.B, ap.C, ap.D, dt=autopilot.dt, inputs=["a_c", "a_n", "q"],
               outputs=["delta_ap"], name="autopilot")
    total = ct.summing_junction(inputs=["delta_ap", "u"], output="delta_c", dt=autopilot.dt,
                                name="sum")
    return ct.interconnect([plant, ap, total], inputs=["a_c", "u"],
                           outputs=["a_n", "q", "delta_c"])


@dataclass(frozen=True)
class ProportionalNavigation:
    """True proportional navigation a_c = N Vc lambda' (+ g cos gamma), limited to a_max.

    Parameters
    ----------
    N : float
        Effective navigation ratio (3 to 5).
    a_max : float
        Command limit, m/s^2.
    gravity_compensation : bool
        Add g cos(gamma) so that the missile does not sag.
    """

    N: float = 4.0
    a_max: float = 25.0 * G0
    gravity_compensation: bool = True

    def __post_init__(self):
        _real("ProportionalNavigation", "N", self.N, low=0.0, low_open=True)
        _real("ProportionalNavigation", "a_max", self.a_max, low=0.0, low_open=True)


@dataclass(frozen=True)
class EngagementGeometry:
    """Initial conditions of an engagement in the vertical plane.

    The missile starts at x = 0, altitude `altitude`, Mach `mach`, flight-path
    angle `launch_angle`; the target at (`range`, `altitude + target_altitude`)
    flies at `target_speed` with flight-path angle `target_heading` and pulls a
    normal acceleration `maneuver_g` (in g, positive to its left) from
    `maneuver_time` on.

    Parameters
    ----------
    range : float
        m.
    altitude : float
        m.
    mach : float
    launch_angle : float
        rad.
    target_altitude : float
        Target altitude above the missile's, m.
    target_speed : float
        m/s.
    target_heading : float
        rad (pi: flying toward the missile).
    maneuver_g : float
        g.
    maneuver_time : float
        s.
    """

    range: float = 6000.0
    altitude: float = 6096.0
    mach: float = 3.0
    launch_angle: float = 0.0
    target_altitude: float = 0.0
    target_speed: float = 300.0
    target_heading: float = math.pi
    maneuver_g: float = 0.0
    maneuver_time: float = math.inf

    def __post_init__(self):
        own = "EngagementGeometry"
        _real(own, "range", self.range, low=0.0, low_open=True)
        _real(own, "altitude", self.altitude)
        _real(own, "mach", self.mach, low=0.0, low_open=True)
        _real(own, "launch_angle", self.launch_angle)
        _real(own, "target_altitude", self.target_altitude)
        _real(own, "target_speed", self.target_speed, low=0.0, low_open=True)
        _real(own, "target_heading", self.target_heading)
        _real(own, "maneuver_g", self.maneuver_g)
        if isinstance(self.maneuver_time, bool) or not isinstance(self.maneuver_time,
                                                                  (int, float)) \
                or math.isnan(self.maneuver_time):
            raise fail(own, "maneuver_time", "a real number or inf", self.maneuver_time)


@dataclass
class EngagementResult:
    """One engagement, arrays indexed (time, signal).

    Attributes
    ----------
    time : ndarray, shape (n,)
        s.
    x : ndarray, shape (n, 8)
        Missile state (see `PitchMissile`).
    target : ndarray, shape (n, 3)
        Target [x (m), h (m), gamma (rad)].
    a_c, a_n : ndarray, shape (n,)
        Acceleration command and body-normal acceleration, m/s^2.
    q_meas : ndarray, shape (n,)
        Measured pitch rate (with noise), rad/s.
    delta_ap, delta_c : ndarray, shape (n,)
        Autopilot fin command and total (limited) fin command, rad.
    u : ndarray, shape (n,)
        Augmentation output (zeros without augmentation), rad.
    theta : ndarray, shape (n, ltheta) or None
        Augmentation parameters after each step.
    miss : float
        Closest approach, m.
    t_final : float
        Time of closest approach, s.
    intercepted : bool
        False if the run hit `t_max` before the range started to grow.
    label : str
        Legend name of the run.

    Methods
    -------
    plot(axes=None)
        Trajectories, accelerations and fin commands (`plot_engagements`).

    Examples
    --------
    >>> from retrocost.experiments.ch10_missile import (MissileSetup, _example_case,
    ...                                                 engage)
    >>> res = engage(MissileSetup(), _example_case(), "nominal", "autopilot", q_noise_deg=0)
    >>> res.intercepted, bool(res.miss < 1.0)
    (True, True)
    """

    time: np.ndarray
    x: np.ndarray
    target: np.ndarray
    a_c: np.ndarray
    a_n: np.ndarray
    q_meas: np.ndarray
    delta_ap: np.ndarray
    delta_c: np.ndarray
    u: np.ndarray
    theta: np.ndarray | None
    miss: float
    t_final: float
    intercepted: bool
    label: str = ""

    def plot(self, axes=None):
        """(a) trajectories, (b) acceleration, (c) fin; returns the Figure."""
        return plot_engagements([self], axes=axes)


def plot_engagements(results, *, axes=None, title: str | None = None):
    """Trajectories, acceleration tracking and fin deflection of several engagements."""
    if axes is None:
        fig, axes = new_figure(3, 1, height_per_row=2.3, sharex=False)
    else:
        fig = axes[0].figure
    for res in results:
        lab = res.label or "missile"
        line, = axes[0].plot(res.x[:, 5] / 1e3, res.x[:, 4] / 1e3,
                             label=f"{lab} (miss {res.miss:.3g} m)")
        c = line.get_color()
        axes[1].plot(res.time, res.a_n / G0, color=c, label=f"a_n {lab}")
        axes[1].plot(res.time, res.a_c / G0, ":", color=c, lw=0.9, label=f"a_c {lab}")
        axes[2].plot(res.time, np.degrees(res.delta_c), color=c, label=f"fin {lab}")
    res0 = results[0]
    axes[0].plot(res0.target[:, 0] / 1e3, res0.target[:, 1] / 1e3, "k--", label="target")
    axes[0].set_xlabel("downrange (km)")
    axes[0].set_ylabel("(a) altitude (km)")
    axes[0].legend(fontsize="small")
    axes[0].grid(True, alpha=0.3)
    axes[1].set_ylabel("(b) accel (g)")
    axes[1].legend(fontsize="x-small", ncol=2)
    axes[2].set_ylabel("(c) fin (deg)")
    axes[2].set_xlabel("t (s)")
    for ax in axes[1:]:
        ax.grid(True, alpha=0.3)
    if title:
        axes[0].set_title(title)
    return fig


def simulate_engagement(missile: PitchMissile, autopilot: ThreeLoopAutopilot,
                        guidance: ProportionalNavigation, geometry: EngagementGeometry, *,
                        augmentation=None, q_noise=None, t_max: float = 20.0,
                        record_theta: bool = False, label: str = "") -> EngagementResult:
    """Fly one engagement until closest approach.

    Each autopilot step k: measure a_n(k) and q(k) (+ noise), form the PN
    command a_c(k), the autopilot fin command delta_ap(k) and, if given, the
    augmentation's u(k) = augmentation.step(a_c, a_n, q_meas, u_applied); the
    fin command delta_c = sat(delta_ap + u) is held over the step while RK4
    advances missile and target. The run stops when the closest approach over
    a step falls inside that step (range starts to grow), or at `t_max`.

    Parameters
    ----------
    missile : PitchMissile
        The truth airframe (perturbed or not).
    autopilot : ThreeLoopAutopilot
        Reset at the start; its dt is the simulation step.
    guidance : ProportionalNavigation
    geometry : EngagementGeometry
    augmentation : object with ``reset()`` and ``step(a_c, a_n, q, u_applied)``, optional
        Adaptive augmentation (e.g. `retrocost.methods.control.RCACAugmentation`),
        reset at the start; it returns the fin increment u(k) (rad) and is told
        the increment actually applied at k-1 (after the fin limit).
    q_noise : array_like, shape (n,), optional
        Pitch-rate sensor noise per step, rad/s (zero beyond its length).
    t_max : float
        s.
    record_theta : bool
        Keep the augmentation's theta after each step.
    label : str
        Stored in the result (legends).

    Returns
    -------
    res : EngagementResult
    """
    own = "simulate_engagement"
    if not isinstance(missile, PitchMissile):
        raise fail(own, "missile", "a PitchMissile", type(missile).__name__)
    if not isinstance(autopilot, ThreeLoopAutopilot):
        raise fail(own, "autopilot", "a ThreeLoopAutopilot", type(autopilot).__name__)
    if not isinstance(guidance, ProportionalNavigation):
        raise fail(own, "guidance", "a ProportionalNavigation", type(guidance).__name__)
    if not isinstance(geometry, EngagementGeometry):
        raise fail(own, "geometry", "an EngagementGeometry", type(geometry).__name__)
    _real(own, "t_max", t_max, low=0.0, low_open=True)
    dt = autopilot.dt
    nmax = int(math.ceil(t_max / dt)) + 1
    noise = np.zeros(nmax + 1)
    if q_noise is not None:
        qn = np.asarray(q_noise, dtype=float).ravel()
        if not np.all(np.isfinite(qn)):
            raise fail(own, "q_noise", "finite", qn)
        m = min(qn.size, nmax + 1)
        noise[:m] = qn[:m]
    p = missile._p
    geo = geometry
    x = missile.initial_state(mach=geo.mach, altitude=geo.altitude, gamma=geo.launch_angle)
    xt = np.array([geo.range, geo.altitude + geo.target_altitude, geo.target_heading])
    tgt_accel = geo.maneuver_g * missile.g
    ap = np.array([autopilot.KA, autopilot.wI, autopilot.KR, autopilot.KDC, 0.0])
    autopilot.reset()
    if augmentation is not None:
        augmentation.reset()
    work = np.empty((5, 8))
    worktgt = np.empty((5, 3))
    meas = np.empty(11)
    N, amax, gc = float(guidance.N), float(guidance.a_max), bool(guidance.gravity_compensation)
    lim = float(missile.actuator.limit)
    rec = np.empty((nmax, K.NREC))
    TH = [] if (record_theta and augmentation is not None) else None
    K.engagement_start(p, x, xt, ap, geo.target_speed, N, amax, gc, noise[0], meas)
    miss = math.inf
    t_final = (nmax - 1) * dt
    intercepted = False
    n = nmax
    advance = K.engagement_advance
    speed, tm = geo.target_speed, geo.maneuver_time
    for k in range(nmax - 1):
        u = 0.0
        if augmentation is not None:
            u = float(augmentation.step(meas[0], meas[1], meas[3], meas[9]))
            if TH is not None:
                TH.append(np.array(augmentation.theta, dtype=float))
        advance(p, x, xt, ap, work, worktgt, u, k, dt, lim, speed, tgt_accel, tm, N, amax,
                gc, noise[k + 1], meas, rec)
        if meas[10] == 0.0:  # diverged: keep what was recorded
            n = k + 1
            break
        miss = meas[7]
        if meas[8] < 1.0 and k > 0:  # closest approach inside this step
            t_final = k * dt + meas[8] * dt
            intercepted = True
            n = k + 1
            break
    else:
        k = nmax - 1
        advance(p, x, xt, ap, work, worktgt, 0.0, k, dt, lim, speed, 0.0, tm, N, amax,
                gc, 0.0, meas.copy(), rec)
    autopilot.xi = float(ap[4])
    theta = np.array(TH) if TH else None
    T, X, XT = rec[:n, K.R_T], rec[:n, K.R_X:K.R_X + 8], rec[:n, K.R_XT:K.R_XT + 3]
    return EngagementResult(time=T.copy(), x=X.copy(), target=XT.copy(),
                            a_c=rec[:n, K.R_AC].copy(), a_n=rec[:n, K.R_AN].copy(),
                            q_meas=rec[:n, K.R_QM].copy(), delta_ap=rec[:n, K.R_DAP].copy(),
                            delta_c=rec[:n, K.R_DC].copy(), u=rec[:n, K.R_U].copy(),
                            theta=theta[:n] if theta is not None else None,
                            miss=float(miss), t_final=float(t_final),
                            intercepted=intercepted, label=label)
