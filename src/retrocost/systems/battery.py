"""Lithium-ion cell with SEI film growth: a reduced electrochemical model in NumPy.

The model a refinement method is given (dissertation ch. VI): a single-particle
model with electrolyte (SPMe) of the cell of Ramadass et al. (2004), with the
solid-electrolyte-interphase (SEI) side reaction and its film resistance. The
truth it is compared with is PyBaMM's Doyle-Fuller-Newman model with the same
parameter set (`retrocost.systems.battery_truth`); the two are separate objects.

Equations (isothermal, 298.15 K; i = I / A the applied current density,
positive on discharge; j the interfacial current density per particle surface):

- particles (n, p), spherical diffusion with constant D:
  dc/dt = (1/r^2) d/dr (r^2 D dc/dr), -D dc/dr (R) = j_int / F;
  j_n,tot = i / (a_n L_n), j_p = -i / (a_p L_p), a = 3 eps_s / R_p;
  j_n,int = j_n,tot - j_sei (the SEI reaction takes its electrons from the negative
  electrode, so more lithium leaves the particles than the applied current needs);
- electrolyte across n | s | p, constant D_e, Bruggeman tortuosity:
  eps dc_e/dt = d/dx (eps^b D_e dc_e/dx) + (1 - t+) a j_tot / F (zero flux at both ends);
- SEI, "reaction limited" (Marquis; as PyBaMM's option of that name):
  j_sei = -j0_sei exp(-alpha F eta_sei / (R T)), eta_sei = U_n + eta_n,
  dL/dt = -V_sei j_sei / (z_sei F), film resistance R_film = rho_sei L;
- voltage (SPMe, x-averaged):
  V = U_p - U_n + eta_p - eta_n + 2 (1 - t+) (R T / F) (ln c_e,p - ln c_e,n)
      - i (L_n / (3 kappa_n) + L_s / kappa_s + L_p / (3 kappa_p)) - j_n,tot rho_sei L,
  eta = (2 R T / F) asinh(j / (2 j0)), kappa_k = kappa(c_e) eps_k^b.

Diffusion is linear, so each sample is advanced exactly (zero-order hold on the
interfacial currents) with precomputed matrix exponentials; the SEI thickness is
integrated with the side current of the sample's start (substeps refine it).

Parameter values and functional forms: Ramadass et al., "Development of first
principles capacity fade model for Li-ion cells", J. Electrochem. Soc. 151 (2004),
as collected in PyBaMM's "Ramadass2004" set (a test checks them against it).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla

from .._validation import check_int, check_real, check_size, fail_type

__all__ = ["CellParameters", "ReducedCell", "ocp_n", "ocp_p", "j0_n", "j0_p",
           "electrolyte_conductivity", "F", "R_GAS"]

F = 96485.33212          # C/mol
R_GAS = 8.314462618      # J/(mol K)


def ocp_n(sto):
    """Graphite open-circuit potential [V] (Ramadass 2004)."""
    sto = np.asarray(sto, dtype=float)
    return (0.7222 + 0.1387 * sto + 0.029 * sto ** 0.5 - 0.0172 / sto + 0.0019 / sto ** 1.5
            + 0.2808 * np.exp(0.9 - 15 * sto) - 0.7984 * np.exp(0.4465 * sto - 0.4108))


def ocp_p(sto):
    """LiCoO2 open-circuit potential [V] (Ramadass 2004, stretch 1.13)."""
    s = 1.13 * np.asarray(sto, dtype=float)
    num = -4.656 + 88.669 * s ** 2 - 401.119 * s ** 4 + 342.909 * s ** 6 - 462.471 * s ** 8 \
        + 433.434 * s ** 10
    den = -1 + 18.933 * s ** 2 - 79.532 * s ** 4 + 37.311 * s ** 6 - 73.083 * s ** 8 \
        + 95.96 * s ** 10
    return num / den


def j0_n(c_e, c_s, c_max):
    """Graphite exchange-current density [A/m^2] (Ramadass 2004, m_ref = 4.854e-6)."""
    return 4.854e-6 * np.sqrt(c_e * c_s * (c_max - c_s))


def j0_p(c_e, c_s, c_max):
    """LiCoO2 exchange-current density [A/m^2] (Ramadass 2004, m_ref = 2.252e-6)."""
    return 2.252e-6 * np.sqrt(c_e * c_s * (c_max - c_s))


def electrolyte_conductivity(c_e):
    """LiPF6 in EC:DMC conductivity [S/m] at 298.15 K (Ramadass 2004 fit)."""
    cm = 1e-6 * np.asarray(c_e, dtype=float)
    return (4.1253e-4 + 5.007 * cm - 4.7212e3 * cm ** 2 + 1.5094e6 * cm ** 3
            - 1.6018e8 * cm ** 4) * 1e3


@dataclass(frozen=True)
class CellParameters:
    """Cell parameters of Ramadass et al. (2004) (PyBaMM "Ramadass2004")."""

    T: float = 298.15
    area: float = 0.057 * 1.060692            # electrode height x width [m^2]
    L_n: float = 8.8e-5
    L_s: float = 2.5e-5
    L_p: float = 8.0e-5
    R_n: float = 2e-6
    R_p: float = 2e-6
    eps_s_n: float = 0.49                      # active material volume fractions
    eps_s_p: float = 0.59
    eps_n: float = 0.485                       # porosities
    eps_s: float = 0.508
    eps_p: float = 0.385
    brug_n: float = 4.0
    brug_s: float = 1.9804586773134945
    brug_p: float = 4.0
    D_n: float = 3.9e-14
    D_p: float = 1e-14
    D_e: float = 7.5e-10
    t_plus: float = 0.363
    c_n_max: float = 30555.0
    c_p_max: float = 51555.0
    c_n_0: float = 22610.7
    c_p_0: float = 25777.5
    c_e_0: float = 1000.0
    # SEI (PyBaMM "reaction limited", Ramadass2004 values)
    L_sei_0: float = 5e-9
    V_sei: float = 9.585e-5                    # partial molar volume [m^3/mol]
    z_sei: float = 2.0                         # Li moles per SEI mole
    rho_sei: float = 2e5                       # resistivity [Ohm m]
    U_sei: float = 0.0
    alpha_sei: float = 0.5
    j0_sei: float = 1.5e-6                     # exchange-current density [A/m^2]

    @property
    def a_n(self) -> float:
        return 3 * self.eps_s_n / self.R_n

    @property
    def a_p(self) -> float:
        return 3 * self.eps_s_p / self.R_p

    @property
    def F_RT(self) -> float:
        return F / (R_GAS * self.T)


def _sphere_fv(N, R, D):
    """Finite volumes on N equal shells: dc/dt = A c + b (-flux out / F at r = R)."""
    edges = np.linspace(0.0, R, N + 1)
    vol = (edges[1:] ** 3 - edges[:-1] ** 3) / 3.0          # per 4 pi
    dr = R / N
    A = np.zeros((N, N))
    for i in range(N - 1):
        k = D * edges[i + 1] ** 2 / dr
        A[i, i] -= k / vol[i]
        A[i, i + 1] += k / vol[i]
        A[i + 1, i + 1] -= k / vol[i + 1]
        A[i + 1, i] += k / vol[i + 1]
    b = np.zeros(N)
    b[-1] = -R ** 2 / vol[-1]          # multiplies j / F (outward molar flux)
    return A, b, dr


def _electrolyte_fv(p: CellParameters, nx):
    """Finite volumes across n|s|p: eps dc/dt = d/dx(eps^b D dc/dx) + (1 - t+) s / F."""
    nn, ns, np_ = nx
    dx = np.concatenate([np.full(nn, p.L_n / nn), np.full(ns, p.L_s / ns),
                         np.full(np_, p.L_p / np_)])
    eps = np.concatenate([np.full(nn, p.eps_n), np.full(ns, p.eps_s), np.full(np_, p.eps_p)])
    brug = np.concatenate([np.full(nn, p.brug_n), np.full(ns, p.brug_s), np.full(np_, p.brug_p)])
    Deff = eps ** brug * p.D_e
    N = dx.size
    A = np.zeros((N, N))
    for i in range(N - 1):
        # harmonic mean of the two half cells' conductances
        g = 1.0 / (0.5 * dx[i] / Deff[i] + 0.5 * dx[i + 1] / Deff[i + 1])
        A[i, i] -= g / (eps[i] * dx[i])
        A[i, i + 1] += g / (eps[i] * dx[i])
        A[i + 1, i + 1] -= g / (eps[i + 1] * dx[i + 1])
        A[i + 1, i] += g / (eps[i + 1] * dx[i + 1])
    # source per unit applied current density i: +1/L_n in n, -1/L_p in p
    s = np.concatenate([np.full(nn, 1.0 / p.L_n), np.zeros(ns), np.full(np_, -1.0 / p.L_p)])
    b = (1 - p.t_plus) * s / (eps * F)
    return A, b, dx, (slice(0, nn), slice(nn, nn + ns), slice(nn + ns, N))


def _zoh(A, B, dt):
    """Exact zero-order-hold discretization (Ad, Bd) of dx/dt = A x + B u.

    The input columns are scaled to the size of A dt before the exponential of
    the augmented matrix: unbalanced blocks cost expm its accuracy (and the
    conservation of lithium with it).
    """
    n, m = B.shape
    s = max(np.abs(B * dt).max() / max(np.abs(A * dt).max(), 1e-300), 1e-300)
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt / s
    E = sla.expm(M)
    return E[:n, :n], E[:n, n:] * s


@dataclass
class ReducedCell:
    """SPMe with SEI growth and film resistance, advanced one sample at a time.

    State x = [c_n (nr), c_p (nr), c_e (sum(nx)), L_sei]; known inputs
    w = [I(t_k), I_avg over (t_k, t_k+1)] in A (positive = discharge); the
    adaptive input (for refinement) is the SEI exchange-current density
    j0_sei in units of `j0_scale` A/m^2, clipped at 0.

    Parameters
    ----------
    params : CellParameters
    dt : float
        Sample time [s].
    nr : int
        Shells per particle.
    nx : tuple of 3 ints
        Electrolyte volumes in n, s, p.
    substeps : int
        Sub-samples for the SEI growth integration.
    j0_scale : float
        Unit of the adaptive input [A/m^2].
    """

    params: CellParameters = field(default_factory=CellParameters)
    dt: float = 30.0
    nr: int = 12
    nx: tuple = (6, 3, 6)
    substeps: int = 3
    j0_scale: float = 1e-3

    def __post_init__(self):
        owner = "ReducedCell"
        if not isinstance(self.params, CellParameters):
            raise fail_type(owner, "params", "a CellParameters", type(self.params).__name__)
        check_real(owner, "dt", self.dt, low=0.0, low_open=True)
        check_int(owner, "nr", self.nr, minimum=2)
        if (isinstance(self.nx, (str, bytes)) or not hasattr(self.nx, "__len__")
                or len(self.nx) != 3):
            raise fail_type(owner, "nx", "a tuple of 3 integers >= 1", self.nx)
        for v in self.nx:
            check_int(owner, "nx", v, minimum=1)
        check_int(owner, "substeps", self.substeps, minimum=1)
        check_real(owner, "j0_scale", self.j0_scale, low=0.0, low_open=True)
        check_size(owner, "nr", 8.0 * 4 * self.nr ** 2, self.nr, what="the shell matrices")
        check_size(owner, "nx", 8.0 * 4 * sum(self.nx) ** 2, self.nx,
                   what="the electrolyte matrices")
        p = self.params
        h = self.dt / self.substeps
        An, bn, self._dr_n = _sphere_fv(self.nr, p.R_n, p.D_n)
        Ap, bp, self._dr_p = _sphere_fv(self.nr, p.R_p, p.D_p)
        Ae, be, self._dx, self._dom = _electrolyte_fv(p, self.nx)
        self._An, self._Bn = _zoh(An, bn[:, None], h)
        self._Ap, self._Bp = _zoh(Ap, bp[:, None], h)
        self._Ae, self._Be = _zoh(Ae, be[:, None], h)
        n, ne = self.nr, sum(self.nx)
        self.idx_n = slice(0, n)
        self.idx_p = slice(n, 2 * n)
        self.idx_e = slice(2 * n, 2 * n + ne)
        self.idx_L = 2 * n + ne
        self.nx_state = 2 * n + ne + 1

    # -- state --------------------------------------------------------------
    def initial_state(self, L_sei=None) -> np.ndarray:
        p = self.params
        x = np.empty(self.nx_state)
        x[self.idx_n] = p.c_n_0
        x[self.idx_p] = p.c_p_0
        x[self.idx_e] = p.c_e_0
        x[self.idx_L] = p.L_sei_0 if L_sei is None else L_sei
        return x

    def _surface(self, c, j_int, D, dr):
        # c at r = R from the last shell and the boundary flux j / F
        return c[-1] - (j_int / F) * 0.5 * dr / D

    def _averages(self, ce):
        d = self._dx
        out = []
        for dom in self._dom:
            out.append(float(np.sum(ce[dom] * d[dom]) / np.sum(d[dom])))
        return out

    def side_current(self, x, I, j0_sei):
        """(j_sei, j_n,tot, j_n,int, c_n,surf, eta_n) at state x and current I."""
        p = self.params
        i = I / p.area
        j_tot = i / (p.a_n * p.L_n)
        ce_n = max(self._averages(x[self.idx_e])[0], 1.0)
        cn = x[self.idx_n]
        j_sei = 0.0
        for _ in range(2):                      # fixed point: j_int depends on j_sei
            j_int = j_tot - j_sei
            cs = float(np.clip(self._surface(cn, j_int, p.D_n, self._dr_n), 1.0,
                               p.c_n_max - 1.0))
            eta_n = 2.0 / p.F_RT * np.arcsinh(j_int / (2 * j0_n(ce_n, cs, p.c_n_max)))
            eta_sei = ocp_n(cs / p.c_n_max) + eta_n - p.U_sei
            j_sei = -j0_sei * np.exp(-p.alpha_sei * p.F_RT * eta_sei)
        # the lithium bookkeeping uses the final j_sei (eta_n lags one iteration)
        return j_sei, j_tot, j_tot - j_sei, cs, eta_n

    def voltage(self, x, I, j0_sei) -> float:
        """Terminal voltage [V] at state x with instantaneous current I [A]."""
        p = self.params
        i = I / p.area
        j_sei, j_tot, j_int, cs_n, eta_n = self.side_current(x, I, j0_sei)
        j_p = -i / (p.a_p * p.L_p)
        cs_p = float(np.clip(self._surface(x[self.idx_p], j_p, p.D_p, self._dr_p), 1.0,
                             p.c_p_max - 1.0))
        ce = x[self.idx_e]
        ce_n, ce_s, ce_p = (max(c, 1.0) for c in self._averages(ce))
        eta_p = 2.0 / p.F_RT * np.arcsinh(j_p / (2 * j0_p(ce_p, cs_p, p.c_p_max)))
        d = self._dx
        lnc = [float(np.sum(np.log(np.maximum(ce[dom], 1.0)) * d[dom]) / np.sum(d[dom]))
               for dom in self._dom]
        dphi_conc = 2 * (1 - p.t_plus) / p.F_RT * (lnc[2] - lnc[0])
        kap = [electrolyte_conductivity(c) * e ** b for c, e, b in
               ((ce_n, p.eps_n, p.brug_n), (ce_s, p.eps_s, p.brug_s), (ce_p, p.eps_p, p.brug_p))]
        dphi_ohm = -i * (p.L_n / (3 * kap[0]) + p.L_s / kap[1] + p.L_p / (3 * kap[2]))
        film = j_tot * p.rho_sei * x[self.idx_L]
        return float(ocp_p(cs_p / p.c_p_max) - ocp_n(cs_n / p.c_n_max) + eta_p - eta_n
                     + dphi_conc + dphi_ohm - film)

    def advance(self, x, I_avg, j0_sei=0.0, *, L_next=None) -> np.ndarray:
        """x(k+1) from x(k) under the mean current I_avg [A] over the sample.

        With `L_next` the SEI thickness is prescribed instead of grown by the
        kinetics: the side current over the sample is the one that takes the
        film from x[L] to L_next, and it takes its lithium from the negative
        particles as the kinetic side current does (a film that must not shrink:
        L_next below the current thickness is treated as no growth).
        """
        p = self.params
        x = x.copy()
        i = I_avg / p.area
        h = self.dt / self.substeps
        j_presc = None
        if L_next is not None:
            dL = max(float(L_next) - float(x[self.idx_L]), 0.0)
            j_presc = -dL * p.z_sei * F / (p.V_sei * self.dt)
        for _ in range(self.substeps):
            if j_presc is None:
                j_sei, j_tot, j_int, _, _ = self.side_current(x, I_avg, j0_sei)
            else:
                j_sei = j_presc
                j_int = i / (p.a_n * p.L_n) - j_sei
            j_p = -i / (p.a_p * p.L_p)
            x[self.idx_n] = self._An @ x[self.idx_n] + self._Bn[:, 0] * (j_int / F)
            x[self.idx_p] = self._Ap @ x[self.idx_p] + self._Bp[:, 0] * (j_p / F)
            x[self.idx_e] = self._Ae @ x[self.idx_e] + self._Be[:, 0] * i
            x[self.idx_L] += -p.V_sei * j_sei / (p.z_sei * F) * h
        return x

    def with_params(self, **changes) -> "ReducedCell":
        """A copy with some cell parameters changed (a different model instance)."""
        return replace(self, params=replace(self.params, **changes))
