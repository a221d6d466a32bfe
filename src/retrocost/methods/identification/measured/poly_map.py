"""A parametric static map for measured data: a polynomial on the data range with a safe tail.

On the data range [lo, hi] the map is a polynomial in the scaled argument
xi = (x - centre) / half, centre = (lo + hi) / 2, half = (hi - lo) / 2:

    f(x) = sum_m c_m phi_m(xi),   phi_m(xi) = xi^(d_m)   for |xi| <= 1,

with the degrees d_m chosen by the model structure (a feedback map has no
constant and no linear term: those belong to the linear part), plus, for maps
beyond low-degree polynomials, truncated powers at knots T_j (in the argument's
units, t_j = (T_j - centre) / half):

    psi_j(xi) = max(xi - t_j, 0)^r,   r = 1: piecewise linear, r = 3: cubic spline

(a dead zone, a saturation or a diode's corner is a knot; a smooth map a cubic
spline). Beyond the range the basis continues by one of three tails, the choice
being made on estimation data (`map_fit.fit_map`):

- ``"poly"``: the polynomial itself (right for a map that is polynomial, e.g.
  a cubic stiffness, wrong where high powers run away);
- ``"linear"``: the tangent at the end of the range (C^1; a map that keeps its
  end slope);
- ``"constant"``: the end value (a saturation).

The derivative df/dx is exact everywhere (the sensitivity equations of the
refinement use it).
"""

from __future__ import annotations

import numpy as np

from ...._validation import fail
from ....plotting import new_figure

__all__ = ["PolynomialMap", "TAILS", "ATOMS", "poly_basis"]

TAILS = ("poly", "linear", "constant")


def _powers(s, d, t, r, *, deriv=True, second=True, extra=0):
    """Columns [s^d_m, max(s - t_j, 0)^r] and their s-derivatives (s a column (n, 1)).

    Also the second s-derivative of the truncated powers (for the knot gradient of the
    linear tail). ``deriv=False`` / ``second=False``: those are not needed (None);
    `extra` columns are left free after the truncated powers (an atom's). Built column by
    column on contiguous vectors, the powers by repeated products (as the compiled kernel
    does): a broadcast over a few columns, a generic ``**`` and each further temporary
    cost many times the arithmetic on long records.
    """
    d = np.asarray(d).reshape(-1).astype(int)
    t = np.asarray(t, dtype=float).reshape(-1)
    s1 = np.ascontiguousarray(s[:, 0])
    n, nd, nt = s1.size, d.size, t.size
    top = int(d.max()) if nd else 0
    P = [np.ones(n)]                           # s^0 .. s^top by repeated products
    for _ in range(top):
        P.append(P[-1] * s1)
    B = np.empty((n, nd + nt + extra))
    dB = np.empty((n, nd + nt + extra)) if deriv else None
    for m, dm in enumerate(d):
        B[:, m] = P[dm]
        if deriv:
            dB[:, m] = dm * P[max(dm - 1, 0)]
    ddK = np.zeros((n, nt)) if second else None
    for j in range(nt):
        z = s1 - t[j]
        np.maximum(z, 0.0, out=z)
        on = z > 0
        q = np.ones(n) if r == 1 else z.copy()     # z^(r-1)
        for _ in range(r - 2):
            q *= z
        B[:, nd + j] = q * z
        if deriv:
            dB[:, nd + j] = r * q * on if r > 1 else on * 1.0
        if second and r > 1:
            zz = np.ones(n) if r == 2 else z.copy()  # z^(r-2)
            for _ in range(r - 3):
                zz *= z
            ddK[:, j] = r * (r - 1) * zz * on
    return B, dB, ddK


#: Parametric atoms a map may carry (one, after the powers and knots), their parameters.
ATOMS = {"exp": ("beta",), "tanh": ("t", "w")}


def _atom(kind, s, p):
    """(a, a', da/dp, da'/dp) of an atom at the points s (n, 1), parameters p.

    ``"exp"``: a = exp(beta s - |beta|) (1 at the end of the range it grows towards: a
    diode's knee, a one-sided exponential); ``"tanh"``: a = tanh((s - t) / w) (a
    saturation at t of width w). Derivatives with respect to s (a') and the parameters.
    """
    s = s[:, 0]
    if kind == "exp":
        beta = float(p[0])
        sg = 1.0 if beta >= 0 else -1.0
        a = np.exp(np.minimum(beta * s - abs(beta), 700.0))
        da = beta * a
        ga = ((s - sg) * a)[:, None]
        gda = (a + beta * (s - sg) * a)[:, None]
        return a, da, ga, gda
    t, w = float(p[0]), float(p[1])
    z = (s - t) / w
    a = np.tanh(z)
    q = 1.0 - a * a
    da = q / w
    ga = np.column_stack([-q / w, -q * z / w])
    gda = np.column_stack([2 * a * q / w ** 2, 2 * a * q * z / w ** 2 - q / w ** 2])
    return a, da, ga, gda


def poly_basis(x, degrees, centre: float, half: float, tail: str, *, derivative: bool = False,
               knots=(), knot_power: int = 3, knot_grad: bool = False, atom=None,
               atom_params=()):
    """Basis phi_m(x) (and d phi_m / dx), shape (len(x), len(degrees) + len(knots)).

    Parameters
    ----------
    x : array_like (n,)
    degrees : sequence of int
        Powers of the scaled argument, each >= 0.
    centre, half : float
        Data range [centre - half, centre + half]; half > 0.
    tail : {"poly", "linear", "constant"}
    derivative : bool
        Also return d phi / dx.
    knots : sequence of float
        Knots T_j (argument units) of the truncated powers max(xi - t_j, 0)^knot_power.
    knot_power : int
        1 (piecewise linear) or 3 (cubic spline).
    knot_grad : bool
        Also return d psi_j / d t_j, shape (n, len(knots)): the derivative of each truncated
        power with respect to its scaled knot t_j = (T_j - centre) / half, then the atom's
        column's derivatives with respect to its parameters (the last item returned).
    atom : {None, "exp", "tanh"}
        A parametric column after the truncated powers (`ATOMS`, `_atom`), of the scaled
        argument, with the same tails.
    atom_params : sequence of float
        Its parameters (beta; or t, w in scaled units).
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    d = np.asarray(degrees, dtype=float).reshape(1, -1)
    t = ((np.asarray(knots, dtype=float).reshape(-1) - centre) / half).reshape(1, -1)
    r = int(knot_power)
    xi = ((x - centre) / half)[:, None]
    nd = d.size
    s = xi if tail == "poly" else np.clip(xi, -1.0, 1.0)
    linear_grad = knot_grad and tail == "linear"
    need_ds = derivative or knot_grad or tail == "linear"
    B, ds, dds = _powers(s, d, t, r, deriv=need_ds, second=linear_grad,
                         extra=int(atom is not None))      # phi and d phi / d xi at s
    G = -ds[:, nd:nd + t.size] if knot_grad else None   # d/dt max(s - t, 0)^r = -d/ds
    if atom is not None:
        a, da, ga, gda = _atom(atom, s, atom_params)
        B[:, -1] = a
        if need_ds:
            ds[:, -1] = da
        if knot_grad:
            G = np.hstack([G, ga])
    dB = None
    if tail == "poly":
        if derivative:
            dB = ds / half
    else:
        out = np.abs(xi) > 1.0
        if tail == "linear":
            B = B + np.where(out, ds * (xi - s), 0.0)
            if knot_grad:
                dG = -dds
                if atom is not None:
                    dG = np.hstack([dG, gda])
                G = G + np.where(out, dG * (xi - s), 0.0)
            if derivative:
                dB = ds / half
        elif derivative:  # constant
            dB = np.where(out, 0.0, ds) / half
    res = (B,) + ((dB,) if derivative else ()) + ((G,) if knot_grad else ())
    return res[0] if len(res) == 1 else res


class PolynomialMap:
    """f(x) = sum_m c_m phi_m((x - centre) / half) with a tail beyond the data range.

    Parameters
    ----------
    coef : array_like (M,)
        Coefficients c_m.
    degrees : sequence of int (M,)
        Powers of the scaled argument.
    lo, hi : float
        Data range (lo < hi): the polynomial holds on it, the tail outside.
    tail : {"poly", "linear", "constant"}
        Continuation beyond [lo, hi] (see the module docstring).
    offset : float
        A constant added to f.
    knots : array_like (K,), optional
        Knots (argument units) of truncated powers after the powers (`poly_basis`); the
        coefficients are then M + K long.
    knot_power : int
        1 (piecewise linear) or 3 (cubic spline).
    free_knots : bool
        The knots are parameters of the map too (`params`: the coefficients, then the
        scaled knots t_j = (T_j - centre) / half): a refinement moves them, so a corner
        (a dead zone, a diode's knee) can be represented where it is.
    atom : {None, "exp", "tanh"}
        A parametric column after the truncated powers (`ATOMS`): an exponential
        exp(beta xi - |beta|) or a saturation tanh((xi - t) / w), its coefficient the last
        of `coef`, its parameters `atom_params` the last of `params`.
    atom_params : array_like
        beta; or t, w (scaled units).

    Attributes
    ----------
    coef, degrees, knots : ndarray
    lo, hi, centre, half : float
    tail : str
    kind : str
        ``"poly"``, ``"pwl"`` (knots of power 1) or ``"spline"`` (power 3).
    nparams : int
        Parameters of the map: the coefficients, and the knots when they are free.
    """

    def __init__(self, coef, degrees, lo, hi, *, tail: str = "poly", offset: float = 0.0,
                 knots=(), knot_power: int = 3, free_knots: bool = False, atom=None,
                 atom_params=()):
        owner = "PolynomialMap"
        self.coef = np.asarray(coef, dtype=float).reshape(-1).copy()
        self.degrees = np.asarray(degrees, dtype=int).reshape(-1).copy()
        self.knots = np.asarray(knots, dtype=float).reshape(-1).copy()
        if knot_power not in (1, 3):
            raise fail(owner, "knot_power", "1 or 3", knot_power)
        self.knot_power = int(knot_power)
        if atom is not None and atom not in ATOMS:
            raise fail(owner, "atom", f"None or one of {tuple(ATOMS)}", atom)
        self.atom = atom
        self.atom_params = np.asarray(atom_params, dtype=float).reshape(-1).copy()
        na = 0 if atom is None else len(ATOMS[atom])
        if self.atom_params.size != na or not np.all(np.isfinite(self.atom_params)):
            raise fail(owner, "atom_params", f"{na} finite values", self.atom_params)
        nb = self.degrees.size + self.knots.size + (atom is not None)
        if self.coef.size != nb or not np.all(np.isfinite(self.coef)):
            raise fail(owner, "coef", f"finite, one per degree, knot and atom ({nb})",
                       self.coef)
        if np.any(self.degrees < 0):
            raise fail(owner, "degrees", "integers >= 0", self.degrees)
        lo, hi = float(lo), float(hi)
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise fail(owner, "hi", f"finite and > lo = {lo}", hi)
        if tail not in TAILS:
            raise fail(owner, "tail", f"one of {TAILS}", tail)
        self.lo, self.hi, self.tail, self.offset = lo, hi, tail, float(offset)
        self.centre, self.half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        self.kind = (atom if atom is not None else "poly" if not self.knots.size
                     else "pwl" if self.knot_power == 1 else "spline")
        if not np.all(np.isfinite(self.knots)):
            raise fail(owner, "knots", "finite", self.knots)
        self.free_knots = bool(free_knots) and self.knots.size > 0
        self.nparams = (self.coef.size + (self.knots.size if self.free_knots else 0)
                        + self.atom_params.size)

    @property
    def params(self) -> np.ndarray:
        """The map's parameters: coefficients, the scaled knots (when free), the atom's."""
        tk = (self.knots - self.centre) / self.half if self.free_knots else np.zeros(0)
        return np.concatenate([self.coef, tk, self.atom_params])

    def _split(self, p):
        """(coef, knots in argument units, atom parameters) of a parameter vector."""
        nc, nk = self.coef.size, (self.knots.size if self.free_knots else 0)
        knots = self.knots if not self.free_knots else self.centre + self.half * p[nc:nc + nk]
        return p[:nc], knots, p[nc + nk:]

    def with_params(self, params, offset=None) -> "PolynomialMap":
        """The same map with other parameters (`params` layout)."""
        coef, knots, ap = self._split(np.asarray(params, dtype=float).reshape(-1))
        return PolynomialMap(coef, self.degrees, self.lo, self.hi, tail=self.tail,
                             offset=self.offset if offset is None else offset, knots=knots,
                             knot_power=self.knot_power, free_knots=self.free_knots,
                             atom=self.atom, atom_params=ap)

    def with_tail(self, tail: str) -> "PolynomialMap":
        """The same map continued by another tail beyond its data range (`TAILS`)."""
        return PolynomialMap(self.coef, self.degrees, self.lo, self.hi, tail=tail,
                             offset=self.offset, knots=self.knots, knot_power=self.knot_power,
                             free_knots=self.free_knots, atom=self.atom,
                             atom_params=self.atom_params)

    def freed(self, params=None):
        """(map, params): the same map with free knots, and `params` (default its own) in
        the layout of the freed map."""
        p = self.params if params is None else np.asarray(params, dtype=float).reshape(-1)
        if self.free_knots or not self.knots.size:
            return self, p
        coef, knots, ap = self._split(p)
        m = PolynomialMap(coef, self.degrees, self.lo, self.hi, tail=self.tail,
                          offset=self.offset, knots=knots, knot_power=self.knot_power,
                          free_knots=True, atom=self.atom, atom_params=ap)
        return m, m.params

    def evaluate(self, x, params=None, *, derivative: bool = False, gradient: bool = False):
        """f(x) without the offset, for `params` (default the map's own): a tuple
        (f, [df/dx], [df/dparams (len(x), nparams)]) as asked, or f alone."""
        p = self.params if params is None else np.asarray(params, dtype=float).reshape(-1)
        coef, knots, ap = self._split(p)
        nonlin = self.free_knots or self.atom is not None
        out = poly_basis(x, self.degrees, self.centre, self.half, self.tail,
                         derivative=derivative, knots=knots, knot_power=self.knot_power,
                         knot_grad=gradient and nonlin, atom=self.atom, atom_params=ap)
        if not isinstance(out, tuple):
            out = (out,)
        B = out[0]
        f = np.einsum("ki,i->k", B, coef)
        res = [f]
        if derivative:
            res.append(np.einsum("ki,i->k", out[1], coef))
        if gradient:
            G = [B]
            if nonlin:
                nd, nk = self.degrees.size, self.knots.size
                Gn = out[-1]
                if self.free_knots:
                    G.append(Gn[:, :nk] * coef[nd:nd + nk])
                if self.atom is not None:
                    G.append(Gn[:, nk:] * coef[-1])
            res.append(np.hstack(G) if len(G) > 1 else B)
        return tuple(res) if len(res) > 1 else f

    def basis(self, x, *, derivative: bool = False):
        """phi_m(x) (and their x-derivatives), shape (len(x), M + K)."""
        return poly_basis(x, self.degrees, self.centre, self.half, self.tail,
                          derivative=derivative, knots=self.knots,
                          knot_power=self.knot_power, atom=self.atom,
                          atom_params=self.atom_params)

    def __call__(self, x) -> np.ndarray:
        """f(x), same shape as x."""
        x = np.asarray(x, dtype=float)
        return (self.evaluate(x.reshape(-1)) + self.offset).reshape(x.shape)

    def derivative(self, x) -> np.ndarray:
        """df/dx, same shape as x."""
        x = np.asarray(x, dtype=float)
        return self.evaluate(x.reshape(-1), derivative=True)[1].reshape(x.shape)

    def with_coef(self, coef, offset=None) -> "PolynomialMap":
        """The same basis with other coefficients (and offset)."""
        return PolynomialMap(coef, self.degrees, self.lo, self.hi, tail=self.tail,
                             offset=self.offset if offset is None else offset,
                             knots=self.knots, knot_power=self.knot_power,
                             free_knots=self.free_knots, atom=self.atom,
                             atom_params=self.atom_params)

    def plot(self, *, ax=None, span: float = 1.2, points=None, truth=None,
             xlabel: str = "argument", ylabel: str = "value", label: str = "identified"):
        """The map over `span` times its data range (data range shaded)."""
        if ax is None:
            fig, ax = new_figure(1, 1, height_per_row=3.2)
        else:
            fig = ax.figure
        grid = np.linspace(self.centre - span * self.half, self.centre + span * self.half, 400)
        ax.axvspan(self.lo, self.hi, color="0.9", label="data range")
        if points is not None:
            ax.plot(points[0], points[1], ".", ms=1.5, color="tab:red", alpha=0.3,
                    label="reconstructed pairs")
        if truth is not None:
            ax.plot(grid, truth(grid), "k-", lw=1.2, label="true")
        ax.plot(grid, self(grid), "--", color="tab:blue", lw=1.4, label=f"{label} ({self.tail} tail)")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        return fig

    def __repr__(self) -> str:
        kn = (f", {self.knots.size} {'free ' if self.free_knots else ''}knots ({self.kind})"
              if self.knots.size else "")
        if self.atom is not None:
            kn += f", {self.atom} atom {np.round(self.atom_params, 4).tolist()}"
        return (f"PolynomialMap(degrees={self.degrees.tolist()}{kn}, range=[{self.lo:.4g}, "
                f"{self.hi:.4g}], tail={self.tail!r})")
