"""Static map fitted to reconstructed pairs, with a tail chosen for extrapolation.

Given pairs (x_k, v_k) (x the map's argument, v the reconstructed value), the map
is a `PolynomialMap` on the range [lo, hi] of x, of one of three kinds (a "spec"):
an int p, the powers lead..p; ``"spline"``, a cubic spline (powers lead..3 and
`SPLINE_KNOTS` truncated cubes); ``"pwl"``, a piecewise-linear map (power lead..1
and `PWL_KNOTS` hinges); knots at interior quantiles of x (fixed while candidates are
screened, freed for the last refinements: `PolynomialMap.freed`). Fitted by ridge-
regularised least squares (a constant, and for a feedback map the linear term, are
fitted as nuisance columns and not kept: they belong to the offsets and the linear
part). Two criteria on these estimation pairs only:

- in-range error: K-fold cross-validation over contiguous folds (`CV_FOLDS`);
- extrapolation error ("amplitude hold-out"): the map is fitted to the pairs whose
  argument lies in the central `INNER` fraction of the range, with that inner
  range as its data range, and scored on the outer pairs, for each tail
  (`poly_map.TAILS`). The tail with the smallest extrapolation error is the one
  used beyond the data range, for that degree.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .poly_map import ATOMS, TAILS, PolynomialMap, poly_basis
from .refine import lstsq, rms

__all__ = ["fit_map", "MapFit", "INNER", "CV_FOLDS", "RIDGE", "SPLINE_KNOTS", "PWL_KNOTS",
           "map_basis", "map_template", "map_name", "atom_grid", "atom_scaled",
           "atom_physical", "tail_extrapolation"]

#: Central fraction of the argument's range used to fit the map in the extrapolation test.
INNER = 0.8
#: Contiguous folds of the in-range cross-validation.
CV_FOLDS = 5
#: Ridge weight, relative to the mean diagonal of the normal matrix.
RIDGE = 1e-8
#: Interior knots of the cubic-spline map and of the piecewise-linear map (freed for the
#: last refinements: a corner is moved to where it is).
SPLINE_KNOTS = 8
PWL_KNOTS = 6


#: Atom maps (`poly_map.ATOMS`): the grid their parameters start from, in units of the
#: data range's half width (the exponential's rate beta, the saturation's centre t and
#: width w), the best by least squares.
EXP_RATES = (1.0, 2.0, 4.0, 8.0, 16.0)
TANH_CENTRES = (-0.5, -0.25, 0.0, 0.25, 0.5)
TANH_WIDTHS = (0.1, 0.2, 0.4, 0.8)


def map_basis(spec, lead: int, x, atom_x=None):
    """(degrees, knots, knot_power, atom, atom_x) of a map spec on data x.

    Specs: an int p (powers lead..p), ``"spline"`` (powers lead..3, `SPLINE_KNOTS`
    truncated cubes), ``"pwl"`` (power lead..1, `PWL_KNOTS` hinges), ``"exp"`` and
    ``"tanh"`` (power lead..1 and an atom: an exponential, a saturation). Knots at
    interior quantiles of x; the atom's parameters `atom_x` in the argument's units
    (exp: the rate; tanh: centre and width), default the middle of the grid.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    if isinstance(spec, (int, np.integer)):
        return list(range(lead, int(spec) + 1)), np.zeros(0), 3, None, ()
    if spec in ATOMS:
        if atom_x is None:
            atom_x = atom_grid(spec, x)[0]
        return list(range(lead, 2)), np.zeros(0), 3, spec, tuple(atom_x)
    if spec == "spline":
        K, top, r = SPLINE_KNOTS, 3, 3
    elif spec == "pwl":
        K, top, r = PWL_KNOTS, 1, 1
    else:
        raise ValueError(f"unknown map spec {spec!r}")
    knots = np.quantile(x, np.arange(1, K + 1) / (K + 1)) if x.size else np.zeros(0)
    return list(range(lead, top + 1)), np.unique(knots), r, None, ()


def atom_grid(spec, x):
    """Start values of an atom's parameters, in the argument's units, for data x."""
    x = np.asarray(x, dtype=float).reshape(-1)
    lo, hi = (float(x.min()), float(x.max())) if x.size else (-1.0, 1.0)
    c, h = 0.5 * (lo + hi), max(0.5 * (hi - lo), 1e-12)
    if spec == "exp":
        return [(sg * g / h,) for g in EXP_RATES for sg in (1.0, -1.0)]
    return [(c + t * h, w * h) for t in TANH_CENTRES for w in TANH_WIDTHS]


def atom_scaled(atom, atom_x, centre, half):
    """The atom's parameters in the scaled argument of a map on [centre +- half]."""
    if atom is None:
        return ()
    if atom == "exp":
        return (atom_x[0] * half,)
    return ((atom_x[0] - centre) / half, atom_x[1] / half)


def atom_physical(fm):
    """The atom's parameters of map fm in the argument's units (inverse of atom_scaled)."""
    if fm.atom is None:
        return ()
    if fm.atom == "exp":
        return (fm.atom_params[0] / fm.half,)
    return (fm.centre + fm.half * fm.atom_params[0], fm.half * fm.atom_params[1])


def map_template(spec, lead: int, x, lo, hi, tail: str = "linear",
                 atom_x=None) -> PolynomialMap:
    """A zero map of `spec` on [lo, hi] (knots from the data x)."""
    deg, knots, r, atom, ax = map_basis(spec, lead, x, atom_x)
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return PolynomialMap(np.zeros(len(deg) + knots.size + (atom is not None)), deg, lo, hi,
                         tail=tail, knots=knots, knot_power=r, atom=atom,
                         atom_params=atom_scaled(atom, ax, c, h))


def map_name(spec) -> str:
    """'degree 3', 'cubic spline (8 free knots)', 'piecewise linear (6 free knots)',
    'exponential', 'saturation (tanh)'."""
    if isinstance(spec, (int, np.integer)):
        return f"degree {int(spec)}"
    return {"spline": f"cubic spline ({SPLINE_KNOTS} knots)",
            "pwl": f"piecewise linear ({PWL_KNOTS} knots)",
            "exp": "exponential", "tanh": "saturation (tanh)"}.get(spec, str(spec))


def tail_extrapolation(fm, *, nuisance: int = 1, inner: float = INNER, points: int = 201,
                       ridge: float = RIDGE, tails=TAILS) -> dict:
    """The amplitude hold-out of a fitted map on its own values, per tail.

    The map's basis (its powers, knots and atom parameters as they are) is refitted to the
    map on the central `inner` fraction of its range, continued by each tail, and scored
    against the map on the rest of the range: RMS over `points` evenly spaced arguments.
    `fit_map` runs the same test on reconstructed pairs; a map refined through the whole
    model is better evidence of the shape its tail continues. The nuisance powers
    0..nuisance-1 (a constant; for a feedback map also the linear term, which belongs to
    the linear part) continue as themselves.

    The map's ends were fitted to the data there, so the test tells a tangent from an end
    value. It tells the polynomial tail from them only where the map has a shape its
    central part does not fix: an atom (a parametric shape, which that tail continues as
    itself) or a knot beyond the central part. A polynomial, or a spline whose knots are
    all inside it, is reproduced exactly by its own continuation whatever the truth
    beyond: there the polynomial tail is not tested (not in the result).

    Returns
    -------
    dict tail -> float
        Extrapolation RMS error of each tested tail, in the map's output units (inf when
        the fit fails).
    """
    ih = inner * fm.half
    if fm.atom is None and not np.any(np.abs(fm.knots - fm.centre) > ih):
        tails = [t for t in tails if t != "poly"]
    x = np.linspace(fm.lo, fm.hi, int(points))
    f = fm.evaluate(x)
    inside = np.abs(x - fm.centre) <= ih
    ap = atom_scaled(fm.atom, atom_physical(fm), fm.centre, ih)
    N = poly_basis(x, range(nuisance), fm.centre, ih, "poly")
    out = {}
    for tail in tails:
        B = poly_basis(x, fm.degrees, fm.centre, ih, tail, knots=fm.knots,
                       knot_power=fm.knot_power, atom=fm.atom, atom_params=ap)
        D = np.hstack([B, N])
        try:
            c = _lstsq(D[inside], f[inside], ridge)
            err = rms(np.einsum("ki,i->k", D[~inside], c) - f[~inside])
        except (np.linalg.LinAlgError, ValueError):
            err = np.inf
        out[tail] = float(err) if np.isfinite(err) else np.inf
    return out


def _lstsq(B, v, ridge):
    # columns scaled to unit RMS first (truncated powers are small near the last knot)
    return lstsq(B, v, ridge)


def _design(x, basis, centre, half, tail, nuisance):
    deg, knots, r, atom, ax = basis
    B = poly_basis(x, deg, centre, half, tail, knots=knots, knot_power=r, atom=atom,
                   atom_params=atom_scaled(atom, ax, centre, half))
    N = poly_basis(x, range(nuisance), centre, half, tail)
    return np.hstack([B, N])


@dataclass
class MapFit:
    """Result of `fit_map`.

    Attributes
    ----------
    maps : dict int -> PolynomialMap
        For each degree p, the map on the full range with its chosen tail.
    nuisance : dict int -> ndarray
        For each degree, the coefficients of the nuisance powers 0..nuisance-1 of the
        scaled argument (xi = (x - centre) / half of the map).
    table : list of dict
        Per degree and tail: ``degree``, ``tail``, ``cv_rms``, ``extrapolation_rms``.
    best_degree : int
        The degree of smallest in-range cross-validation error.
    rms : float
        RMS residual of the best-degree map on all pairs.
    pairs : tuple of ndarray
        (x, v) used.
    """

    maps: dict
    nuisance: dict
    table: list
    best_degree: int
    rms: float
    pairs: tuple = field(repr=False, default=())


def fit_map(x, v, degrees, *, lead: int = 1, nuisance: int = 1, inner: float = INNER,
            folds: int = CV_FOLDS, ridge: float = RIDGE, tails=TAILS, lo=None,
            hi=None) -> MapFit:
    """Fit `PolynomialMap` candidates of each degree in `degrees` to the pairs (x, v).

    Parameters
    ----------
    x, v : array_like (n,)
    degrees : iterable of int or str
        Map specs to try: highest powers p (each >= lead), ``"spline"``, ``"pwl"``.
    lead : int
        Lowest power kept in the map (1; 2 for a feedback map).
    nuisance : int
        Powers 0..nuisance-1 fitted but not kept (1: a constant; 2: constant and linear).
    inner, folds, ridge, tails
        See the module constants.
    lo, hi : float, optional
        Data range of the returned maps (default: the range of x). Give the range of the
        argument over the whole estimation record when the pairs cover only part of it;
        the extrapolation test always uses the pairs' own range.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    v = np.asarray(v, dtype=float).reshape(-1)
    lo_p, hi_p = float(x.min()), float(x.max())
    centre, half = 0.5 * (lo_p + hi_p), 0.5 * (hi_p - lo_p)
    ih = inner * half
    inside = np.abs(x - centre) <= ih
    outside = ~inside
    table, maps, nuis = [], {}, {}
    cv = {}
    n = x.size
    edges = np.linspace(0, n, folds + 1).astype(int)
    for p in degrees:
        basis = map_basis(p, lead, x)
        if basis[3] is not None:        # an atom: its parameters from the grid
            grid = [map_basis(p, lead, x, ax) for ax in atom_grid(p, x)]
            fits = []
            for bs in grid:
                B = _design(x, bs, centre, half, "poly", nuisance)
                fits.append(rms(np.einsum("ki,i->k", B, _lstsq(B, v, ridge)) - v))
            basis = grid[int(np.nanargmin(fits))]
        nm = len(basis[0]) + basis[1].size + (basis[3] is not None)
        # in-range cross-validation (the tail does not matter inside the range)
        err = np.zeros(n)
        for f in range(folds):
            test = np.zeros(n, dtype=bool)
            test[edges[f]:edges[f + 1]] = True
            B = _design(x, basis, centre, half, "poly", nuisance)
            c = _lstsq(B[~test], v[~test], ridge)
            err[test] = np.einsum("ki,i->k", B[test], c) - v[test]
        cv[p] = rms(err)
        ext = {}
        for tail in tails:
            if outside.sum() >= 2 and inside.sum() > nm + nuisance:
                Bi = _design(x[inside], basis, centre, ih, tail, nuisance)
                c = _lstsq(Bi, v[inside], ridge)
                Bo = _design(x[outside], basis, centre, ih, tail, nuisance)
                ext[tail] = rms(np.einsum("ki,i->k", Bo, c) - v[outside])
            else:
                ext[tail] = np.nan
            table.append({"degree": p, "tail": tail, "cv_rms": cv[p],
                          "extrapolation_rms": ext[tail]})
        finite = {t: e for t, e in ext.items() if np.isfinite(e)}
        tail = min(finite, key=finite.get) if finite else "linear"
        lo_m = lo_p if lo is None else min(float(lo), lo_p)
        hi_m = hi_p if hi is None else max(float(hi), hi_p)
        cm, hm = 0.5 * (lo_m + hi_m), 0.5 * (hi_m - lo_m)
        B = _design(x, basis, cm, hm, tail, nuisance)
        c = _lstsq(B, v, ridge)
        maps[p] = PolynomialMap(c[:nm], basis[0], lo_m, hi_m, tail=tail, knots=basis[1],
                                knot_power=basis[2], atom=basis[3],
                                atom_params=atom_scaled(basis[3], basis[4], cm, hm))
        nuis[p] = c[nm:].copy()
    best = min(cv, key=cv.get)
    mb = maps[best]
    B = _design(x, map_basis(best, lead, x, atom_physical(mb) or None), mb.centre, mb.half,
                mb.tail, nuisance)
    resid = rms(np.einsum("ki,i->k", B, _lstsq(B, v, ridge)) - v)
    return MapFit(maps, nuis, table, best, resid, (x, v))
