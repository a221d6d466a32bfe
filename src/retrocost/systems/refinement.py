"""Plants of the model-refinement examples (chs. IV-V, linear examples).

The seed gives only the captions: a spring-mass-damper system with a main
system and an unknown subsystem (Figs. 4.2, 5.3, "connected to an unknown
impedance") and a series RLC circuit whose voltage is measured across the
resistor, with uncertain inductance and capacitance (Fig. 5.5). The numbers
below are reconstructed (docs/ch04-model-refinement.md).

Each factory returns a `RefinementCase`: the *known* model, with inputs [v, w]
and outputs [y, y0] (v: the unknown subsystem's output, an input of the known
part; w: the measured input; y: the measurements; y0: the known part's signal
that drives the subsystem), and the *true* subsystem from y0 to v. The truth is
their discrete-time feedback interconnection (Fig. 5.2): the main system is
sampled with a zero-order hold and the subsystem acts at the sample instants,
so the subsystem is exactly representable by the identified structure. The
truth and the model the method is given are separate objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from .._validation import check_real
from ..core.model_copy import NonlinearModelCopy, rk4

__all__ = ["RefinementCase", "smd_chain_maxwell", "rlc_series", "sdof_compliance",
           "SMD_MASSES", "SMD_KNOWN_ELEMENTS", "SMD_MAXWELL", "RLC_VALUES", "SDOF_VALUES"]


@dataclass
class RefinementCase:
    """A known model, the true unknown subsystem and how they connect.

    Attributes
    ----------
    model : control.StateSpace
        Known model, discrete time, inputs [v, w], outputs [y, y0].
    subsystem : control.StateSpace
        True subsystem, discrete time, from y0 to v.
    v_inputs, w_inputs, y_outputs, y0_outputs : list of int
        Index sets into the model's inputs and outputs.
    dt : float
        Sample time (s).
    truth_params : dict
        Physical values of the unknown element.
    labels : dict
        Names of the signals, for figures.
    truth_ct : control.StateSpace or None
        The continuous-time interconnection (main system and unknown element
        in continuous time) sampled with a zero-order hold, from w to y: the
        physical system, which differs from the sampled-data truth by O(dt).
    """

    model: ct.StateSpace
    subsystem: ct.StateSpace
    v_inputs: list
    w_inputs: list
    y_outputs: list
    y0_outputs: list
    dt: float
    truth_params: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    truth_ct: ct.StateSpace | None = None

    @property
    def indices(self) -> dict:
        """The four index sets as keyword arguments (for `ModelRefinement`)."""
        return dict(v_inputs=self.v_inputs, w_inputs=self.w_inputs, y_outputs=self.y_outputs,
                    y0_outputs=self.y0_outputs)


# --- spring-mass-damper chain with an unknown Maxwell element -------------------
SMD_MASSES = (1.0, 0.5, 1.0)                 # kg, reconstructed
# known elements (stiffness N/m, damping N s/m): wall-m1, m1-m2, m2-m3, m3-wall
SMD_KNOWN_ELEMENTS = ((1.0, 0.1), (0.4, 0.05), (0.8, 0.08), (0.5, 0.05))
# the unknown impedance: a spring in series with a damper (Maxwell element) between m1 and m2
SMD_MAXWELL = {"k": 0.8, "c": 0.5}           # N/m, N s/m
SMD_DT = 0.1                                 # s


def _chain_matrices(masses, elements):
    """Continuous x' = A x for x = [positions; velocities] of a wall-m1-...-mn-wall chain."""
    n = len(masses)
    K = np.zeros((n, n))
    Cd = np.zeros((n, n))
    links = [(0, None)] + [(i, i + 1) for i in range(n - 1)] + [(n - 1, None)]
    for (i, j), (k, c) in zip(links, elements):
        for M, val in ((K, k), (Cd, c)):
            M[i, i] += val
            if j is not None:
                M[j, j] += val
                M[i, j] -= val
                M[j, i] -= val
    m = np.asarray(masses, dtype=float)[:, None]
    return np.block([[np.zeros((n, n)), np.eye(n)], [-K / m, -Cd / m]])


def smd_chain_maxwell(*, dt: float = SMD_DT, k: float = SMD_MAXWELL["k"],
                      c: float = SMD_MAXWELL["c"]) -> RefinementCase:
    """Three masses between two walls; a Maxwell spring-damper between m1 and m2 is unknown.

    Known model: the chain of `SMD_KNOWN_ELEMENTS` with the known force w on m1;
    the unknown element's tension v pulls m1 towards m2 (+v on m1, -v on m2).
    Measured: the three positions. The subsystem's input is the model's relative
    displacement y0 = x2 - x1; the true subsystem is the Maxwell impedance
    T(s) / y0(s) = k c s / (c s + k) (a spring k in series with a damper c),
    sampled with a zero-order hold: first order, exactly proper.
    """
    owner = "smd_chain_maxwell"
    dt = check_real(owner, "dt", dt, low=0.0, low_open=True)
    k = check_real(owner, "k", k, low=0.0, low_open=True)
    c = check_real(owner, "c", c, low=0.0, low_open=True)
    m = SMD_MASSES
    A = _chain_matrices(m, SMD_KNOWN_ELEMENTS)
    Bv = np.array([[0, 0, 0, 1 / m[0], -1 / m[1], 0]], dtype=float).T
    Bw = np.array([[0, 0, 0, 1 / m[0], 0, 0]], dtype=float).T
    Cy = np.hstack([np.eye(3), np.zeros((3, 3))])
    C0 = np.array([[-1.0, 1.0, 0, 0, 0, 0]])
    model = _c2d(ct.ss(A, np.hstack([Bv, Bw]), np.vstack([Cy, C0]), 0), dt)
    # Maxwell element: damper extension d, d' = (k/c)(y0 - d), tension v = k (y0 - d)
    As, Bs, Cs, Ds = -k / c, k / c, -k, k
    sub = _c2d(ct.ss([[As]], [[Bs]], [[Cs]], [[Ds]]), dt)
    # continuous interconnection: states [x; d], y0 = C0 x
    Act = np.block([[A + Ds * Bv @ C0, Cs * Bv], [Bs * C0, np.array([[As]])]])
    truth_ct = _c2d(ct.ss(Act, np.vstack([Bw, [[0.0]]]), np.hstack([Cy, np.zeros((3, 1))]), 0), dt)
    return RefinementCase(model, sub, [0], [1], [0, 1, 2], [3], dt, truth_ct=truth_ct,
                          truth_params={"k": k, "c": c},
                          labels={"y": ["x1", "x2", "x3"], "y0": "x2 - x1", "v": "tension",
                                  "w": "force on m1"})


# --- series RLC circuit with an unknown capacitance ------------------------------
# R (ohm), L (H), true C (F), the model's nominal C0 (F), physical range of C (F)
RLC_VALUES = {"R": 10.0, "L": 10e-3, "C": 100e-6, "C0": 150e-6, "C_range": (10e-6, 1e-3)}
RLC_DT = 1e-4                                # s


def rlc_series(*, dt: float = RLC_DT, C: float = RLC_VALUES["C"],
               C0: float = RLC_VALUES["C0"]) -> RefinementCase:
    """Series RLC driven by a known voltage w, voltage measured across the resistor (Fig. 5.5).

    States [q, i]: q' = i, L i' = w - R i - q / C. The model uses the nominal
    capacitance C0; the error is an unknown static subsystem acting on the
    model's nominal capacitor voltage y0 = q / C0, fed back as a voltage:
    L i' = w - R i - y0 + v with v = K y0, K = 1 - C0 / C (so C = C0 / (1 - K)).
    """
    owner = "rlc_series"
    dt = check_real(owner, "dt", dt, low=0.0, low_open=True)
    C = check_real(owner, "C", C, low=0.0, low_open=True)
    C0 = check_real(owner, "C0", C0, low=0.0, low_open=True)
    R, L = RLC_VALUES["R"], RLC_VALUES["L"]
    A = np.array([[0.0, 1.0], [-1.0 / (L * C0), -R / L]])
    B = np.array([[0.0, 0.0], [1.0 / L, 1.0 / L]])           # [v, w]
    Cm = np.array([[0.0, R], [1.0 / C0, 0.0]])               # [y = R i, y0 = q / C0]
    model = _c2d(ct.ss(A, B, Cm, 0), dt)
    K = 1.0 - C0 / C
    sub = ct.ss([], [], [], [[K]], dt=dt)
    At = np.array([[0.0, 1.0], [-1.0 / (L * C), -R / L]])
    truth_ct = _c2d(ct.ss(At, B[:, 1:], Cm[:1], 0), dt)
    return RefinementCase(model, sub, [0], [1], [0], [1], dt, truth_ct=truth_ct,
                          truth_params={"C": C, "C0": C0, "K": K},
                          labels={"y": ["v_R"], "y0": "q / C0", "v": "voltage", "w": "source"})


# --- single mass on a spring of unknown compliance (static parameter) -----------
# mass (kg), damping (N s/m), true compliance (m/N), static load (N), bounds (m/N)
SDOF_VALUES = {"m": 1.0, "c": 0.4, "s": 0.5, "F0": 1.0, "s_range": (0.05, 5.0)}
SDOF_DT = 0.05                               # s
SDOF_SUBSTEPS = 2                            # RK4 substeps per sample


def sdof_compliance(*, dt: float = SDOF_DT) -> NonlinearModelCopy:
    """m x'' + c x' + x / s = w: the compliance s enters as the model's adaptive input v.

    x = [position, velocity], v = [s], w = [force], y = position. The model is
    nonlinear in (x, s); the truth is the same model with s = ``SDOF_VALUES["s"]``
    (RK4, `SDOF_SUBSTEPS` substeps). With a positive static load the position's
    sensitivity to s is positive, so G_f = 1 carries its sign.
    """
    dyn = _SdofDynamics(check_real("sdof_compliance", "dt", dt, low=0.0, low_open=True))
    return NonlinearModelCopy(dyn.f, dyn.h, nx=2, nv=1, ny=1, nw=1, dt=dt)


class _SdofDynamics:
    """Picklable f and h of `sdof_compliance` (bound methods, no closures)."""

    def __init__(self, dt):
        self.dt = dt

    def fc(self, x, v, w):
        m, c = SDOF_VALUES["m"], SDOF_VALUES["c"]
        return np.array([x[1], (w[0] - c * x[1] - x[0] / v[0]) / m])

    def f(self, x, v, w):
        return rk4(self.fc, self.dt, SDOF_SUBSTEPS)(x, v, w)

    def h(self, x, w):
        return np.asarray(x, dtype=float)[:1].copy()


def _c2d(sys, dt):
    return ct.c2d(sys, dt, method="zoh")
