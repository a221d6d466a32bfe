"""Identify a block-structured model from one measured input/output record.

`identify(u, y, structure)` runs the retrospective-cost pipeline of the library on
measured data, each stage an object with its error on the estimation data
(`IdentifiedModel.stages`):

(a) ``linear``: the best linear approximation (BLA), an output-error model whose
    order and input delay are chosen on a hold-out split (`bla.select_linear_order`);
(b) ``reconstruction``: the inaccessible intermediate signal, reconstructed by
    `InputReconstructor` (the retrospective-cost engine driving a copy of the
    linear block from (a), G_f its Markov parameters; `reconstruction`);
(c) ``static map``: a `PolynomialMap` fitted to the reconstructed pairs, ridge-
    regularised, with the tail beyond the data range chosen by an amplitude hold-out
    (`map_fit`);
(d) ``refinement`` (``refine=True``): a joint output-error (free-run prediction-
    error) fit of all parameters started from (a)-(c), by Levenberg-Marquardt with the
    exact Jacobian of the sensitivity equations (`refine`, `block_structures`).

Model orders and map degrees are chosen on estimation data only: the record's first
``1 - holdout`` part fits every candidate, its last ``holdout`` part scores them by
free-run RMS error, the smallest candidate within `MODEL_TOLERANCE` of the best wins,
and the winner is refitted on the whole record.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import scipy.signal as sps

from ...._validation import check_choice, fail
from .arguments import check_identify_args
from .bla import (ORDER_TOLERANCE, fit_linear_oe, frf_estimate, frf_orders, linear_orders,
                  select_linear_order)
from .block_structures import (BLOCK_STRUCTURES, FeedbackOE, HammersteinOE, LinearBlock,
                               LinearOE, WienerHammersteinOE, WienerOE)
from .identified_model import IdentifiedModel, Stage
from .initial_state import LEAD_IN_MAX, DataStart, LeadIn, lead_in_length
from .map_fit import (atom_grid, atom_scaled, fit_map, map_name, map_template,
                      tail_extrapolation)
from .poly_map import TAILS, PolynomialMap, poly_basis
from .reconstruction import RECON_SAMPLES, impulse_length, reconstruct_hidden
from .refine import lstsq, refine_oe, rms
from .structure_names import resolve_structure
from .wh_split import score_splits, wh_splits

__all__ = ["identify", "STRUCTURES", "DEGREES", "MAPS", "HOLDOUT", "MODEL_TOLERANCE", "OPTIONS",
           "START_METHODS", "IdentificationWarning"]

STRUCTURES = tuple(BLOCK_STRUCTURES)
#: Polynomial map degrees tried when `degree` is not given.
DEGREES = (3, 5)
#: Every map tried when `degree` is not given: the polynomials of `DEGREES`, a cubic spline
#: and a piecewise-linear map with free knots, an exponential and a saturation
#: (`map_fit.map_basis`).
MAPS = DEGREES + ("spline", "pwl", "exp", "tanh")
#: Fraction of the record held out to choose orders and degrees.
HOLDOUT = 0.2
#: Parsimony of the model choice: the smallest candidate within this fraction of the best
#: hold-out RMS is kept.
MODEL_TOLERANCE = ORDER_TOLERANCE
#: Highest BLA order tried.
MAX_ORDER = 6
#: Evaluation budgets of the candidate refinements and of the final one.
SELECT_NFEV = 30
FINAL_NFEV = 100
#: Longest transient skipped at the start of the record, as a fraction of it.
MAX_SKIP_FRACTION = 0.05

#: Options accepted by `identify` (keyword -> meaning).
OPTIONS = {
    "degree": "polynomial map degree (int); default: chosen among MAPS (polynomials of "
              "DEGREES, a cubic spline, a piecewise-linear map) on the hold-out",
    "nk": "input delay of the linear part (0 or 1); default: chosen on the hold-out",
    "holdout": "fraction of the record held out for the choices (default 0.2)",
    "max_order": "highest linear order tried (default 6)",
    "recon_samples": "samples of the retrospective-cost reconstruction (default 100000)",
    "max_nfev": "evaluation budget of the final refinement (default 100)",
    "select_nfev": "evaluation budget of each candidate refinement (default 30)",
    "start": "start of the nonlinear candidates: 'auto' (default: both the reconstruction's "
             "and the least-squares map's, scored on the hold-out), 'reconstruction' or "
             "'least-squares'",
    "progress": "True/False: progress bar (default: only on a terminal)",
}
#: Starts of the nonlinear candidates (option ``start``).
START_METHODS = ("auto", "reconstruction", "least-squares")


class _Progress:
    def __init__(self, enabled, total):
        self.bar = None
        if enabled:
            from ....report.progress import ProgressBar
            self.bar = ProgressBar(total, label="identify ", enabled=True)

    def __call__(self, text):
        if self.bar is not None:
            self.bar.total = max(self.bar.total, self.bar.done + 1)
            self.bar.advance(text)

    def grow(self, n):
        if self.bar is not None:
            self.bar.total = self.bar.done + n


def identify(u, y, structure, *, dt=1.0, order=None, refine=True, **options) -> IdentifiedModel:
    """Identify a model of `structure` from the measured record (u, y).

    Parameters
    ----------
    u : array_like (N,) or (N, nu)
        Measured input; any persistently exciting signal (filtered noise, multisines,
        amplitude ramps). Several inputs only for ``"linear"``.
    y : array_like (N,) or (N, ny)
        Measured output (several only for ``"linear"``: one MISO model per output).
    structure : {"linear", "hammerstein", "wiener", "wiener-hammerstein", "feedback"}
        ``"linear"`` y = B/A u + c; ``"hammerstein"`` y = L(f(u)); ``"wiener"``
        y = f(L(u)); ``"wiener-hammerstein"`` y = G2(f(G1(u))); ``"feedback"``
        A y = B u + D f(y): linear dynamics with a static map of the output fed back
        into its input (the Duffing / Silverbox type). Case, ``_`` and spaces
        do not matter (``"Wiener_Hammerstein"``); an unknown name says the closest.
    dt : float
        Sampling period in seconds (for the python-control blocks and plots).
    order : int, optional
        Order n of the linear part (n poles); default chosen on the hold-out.
    refine : bool
        Run stage (d), the joint output-error refinement.
    **options
        See `OPTIONS` (``degree``, ``nk``, ``holdout``, ``max_order``,
        ``recon_samples``, ``max_nfev``, ``select_nfev``, ``progress``).

    Returns
    -------
    IdentifiedModel

    Raises
    ------
    ValueError, ArgumentTypeError
        Every argument is checked first (`arguments.check_identify_args`): records of
        different lengths or with time along the second axis, strings, bools, complex
        numbers, NaN/inf or entries beyond 1e100, a constant input or output, an
        unknown structure or option, a non-bool `refine` or `progress`, an order or
        degree out of range, several inputs/outputs for a nonlinear structure.
    """
    owner = "identify"
    structure = resolve_structure(owner, structure, STRUCTURES)
    a = check_identify_args(u, y, structure, dt, order, refine, options,
                            structures=STRUCTURES, known_options=OPTIONS,
                            holdout_default=HOLDOUT, max_order_default=MAX_ORDER,
                            recon_default=RECON_SAMPLES, max_nfev_default=FINAL_NFEV,
                            select_nfev_default=SELECT_NFEV)
    U, Y, dt, order, refine = a["U"], a["Y"], a["dt"], a["order"], a["refine"]
    degree, nk, max_order, show = a["degree"], a["nk"], a["max_order"], a["show"]
    recon_samples, max_nfev, select_nfev = a["recon_samples"], a["max_nfev"], a["select_nfev"]
    N, n_fit = U.shape[0], a["n_fit"]
    start = check_choice(owner, "start", options.get("start", "auto"), START_METHODS)
    orders = [order] if order is not None else list(range(1, max_order + 1))
    delays = [nk] if nk is not None else [0, 1]
    degrees = [degree] if degree is not None else list(MAPS)
    progress = _Progress(show, 2 * len(orders) * len(delays) + 6)
    ctx = dict(N=N, n_fit=n_fit, orders=orders, delays=delays, degrees=degrees, order=order,
               recon_samples=recon_samples, max_nfev=max_nfev, select_nfev=select_nfev,
               refine=refine, progress=progress, start=start)
    if structure == "linear":
        return _identify_linear(U, Y, dt, ctx)
    return _identify_nonlinear(structure, U[:, 0], Y[:, 0], dt, ctx)


class IdentificationWarning(UserWarning):
    """`identify` kept the linear model, or refused a stage: the message says why."""


def _prefetch_kernels() -> None:
    """On a fresh install: the later stages' kernels compile in the background (`_jit.prefetch`)
    while the linear stage runs here (the reconstruction's closed loop, the free runs)."""
    from ....core import _jit, _kernels
    from . import _oe_kernels
    _jit.prefetch(_kernels.closed_loop_run, _oe_kernels.feedback_run)


# -- (a) the linear part ---------------------------------------------------------
def _skip(U, y, n_fit):
    """(skip, lead): the transient left out of the costs and the lead-in of every fit.

    skip: the 99.9 %-energy length of a quick 2nd-order BLA, at most `MAX_SKIP_FRACTION`
    of the record. lead: `initial_state.lead_in_length` of that BLA when a fitted lead-in
    (the record starting from the steady state of a constant input instead of rest)
    improves the quick BLA's error on the fit part by more than `MODEL_TOLERANCE`, else 0
    (a record that starts near rest is fitted from rest, as it is).
    """
    s, th, res = fit_linear_oe(U[:n_fit], y[:n_fit], *linear_orders(2, 1), max_nfev=10)
    (b, a), *_ = s.linear_coefficients(th)
    skip = int(min(impulse_length(b, a), MAX_SKIP_FRACTION * y.size))
    lead = lead_in_length([(b, a)], cap=min(LEAD_IN_MAX, y.size))
    _, _, res_l = fit_linear_oe(U[:n_fit], y[:n_fit], *linear_orders(2, 1), max_nfev=10,
                                theta0=th, skip=skip, lead=lead)
    e0 = rms((s.simulate(th, U[:n_fit]) - y[:n_fit])[skip:])
    return skip, (lead if res_l.rms < (1 - MODEL_TOLERANCE) * e0 else 0)


def _bla(U, y, ctx, skip):
    choice = select_linear_order(U, y, ctx["n_fit"], orders=ctx["orders"],
                                 delays=ctx["delays"], skip=skip, lead=ctx["lead"],
                                 progress=ctx["progress"])
    row = next(r for r in choice.table if r["order"] == choice.order and r["nk"] == choice.nk)
    s = LinearOE(*linear_orders(choice.order, choice.nk), nu=U.shape[1])
    s.scale = float(np.std(y)) or 1.0
    return choice, s, row["theta"], row["levels"], row


def _public_rows(table):
    return [{k: v for k, v in r.items() if k not in ("theta", "levels")} for r in table]


def _init_info(y, lead, noise, rest_lead=0, data_start=False):
    return {"y_range": (float(np.min(y)), float(np.max(y))), "lead": int(lead),
            "noise": float(noise) if np.isfinite(noise) else None,
            "rest_lead": int(rest_lead), "data_start": bool(data_start)}


def _identify_linear(U, Y, dt, ctx):
    parts, stages, infos, holdouts = [], [], [], []
    for i in range(Y.shape[1]):
        y = Y[:, i]
        skip, lead = _skip(U, y, ctx["n_fit"])
        ctx["lead"] = lead
        choice, s, th, levels, row = _bla(U, y, ctx, skip)
        wrap = LeadIn(s, lead, U.shape[1], float(np.std(U)))
        res = refine_oe(wrap, np.r_[th, levels], U, y, skip=skip, max_nfev=ctx["max_nfev"])
        ctx["progress"]("final fit")
        parts.append((s, res.theta[:s.ntheta]))
        table = _public_rows(choice.table)
        chosen = _public_rows([row])[0]
        holdouts.append({"chosen": chosen, "candidates": table, "n_fit": ctx["n_fit"],
                         "skip": skip, "lead": lead})
        infos.append(_init_info(y, lead, row["holdout_rms"]))
        stages.append(Stage("linear", res.rms,
                            f"output-error model of order {choice.order}, delay {choice.nk} "
                            f"(output {i}), chosen on the hold-out, refitted on the record",
                            {"order": choice.order, "nk": choice.nk, "skip": skip,
                             "lead": lead, "orders_tried": table}))
    summary = ", ".join(f"order {st.details['order']} (delay {st.details['nk']})"
                        for st in stages)
    holdout = holdouts[0] if len(holdouts) == 1 else {**holdouts[0], "outputs": holdouts}
    return IdentifiedModel("linear", parts, dt, stages, summary, holdout=holdout,
                           init_info=infos)


# -- (b), (c): intermediate signal and map, per structure --------------------------
def _poly(x, n):
    out = np.zeros(n)
    x = np.asarray(x, dtype=float)
    m = min(n, x.size)
    out[:m] = x[:m]
    return out


def _reconstruct(b, a, y_v, ctx):
    """`reconstruct_hidden`, or (None, reason) when it diverged or did not follow y_v."""
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            rec = reconstruct_hidden(b, a, y_v, max_samples=ctx["recon_samples"])
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as err:
        return None, f"the reconstruction failed: {type(err).__name__}: {err}"
    if not np.all(np.isfinite(rec.vhat)):
        bad = int(np.flatnonzero(~np.isfinite(rec.vhat))[0])
        return None, f"the reconstruction diverged at sample {bad}"
    if not rec.z_rms <= rec.target_rms:
        return None, (f"the reconstruction did not follow its target (residual "
                      f"{rec.z_rms:.3g} against {rec.target_rms:.3g})")
    return rec, ""


def _map_templates(ctx, lead, x, lo, hi, mapfit):
    """Per map spec, the map basis of the start: the one of the map stage, or (without
    reconstructed pairs) the map on [lo, hi] with a linear tail, knots from x."""
    out = {}
    for p in ctx["degrees"]:
        if mapfit is not None:
            out[p] = mapfit.maps[p]
        else:
            lo_, hi_ = (lo, hi) if hi > lo else (lo - 1.0, lo + 1.0)
            out[p] = map_template(p, lead, x, lo_, hi_)
    return out


def _poly_degree(ctx):
    """The lowest polynomial degree among the map specs (3 when there is none)."""
    return min((p for p in ctx["degrees"] if isinstance(p, (int, np.integer))), default=3)


def _ls_map(fm, x, b, a, target, nuisance, skip):
    """(map, nuisance coef, rms): the map fm's coefficients by least squares of
    B/A [f(x) + sum_j n_j xi^j] against target (the start without reconstruction); an
    atom's parameters the best of its grid (`map_fit.atom_grid`)."""
    best = None
    grid = [None] if fm.atom is None else atom_grid(fm.atom, x[skip:])
    for ax in grid:
        f = fm if ax is None else fm.with_params(np.r_[fm.coef, atom_scaled(fm.atom, ax,
                                                                              fm.centre,
                                                                              fm.half)])
        Phi = f.basis(x)
        Nu = poly_basis(x, range(nuisance), f.centre, f.half, f.tail)
        X = sps.lfilter(b, a, np.hstack([Phi, Nu]), axis=0)[skip:]
        if not np.all(np.isfinite(X)):
            continue
        c = lstsq(X, target[skip:])
        e = rms(np.einsum("ki,i->k", X, c) - target[skip:])
        if best is None or e < best[0]:
            best = (e, f.with_coef(c[:Phi.shape[1]]), c[Phi.shape[1]:])
    if best is None:
        return fm, np.zeros(nuisance), np.inf
    return best[1], best[2], best[0]


def _starts(ctx, rec_coefs, ls_coefs):
    """The starts to build: [(name, {degree: (map, nuisance)})] by the `start` option."""
    out = []
    if ctx["start"] in ("auto", "reconstruction") and rec_coefs is not None:
        out.append(("reconstruction", rec_coefs))
    if ctx["start"] in ("auto", "least-squares") or not out:
        out.append(("least-squares", ls_coefs))
    return out


def _lower_bla(ctx, s_bla, n):
    """((b, a), offset) of the linear stage's fit of order n < the BLA's (same delay),
    the linear part of the candidates of that order (the BLA's own polynomials cut to a
    lower order are no start); None for the BLA's order and above, or without the fit."""
    nk = s_bla.block.nk
    if n >= s_bla.block.na:
        return None
    for row in ctx.get("bla_table", []):
        if row["order"] == n and row["nk"] == nk and np.all(np.isfinite(row["theta"])):
            sb = LinearOE(*linear_orders(n, nk))
            return sb.linear_coefficients(row["theta"])[0], float(row["theta"][-1])
    return None


def _feedback_start(U, y, ctx, s_bla, th_bla, skip):
    n_fit = ctx["n_fit"]
    (b, a), = s_bla.linear_coefficients(th_bla)
    c = th_bla[-1]
    D = b.copy()
    D[0] = 0.0                                   # the strictly proper part of the BLA
    # (b) the BLA's output error is D / A v, v the part of the feedback it misses
    y_v = y[:n_fit] - ctx["bla_sim"][:n_fit]
    rec, reason = _reconstruct(D, a, y_v, ctx)
    lo, hi = np.min(y[skip:n_fit]), np.max(y[skip:n_fit])
    mapfit = None
    if rec is not None:
        mapfit = fit_map(y[:rec.n], rec.vhat, ctx["degrees"], lead=2, nuisance=2, lo=lo, hi=hi)
    fms = _map_templates(ctx, 2, y[skip:n_fit], lo, hi, mapfit)
    ls = {p: _ls_map(fms[p], y[:n_fit], D, a, y_v, 2, skip)[:2] for p in ctx["degrees"]}
    rc_ = None if mapfit is None else {p: (mapfit.maps[p], mapfit.nuisance[p])
                                       for p in ctx["degrees"]}
    cands = []
    L = max(a.size, D.size)
    for start, coefs in _starts(ctx, rc_, ls):
        for p in ctx["degrees"]:
            fm, (c0, k1) = coefs[p]
            A = _poly(a, L) - k1 / fm.half * _poly(D, L)    # the map's linear part into A
            e0 = c * np.sum(a) + np.sum(D) * (c0 - k1 * fm.centre / fm.half)
            for n, nk in itertools.product(_orders(ctx, s_bla), ctx["delays"]):
                na, nb, _ = linear_orders(n, nk)
                st = FeedbackOE(na, nb, nk, n, fm)
                bn, an, cn, An, Dn, e0n = b, a, c, A, D, e0
                low = _lower_bla(ctx, s_bla, n)
                if low is not None:                  # the linear stage's fit of order n
                    (bn, an), cn = low
                    Dn = bn.copy()
                    Dn[0] = 0.0
                    Ln = max(an.size, Dn.size)
                    An = _poly(an, Ln) - k1 / fm.half * _poly(Dn, Ln)
                    e0n = cn * np.sum(an) + np.sum(Dn) * (c0 - k1 * fm.centre / fm.half)
                th = np.concatenate([_poly(An[1:], na), _poly(bn[nk:], nb),
                                     _poly(Dn[1:], n), fm.params, [e0n]])
                base = np.concatenate([_poly(an[1:], na), _poly(bn[nk:], nb),
                                       _poly(Dn[1:], n), _zero_map(fm),
                                       [cn * np.sum(an)]])   # the BLA
                cands.append(({"order": n, "nk": nk, "degree": p, "tail": fm.tail,
                               "start": start}, st, th, base))
    return rec, reason, mapfit, cands


def _hammerstein_start(U, y, ctx, s_bla, th_bla, skip):
    n_fit = ctx["n_fit"]
    (b, a), = s_bla.linear_coefficients(th_bla)
    c = th_bla[-1]
    rec, reason = _reconstruct(b, a, y[:n_fit] - c, ctx)
    lo, hi = np.min(U[:n_fit, 0]), np.max(U[:n_fit, 0])
    mapfit = None
    if rec is not None:
        mapfit = fit_map(U[:rec.n, 0], rec.vhat, ctx["degrees"], lead=1, nuisance=1,
                         lo=lo, hi=hi)
    fms = _map_templates(ctx, 1, U[:n_fit, 0], lo, hi, mapfit)
    ls = {p: _ls_map(fms[p], U[:n_fit, 0], b, a, y[:n_fit] - c, 1, skip)[:2]
          for p in ctx["degrees"]}
    rc_ = None if mapfit is None else {p: (mapfit.maps[p], mapfit.nuisance[p])
                                       for p in ctx["degrees"]}
    gain = np.sum(b) / np.sum(a)
    # the map's constant passes through L into the output offset
    cands = []
    for start, coefs in _starts(ctx, rc_, ls):
        cands += _block_and_map_candidates(HammersteinOE, ctx, s_bla, b, a, fms, coefs,
                                           lambda c0: c + gain * c0, c, gain, start)
    return rec, reason, mapfit, cands


def _wiener_start(U, y, ctx, s_bla, th_bla, skip):
    n_fit = ctx["n_fit"]
    (b, a), = s_bla.linear_coefficients(th_bla)
    x = sps.lfilter(b, a, U[:n_fit, 0])           # the linear block's output (computed)
    mapfit = fit_map(x[skip:], y[skip:n_fit], ctx["degrees"], lead=1, nuisance=1)
    coefs = {p: (mapfit.maps[p], mapfit.nuisance[p]) for p in ctx["degrees"]}
    cands = _block_and_map_candidates(WienerOE, ctx, s_bla, b, a, mapfit.maps, coefs,
                                      lambda c0: c0, th_bla[-1], 1.0, "least-squares")
    return None, "", mapfit, cands


def _identity_map(fm):
    """Parameters of f(x) = x - centre in the map's basis (degree 1 first; free knots
    where they are)."""
    coef = np.zeros(fm.coef.size)
    coef[0] = fm.half
    return np.r_[coef, fm.params[fm.coef.size:]]


def _zero_map(fm):
    """Parameters of f = 0 in the map's basis (free knots where they are)."""
    return np.r_[np.zeros(fm.coef.size), fm.params[fm.coef.size:]]


def _block_and_map_candidates(cls, ctx, s_bla, b, a, fms, coefs, offset, c_bla, gain, start):
    """Starts of a one-block-one-map structure for every degree, order and delay.

    `fms[p]` is the map basis of degree p and `coefs[p]` = (map, nuisance) its start;
    `offset(c0)` is the output offset for a map constant c0. Each start carries its base:
    the same structure with the identity map, i.e. the BLA (`c_bla` its offset, `gain` the
    gain from the map's output to y: 1 for Wiener, L(1) for Hammerstein).
    """
    cands = []
    for p in ctx["degrees"]:
        fm, nuis = coefs[p]
        for n, nk in itertools.product(_orders(ctx, s_bla), ctx["delays"]):
            blk = LinearBlock(*linear_orders(n, nk))
            st = cls(blk.na, blk.nb, blk.nk, fm)
            low = _lower_bla(ctx, s_bla, n)
            if low is None:
                lin = blk.theta_of(b, a)
                th = np.concatenate([lin, fm.params, [offset(nuis[0])]])
                base = np.concatenate([lin, _identity_map(fm), [c_bla + gain * fm.centre]])
            else:                                    # the linear stage's fit of order n
                (bn, an), cn = low
                lin = blk.theta_of(bn, an)
                if cls is HammersteinOE:             # its own offset and gain
                    g = float(np.sum(bn) / np.sum(an))
                    c_out = cn + g * nuis[0]
                else:                                # Wiener: the map carries the offset
                    g, cn, c_out = gain, c_bla, offset(nuis[0])
                th = np.concatenate([lin, fm.params, [c_out]])
                base = np.concatenate([lin, _identity_map(fm), [cn + g * fm.centre]])
            cands.append(({"order": n, "nk": nk, "degree": p, "tail": fm.tail,
                           "start": start}, st, th, base))
    return cands


#: Splits of the BLAs kept as Wiener-Hammerstein starts (best split scores first), and
#: the best of them also started from the retrospective-cost reconstruction.
WH_SPLITS_KEPT = 8
WH_RECONSTRUCTED = 2


def _wh_blas(u, y, ctx, s_bla, th_bla, skip):
    """{order: [(b, a), ...]}: the BLAs whose poles and zeros are split, for every order
    the candidates may take (`_orders`) and every input delay tried (``ctx["delays"]``):
    the linear stage's fit of that order and delay, and the frequency-domain fit
    (polished by the output-error fit).

    A Wiener-Hammerstein BLA must show the poles of both blocks, but the nonlinear
    distortion can hide some from the output error of the linear stage (on the Wiener-
    Hammerstein benchmark's twin, orders 4 to 8 all give 43.3 mV). The Welch estimate of
    the frequency response averages the distortion out; weighted by the estimate's own
    variance, the rational fit's misfit shows the order the dynamics need
    (``ctx["fd_order"]``, set here). On short records that estimate is too noisy to show
    weak poles: the orders above are tried too, while they pay (`_screen_orders`).

    Both delays are split, not only the linear stage's: the BLA's delay is chosen on its
    own output error, where a zero near z = -1 (beyond the input's band) costs nothing,
    but the map's harmonics reach that band through G2. On the twin's draws 3 and 4 the
    BLA's delay 1 left the refinement at 5.5 and 2.3 mV; delay 0 reached 0.31 and 0.53 mV.
    """
    nk_bla, n_bla = s_bla.block.nk, s_bla.block.na
    out = {n_bla: [s_bla.linear_coefficients(th_bla)[0]]}
    for row in ctx.get("bla_table", []):
        if row["nk"] in ctx["delays"] and (row["order"], row["nk"]) != (n_bla, nk_bla):
            sb = LinearOE(*linear_orders(row["order"], row["nk"]))
            out.setdefault(row["order"], []).append(sb.linear_coefficients(row["theta"])[0])
    try:
        frf = frf_estimate(u, y, skip)
    except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
        frf = None
    fits = {}
    for nk in ctx["delays"]:
        fits[nk], n_ok = [], None
        if frf is not None:
            try:
                fits[nk], n_ok = frf_orders(frf, sorted(set(ctx["orders"]) | {n_bla + 1}), nk)
            except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
                pass
        if nk == nk_bla:
            ctx["fd_order"] = n_ok
    # the orders from the frequency-domain order of the BLA's delay, set above
    orders = set(_orders(ctx, s_bla))
    for nk in sorted(fits, key=lambda d: d != nk_bla):
        for n, bf, af, _ in fits[nk]:
            if n not in orders:
                continue
            na, nb, _ = linear_orders(n, nk)
            th0 = np.r_[_poly(af[1:], na), _poly(bf[nk:], nb), 0.0]
            th0[-1] = float(np.mean((y - sps.lfilter(bf, af, u))[skip:]))    # its offset
            try:
                s, th, _ = fit_linear_oe(u[:, None], y, na, nb, nk, theta0=th0,
                                         max_nfev=ctx["select_nfev"], skip=skip)
            except (ValueError, np.linalg.LinAlgError):
                continue
            out.setdefault(n, []).append(s.linear_coefficients(th)[0])
    return {n: v for n, v in out.items() if n in orders}


def _wh_start(U, y, ctx, s_bla, th_bla, skip):
    """The Wiener-Hammerstein starts, built order by order when the screening reaches an
    order (`_WHStarts`): the BLAs of every order are fitted here, their splits scored and
    their maps started only for the orders `_screen_orders` tries."""
    n_fit = ctx["n_fit"]
    blas = _wh_blas(U[:n_fit, 0], y[:n_fit], ctx, s_bla, th_bla, skip)
    starts = _WHStarts(U, y, ctx, th_bla[-1], skip, blas)
    return None, "", None, starts


class _WHStarts:
    """Wiener-Hammerstein starts of each BLA order, built on demand (`build(n)`).

    For each BLA order, every split of the poles and zeros of its BLAs is scored by its
    best spline map (least squares through G2); the best `WH_SPLITS_KEPT` are starts, the
    best `WH_RECONSTRUCTED` of them also from the reconstruction. ``rec``, ``reason`` and
    ``mapfit`` are the stage's reconstruction: that of the best-scoring split
    reconstructed among the orders built.
    """

    def __init__(self, U, y, ctx, c, skip, blas):
        self.U, self.y, self.ctx, self.c, self.skip, self.blas = U, y, ctx, c, skip, blas
        self.orders = sorted(blas)
        self.rec, self.mapfit, self.reason, self.best = None, None, "", np.inf
        self.k_split, self.kept, self.built = 0, [], {}

    def build(self, n):
        if n in self.built:
            return self.built[n]
        ctx, skip, c, U = self.ctx, self.skip, self.c, self.U
        n_fit = ctx["n_fit"]
        u, yf = U[:n_fit, 0], self.y[:n_fit]
        # the maps' least-squares starts on the samples the candidates are screened on (a
        # long record's start costs then do not grow with its length)
        n_s = _screen_length(n_fit, skip)
        by_delay = {}
        for b, a in self.blas.get(n, []):
            by_delay.setdefault(_delay_of(b), []).extend(
                score_splits(u, yf, wh_splits(b, a), skip=skip))
        # the best splits of each delay, ranked within it (those of one delay must not
        # crowd out the other's, nor take its reconstructions)
        scores = sorted(((rank,) + t for v in by_delay.values()
                         for rank, t in enumerate(sorted((t for t in v if np.isfinite(t[0])),
                                                         key=lambda t: t[0])[:WH_SPLITS_KEPT])),
                        key=lambda t: t[1])
        cands = []
        for rank, score, (b1, a1), (b2, a2), _, _ in scores:
            self.kept.append(score)
            x = sps.lfilter(b1, a1, U[:, 0])
            lo, hi = np.min(x[skip:n_fit]), np.max(x[skip:n_fit])
            rec, reason, mapfit = None, "", None
            if rank < WH_RECONSTRUCTED and ctx["start"] != "least-squares":
                rec, reason = _reconstruct(b2, a2, yf - c, ctx)
                if rec is not None:
                    m = min(rec.n, n_s)
                    mapfit = fit_map(x[:m], rec.vhat[:m], ctx["degrees"], lead=1,
                                     nuisance=1, lo=lo, hi=hi)
                if self.rec is None and (rec is not None or not self.reason):
                    self.best = score
                if rec is not None and (self.rec is None or score < self.best):
                    self.rec, self.mapfit, self.reason, self.best = rec, mapfit, reason, score
                elif self.rec is None:
                    self.reason = reason
            fms = _map_templates(ctx, 1, x[skip:n_fit], lo, hi, mapfit)
            fits = {p: _ls_map(fms[p], x[:n_s], b2, a2, yf[:n_s] - c, 1, skip)
                    for p in ctx["degrees"]}
            ls = {p: f[:2] for p, f in fits.items()}
            rc_ = None if mapfit is None else {p: (mapfit.maps[p], mapfit.nuisance[p])
                                               for p in ctx["degrees"]}
            blk1 = _block_for(b1, a1)
            blk2 = _block_for(b2, a2)
            gain2 = np.sum(b2) / np.sum(a2)
            for start, coefs in _starts(ctx, rc_, ls):
                for p in ctx["degrees"]:
                    fm, nuis = coefs[p]
                    st = WienerHammersteinOE(blk1, blk2, fm)
                    th = np.concatenate([blk1.theta_of(b1, a1), fm.params,
                                         blk2.theta_of(b2, a2), [c + gain2 * nuis[0]]])
                    base = np.concatenate([blk1.theta_of(b1, a1), _identity_map(fm),
                                           blk2.theta_of(b2, a2), [c + gain2 * fm.centre]])
                    cands.append(({"order": (blk1.na, blk2.na), "nk": blk1.nk, "degree": p,
                                   "tail": fm.tail, "start": start, "split": self.k_split,
                                   "bla_order": n, "split_rms": score,
                                   "ls_rms": fits[p][2]}, st, th, base))
            self.k_split += 1
        if self.rec is not None:
            self.rec.split_scores = list(self.kept)
        self.built[n] = cands
        return cands


def _wh_first(cands):
    """The Wiener-Hammerstein candidates screened first: for each BLA order and input
    delay, the `WH_SPLITS_KEPT` (split, map) pairs of smallest least-squares error of the
    map through G2 (both starts of each pair)."""
    keep = set()
    for n, nk in {(c[0]["bla_order"], c[0]["nk"]) for c in cands}:
        pairs = {}
        for c in cands:
            if (c[0]["bla_order"], c[0]["nk"]) == (n, nk):
                key = (c[0]["split"], str(c[0]["degree"]))
                pairs[key] = min(pairs.get(key, np.inf), c[0]["ls_rms"])
        keep |= set(sorted(pairs, key=pairs.get)[:WH_SPLITS_KEPT])
    return [c for c in cands if (c[0]["split"], str(c[0]["degree"])) in keep]


def _delay_of(b) -> int:
    """The input delay of a numerator in powers of q^-1 (its first nonzero tap)."""
    nz = np.flatnonzero(np.asarray(b, dtype=float) != 0)
    return int(nz[0]) if nz.size else 0


def _block_for(b, a):
    a = np.trim_zeros(np.asarray(a, dtype=float), "b")
    b = np.trim_zeros(np.asarray(b, dtype=float), "b")
    nk = _delay_of(b)
    return LinearBlock(a.size - 1, max(b.size - nk, 1), nk)


#: Scalings of the map tried when a start diverges or is worse than the linear part alone.
MAP_SHRINK = (1.0, 0.5, 0.25, 0.1, 0.0)


def _free_run_rms(st, th, u, y, skip):
    """Free-run RMS error after `skip` (inf when the run diverges or a block fails)."""
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            e = rms((st.simulate(th, u) - y)[skip:])
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        return np.inf
    return e if np.isfinite(e) else np.inf


def _shrink_map(st, th, base, u, y, skip):
    """(theta, rms): base + alpha (th - base) for the best alpha of `MAP_SHRINK`.

    `base` is the same structure with the linear part of the BLA and an identity (or, in
    feedback, zero) map: the BLA itself. A map from rough reconstructed pairs can make a
    feedback loop (or a map's tail) diverge in simulation; alpha = 0 is the BLA, so the
    start is never worse than stage (a) on this record.
    """
    best, best_e = base, np.inf
    for alpha in MAP_SHRINK:
        t = base + alpha * (th - base)
        e = _free_run_rms(st, t, u, y, skip)
        if e < best_e:
            best, best_e = t, e
    return best, best_e


#: The nonlinear candidates also try this many orders below the lower of the BLA's and
#: the frequency-domain order: a static map inside a loop can raise the order of the
#: BLA above the system's own (a dead zone in the feedback of a 2nd-order system gives
#: a 4th-order BLA).
ORDERS_BELOW = 2


def _orders(ctx, s_bla):
    """Orders the nonlinear candidates may take: from `ORDERS_BELOW` under the lower of
    the BLA's and the frequency-domain order (`_fd_order`; at least 1) up to the highest
    order tried (at least the BLA's and the next); `_screen_orders` tries them upwards
    while they pay."""
    n = s_bla.block.na
    if ctx["order"] is not None:
        return [n]
    top = max(max(ctx["orders"]), n + 1)
    nf = ctx.get("fd_order") or n
    return list(range(max(1, min(n, nf) - ORDERS_BELOW), top + 1))


def _fd_order(u, y, ctx, nk, skip):
    """The smallest order whose frequency-domain fit is adequate (`bla.frf_orders`), or None."""
    try:
        _, n = frf_orders(frf_estimate(u, y, skip), ctx["orders"], nk)
    except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
        return None
    return int(n)


_STARTS = {"feedback": _feedback_start, "hammerstein": _hammerstein_start,
           "wiener": _wiener_start, "wiener-hammerstein": _wh_start}


def _label(row):
    return {k: row[k] for k in ("order", "nk", "degree", "tail", "start", "input_map")
            if k in row}


def _score(cand, u, y, n_fit, skip, ctx, nfev=None, n_refine=None):
    """Refine a candidate on the fit part (with ``refine``); score it on the hold-out.

    `nfev` is the refinement's budget (default ``ctx["select_nfev"]``), on the first
    `n_refine` samples (default the fit part). A candidate whose simulation or refinement
    fails (a block class refusing its parameters, a diverged run) is refused: its row
    says why and scores inf.
    """
    n_refine = n_fit if n_refine is None else n_refine
    label, st, th = cand
    row = dict(label, ntheta=st.ntheta - 1)
    nfev = ctx["select_nfev"] if nfev is None else nfev
    try:
        if "start_rms" not in row:
            row["start_rms"] = _free_run_rms(st, th, u, y, skip)
        if ctx["refine"] and nfev > 0:
            res = refine_oe(st, th, u[:n_refine], y[:n_refine], skip=skip, max_nfev=nfev)
            th = res.theta
            row["nfev"] = row.get("nfev", 0) + res.nfev
        if _runaway_atom(st, th):
            raise ValueError(RUNAWAY_REASON)
        if not st.stable(th):
            st = _stable_tail(st, th, u, y, n_fit)
            row.update(tail=getattr(st, "inner", st).fmap.tail, tail_from="stability")
        with np.errstate(over="ignore", invalid="ignore"):
            yh = st.simulate(th, u)
        row["holdout_rms"] = rms(yh[n_fit:] - y[n_fit:])
        row["fit_rms"] = rms((yh - y)[skip:n_fit])
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as err:
        row.update(holdout_rms=np.inf, fit_rms=np.inf,
                   refused=f"{type(err).__name__}: {err}")
    if not np.isfinite(row["holdout_rms"]):
        row["holdout_rms"] = np.inf
        row.setdefault("refused", "the simulation diverged on the hold-out")
    return row, st, th


#: Largest rate of an exponential atom, in units of its map range's half width. Beyond it
#: the atom is a spike at the end of the range (at 50 it is exp(-5) a tenth of the range
#: before its end, exp(-50) at the centre): a corner the refinement ran to, not a map, and
#: its tangent tail is astronomic (a tanks twin: rate 5e49, a test run at 1e104).
EXP_RATE_MAX = 50.0
RUNAWAY_REASON = (f"the exponential map's rate ran away (above {EXP_RATE_MAX:g} per half "
                  "range): a spike at the end of its range, not a map")


def _map_of(st, th):
    """The static map (a `PolynomialMap` with its parameters, or None) of a candidate's
    structure, wrapped or not, at parameters th (the structure's own come first)."""
    inner = getattr(st, "inner", st)
    return inner.static_map(np.asarray(th, dtype=float)[:inner.ntheta])


def _runaway_atom(st, th):
    """True when the map of a candidate (parameters th) is an exponential beyond
    `EXP_RATE_MAX`."""
    fm = _map_of(st, th)
    return fm is not None and fm.atom == "exp" and abs(fm.atom_params[0]) > EXP_RATE_MAX


def _with_tail(st, tail):
    """A candidate's structure (wrapped or not) with its map continued by `tail`."""
    inner = getattr(st, "inner", st)
    new = inner.with_tail(tail)
    return st.rewrap(new) if inner is not st else new


def _stable_tail(st, th, u, y, n_fit):
    """The candidate with the other tail of its map that keeps it stable and scores best on
    the hold-out (a feedback loop linearised at the tangent of a steep map's end is
    unstable; a constant or the map's own continuation may not be). Raises ValueError
    (the candidate is refused) when no tail does, or the blocks themselves are unstable."""
    inner = getattr(st, "inner", st)
    alts = [_with_tail(st, t) for t in TAILS if t != inner.fmap.tail] \
        if inner.name == "feedback" else []
    best, err = None, np.inf
    for alt in alts:
        if not alt.stable(th):
            continue
        with np.errstate(over="ignore", invalid="ignore"):
            e = rms(alt.simulate(th, u)[n_fit:] - y[n_fit:])
        if e < err or best is None:
            best, err = alt, e
    if best is None:
        raise ValueError("unstable: " + UNSTABLE_REASON.get(inner.name, UNSTABLE_REASON[None]))
    return best


#: Why a candidate whose blocks are unstable is refused (`_score`).
UNSTABLE_REASON = {
    "feedback": "the loop linearised at a tail of its map (beyond the data range) is "
                "unstable: a record that leaves the estimation range diverges",
    None: "a linear block has a pole on or outside the unit circle"}


#: Budget of each candidate's screening refinement; the `REFINE_KEPT` best screened
#: candidates (distinct orders, delays and maps) then get the rest of ``select_nfev``.
SCREEN_NFEV = 8
REFINE_KEPT = 2
#: The other maps are screened at this many of the best (order, delay, split) found with
#: the first map.
MORE_KEPT = 2
#: Samples of the screening refinements (the start of the fit part; long records are
#: screened on part of it, every candidate on the same samples).
SCREEN_SAMPLES = 20000


#: Lead-in levels tried for a nonlinear start, as quantiles of the input.
LEVEL_QUANTILES = np.linspace(0.0, 1.0, 11)


def _start_level(st, th, u, y, skip, lv):
    """The lead-in level of a start: the BLA's, or the input quantile whose lead-in fits
    the record's first samples best (a nonlinear structure's steady state is not the
    BLA's: the level goes through the map).

    Only the start of the record depends on the level; it is scored on the first
    ``skip + 2 L`` samples (L the lead-in length) and kept inside the input's range, where
    the map is fitted (the BLA's level is weakly determined: the costs skip the transient).
    """
    if not getattr(st, "length", 0) or lv.size == 0:
        return lv
    m = min(u.size, skip + 2 * st.length + 50)
    levels = [lv] + [np.array([q]) for q in np.quantile(u, LEVEL_QUANTILES)]
    errs = [_free_run_rms(st, np.r_[th, c], u[:m], y[:m], skip) for c in levels]
    return levels[int(np.argmin(errs))]


def _screen_length(n_fit, skip):
    """Samples the candidates are screened on: the first `SCREEN_SAMPLES` of the fit part
    (at least 4 transients; all of a shorter fit part)."""
    return int(min(n_fit, max(SCREEN_SAMPLES, 4 * skip)))


def _screen(cands, u, y, n_fit, skip, ctx, lv, rows_out):
    """Shrink each start toward its base, refine it with the screening budget on the
    first `SCREEN_SAMPLES` of the fit part, score it on the hold-out."""
    n_s = _screen_length(n_fit, skip)
    for label, st, th, base in cands:
        lv = lv if getattr(st, "nu", 0) else np.zeros(0)    # no levels without a fitted lead
        lv_s = _start_level(st, th, u[:n_s], y[:n_s], skip, lv)
        lv_b = _start_level(st, base, u[:n_s], y[:n_s], skip, lv)
        th_s, e_s = _shrink_map(st, np.r_[th, lv_s], np.r_[base, lv_b], u[:n_s], y[:n_s],
                                skip)
        lab = dict(label, start_fit_rms=e_s)
        rows_out.append(_score((lab, st, th_s), u, y, n_fit, skip, ctx, _screen_nfev(ctx, n_s),
                               n_s))
        ctx["progress"](f"candidate {_label(rows_out[-1][0])}")


#: The nonlinear candidates' order search stops after this many orders in a row that do
#: not improve the best hold-out score by more than `MODEL_TOLERANCE`. Wiener-Hammerstein
#: goes one order further (`WH_ORDER_PATIENCE`, BLA orders): its BLA is G1 G2 seen through
#: the map, and a steep map hides the poles of one block (an order that splits them
#: wrongly does not pay; the next one, split right, does).
ORDER_PATIENCE = 1
WH_ORDER_PATIENCE = 2


def _screen_orders(cands, u, y, n_fit, skip, ctx, lv, rows_out, n_bla, n_fd, source=None):
    """`_screen` the candidates order by order, upwards: the BLA's and the frequency-domain
    order and the next of each always, higher orders while they pay (`ORDER_PATIENCE`;
    `WH_ORDER_PATIENCE` for the Wiener-Hammerstein candidates from `source`).

    Wiener-Hammerstein candidates go by the order of the BLA they split, and come from
    `source` = (orders, candidates of an order): built only for the orders screened.
    """
    if source is None:
        key = "order"
        orders = sorted({c[0][key] for c in cands})

        def source_of(n):
            return [c for c in cands if c[0][key] == n]
    else:
        orders, source_of = source
    always = {n_bla, n_bla + 1} | ({n_fd, n_fd + 1} if n_fd else set())
    patience = ORDER_PATIENCE if source is None else WH_ORDER_PATIENCE
    best, idle = np.inf, 0
    for n in orders:
        if n not in always and idle >= patience:
            break
        group = source_of(n)
        if not group:
            continue
        start = len(rows_out)
        _screen(group, u, y, n_fit, skip, ctx, lv, rows_out)
        score = min((r[0]["holdout_rms"] for r in rows_out[start:]), default=np.inf)
        if n < min(always):
            best = min(best, score)          # the orders below do not end the search
        elif score < (1 - MODEL_TOLERANCE) * best:
            best, idle = score, 0
        else:
            idle += 1
            best = min(best, score)


#: Input maps tried in the feedback structure (`map_fit.map_basis` specs).
INPUT_MAPS = ("pwl", "spline")


def _input_map_candidates(row, u, ctx):
    """Feedback candidates with an input map: the screened model of `row` with g the
    identity for every spec of `INPUT_MAPS` (the same output at the start)."""
    label, st, th = row
    if st is None or not np.isfinite(label["holdout_rms"]):
        return []
    inner = st.inner
    th_in, lv = st.split(th)
    lo, hi = float(np.min(u)), float(np.max(u))
    out = []
    for spec in INPUT_MAPS:
        gm = map_template(spec, 1, u, lo, hi, tail="linear")
        gm = gm.with_params(_identity_map(gm))
        new = FeedbackOE(inner.na, inner.nb, inner.nk, inner.nd, inner.fmap, gmap=gm)
        new.scale = inner.scale
        # B g(u) = B u - B(1) centre: e0 takes the constant back
        e0 = inner.part(th_in, "e0")[0] + np.sum(inner.part(th_in, "b")) * gm.centre
        th0 = np.concatenate([th_in[:inner.slices["gcoef"].start], gm.params, [e0]])
        wrap = st.rewrap(new)
        lab = {k: v for k, v in label.items() if k in ("order", "nk", "degree", "tail",
                                                        "start")}
        out.append((dict(lab, input_map=spec), wrap, th0, th0))
    return out


def _freed(st, th):
    """(wrapper, theta) with the knots of the maps free: screened with fixed knots (the
    fit is then linear in the maps' coefficients, with fewer local minima on short
    records), the best candidates are refined with their knots free (a corner moves to
    where it is)."""
    th = np.asarray(th, dtype=float)
    n = st.inner.ntheta
    inner, th_new = st.inner.with_free_knots(th[:n])
    if inner is st.inner:
        return st, th
    return st.rewrap(inner), np.r_[th_new, th[n:]]      # the fitted levels, if any


def _screen_nfev(ctx, n_s):
    """The screening budget: `SCREEN_NFEV` evaluations of `SCREEN_SAMPLES` samples' cost,
    so a short record is screened with more evaluations (up to ``select_nfev``)."""
    n = int(SCREEN_NFEV * SCREEN_SAMPLES / max(n_s, 1))
    return int(min(max(n, SCREEN_NFEV), ctx["select_nfev"]))


def _key(row):
    """What a candidate is, its start aside: (order, delay, map, split, input map)."""
    return tuple(str(row.get(k)) for k in ("order", "nk", "degree", "split", "input_map"))


def _ranked(rows):
    """Indices of the best row of each (order, delay, map, split, input map), best first
    (refused rows left out): candidates that differ only by their start."""
    best = {}
    for i, r in enumerate(rows):
        if r[1] is None or not np.isfinite(r[0]["holdout_rms"]):
            continue
        key = _key(r[0])
        if key not in best or r[0]["holdout_rms"] < rows[best[key]][0]["holdout_rms"]:
            best[key] = i
    return sorted(best.values(), key=lambda i: rows[i][0]["holdout_rms"])


#: The candidates of the best (order, delay, map, split, input map) (`_ranked`; every
#: start of each) whose map is tried with the other tails.
TAIL_KEPT = 4


def _retail(rows, u, y, n_fit, skip, ctx):
    """The best refined candidates with the tail of their map chosen again.

    The map stage chose each tail on reconstructed pairs (`map_fit.fit_map`'s amplitude
    hold-out); the refined model is better evidence. The tail acts only beyond the fit
    part's range, so the parameters stay as they are and each tail costs one simulation.
    The tails scoring within `MODEL_TOLERANCE` of the best on the hold-out (all of them,
    when the hold-out stays inside the range) are told apart by the amplitude hold-out of
    the refined map itself (`map_fit.tail_extrapolation`): how well its central part,
    continued by the tail, predicts its ends. That test does not tell the polynomial tail
    of a polynomial (or of a spline with no knot near its ends) from the others: a row
    with that tail keeps it. A changed row says ``tail_from``.
    """
    out = list(rows)
    keys = {_key(rows[i][0]) for i in _ranked(rows)[:TAIL_KEPT]}
    for i, (row, st, th) in enumerate(rows):
        if st is None or not np.isfinite(row["holdout_rms"]) or _key(row) not in keys:
            continue
        fm = _map_of(st, th)
        ext = tail_extrapolation(fm, nuisance=2 if getattr(st, "inner", st).name == "feedback"
                                 else 1)
        lab = {k: v for k, v in row.items() if k not in ("holdout_rms", "fit_rms", "refused")}
        scored = {fm.tail: rows[i]}
        for tail in (t for t in TAILS if t not in scored):
            alt = _with_tail(st, tail)
            if alt.stable(th):                              # (a feedback loop open at a tail)
                scored[tail] = _score((dict(lab, tail=tail), alt, th), u, y, n_fit, skip, ctx, 0)
        best = min(r[0]["holdout_rms"] for r in scored.values())
        if not np.isfinite(best):
            continue
        ok = [t for t, r in scored.items() if r[0]["holdout_rms"] <= (1 + MODEL_TOLERANCE) * best]
        tested = [t for t in ok if t in ext]
        if (fm.tail in ok and fm.tail not in ext) or not tested:
            tail = fm.tail if fm.tail in ok else min(ok, key=lambda t: scored[t][0]["holdout_rms"])
        else:
            tail = min(tested, key=lambda t: (ext[t], scored[t][0]["holdout_rms"]))
        if tail != fm.tail:
            new_row = scored[tail][0]
            new_row["tail_from"] = ("amplitude hold-out of the refined map"
                                    if fm.tail in ok else "hold-out")
            out[i] = scored[tail]
    return out


def _finish(rows, u, y, n_fit, skip, ctx):
    """Refine the best screened candidates further, the knots of their maps freed.

    Candidates that differ only by their start often screen to the same point: the best
    of each (order, delay, map) is kept; the `REFINE_KEPT` best of those, and the best of
    each map with knots (screened with the knots fixed: a corner between two knots
    screens worse than it refines), get the rest of ``select_nfev`` (at least
    ``select_nfev - SCREEN_NFEV`` when their knots are freed). A refined candidate
    replaces its screened row only when it scores better on the hold-out.
    """
    if not ctx["refine"]:
        return rows
    n_s = _screen_length(n_fit, skip)
    rest = ctx["select_nfev"] - _screen_nfev(ctx, n_s)
    ranked = _ranked(rows)
    keep = ranked[:REFINE_KEPT]
    for kind in ("spline", "pwl"):
        i = next((i for i in ranked if kind in (rows[i][0].get("degree"),
                                                rows[i][0].get("input_map"))), None)
        if i is not None and i not in keep:
            keep.append(i)
    out = list(rows)
    for i in keep:
        row, st, th = rows[i]
        lab = {k: v for k, v in row.items() if k not in ("holdout_rms", "fit_rms", "refused")}
        st2, th2 = _freed(st, th)
        nfev = rest if st2 is st else max(rest, ctx["select_nfev"] - SCREEN_NFEV)
        if nfev <= 0:
            continue
        new = _score((lab, st2, th2), u, y, n_fit, skip, ctx, nfev)
        if new[0]["holdout_rms"] <= row["holdout_rms"]:
            out[i] = new
        ctx["progress"](f"refined {_label(new[0])}")
    return out


def _choose(rows, structure=None):
    """The fewest parameters within MODEL_TOLERANCE of the best hold-out score.

    Rows are (row dict, structure, theta); refused rows (inf) only when nothing else is
    left. The linear candidate (the BLA) is one of the rows and never refused.
    """
    finite = [r for r in rows if np.isfinite(r[0]["holdout_rms"])] or rows
    best = min(r[0]["holdout_rms"] for r in finite)
    ok = [r for r in finite if r[0]["holdout_rms"] <= (1 + MODEL_TOLERANCE) * best]
    return min(ok, key=lambda r: (r[0]["ntheta"], r[0]["holdout_rms"]))


def _linear_in_structure(structure, s_bla, th_bla, fm):
    """(structure, theta) of `structure` holding the BLA (identity map; zero in feedback)."""
    (b, a), = s_bla.linear_coefficients(th_bla)
    c = th_bla[-1]
    n, nk = s_bla.block.na, s_bla.block.nk
    blk = LinearBlock(*linear_orders(n, nk))
    lin = blk.theta_of(b, a)
    if structure == "feedback":
        na, nb, _ = linear_orders(n, nk)
        st = FeedbackOE(na, nb, nk, max(n, 1), fm)
        th = np.concatenate([_poly(a[1:], na), _poly(b[nk:], nb), np.zeros(max(n, 1)),
                             _zero_map(fm), [c * np.sum(a)]])
    elif structure == "wiener-hammerstein":
        st = WienerHammersteinOE(blk, LinearBlock(0, 1, 0), fm)
        th = np.concatenate([lin, _identity_map(fm), [1.0], [c + fm.centre]])
    else:
        cls = HammersteinOE if structure == "hammerstein" else WienerOE
        st = cls(blk.na, blk.nb, blk.nk, fm)
        gain = np.sum(b) / np.sum(a) if structure == "hammerstein" else 1.0
        th = np.concatenate([lin, _identity_map(fm), [c + gain * fm.centre]])
    return st, th


def _identify_nonlinear(structure, u, y, dt, ctx):
    _prefetch_kernels()
    n_fit, progress = ctx["n_fit"], ctx["progress"]
    U = u[:, None]
    skip, lead = _skip(U, y, n_fit)
    ctx["lead"] = lead
    scale = float(np.std(y)) or 1.0
    u_scale = float(np.std(u)) or 1.0
    # (a)
    choice, s_bla, th_bla, lv_bla, bla_row = _bla(U, y, ctx, skip)
    w_bla = LeadIn(s_bla, lead, 1, u_scale)
    ctx["bla_sim"] = w_bla.simulate(np.r_[th_bla, lv_bla], U)
    e_bla = rms((ctx["bla_sim"] - y)[skip:])
    stages = [Stage("linear", e_bla, f"best linear approximation: output-error model of order "
                    f"{choice.order}, delay {choice.nk}, chosen on the hold-out",
                    {"order": choice.order, "nk": choice.nk, "skip": skip, "lead": lead,
                     "orders_tried": _public_rows(choice.table)})]
    # every nonlinear fit runs after the record's lead-in (a fitted level) or, for a record
    # that starts near rest, after a zero-input lead-in: from rest, which is not the zero
    # state of a structure whose map has a constant part (y = L f(u) + c)
    rest_lead = 0 if lead else lead_in_length(s_bla.linear_coefficients(th_bla),
                                              cap=min(LEAD_IN_MAX, y.size))

    def _wrap(st):
        if structure == "feedback":
            return DataStart(st, y)          # its state is the measured output history
        if lead:
            return LeadIn(st, lead, 1, u_scale)
        return LeadIn(st, rest_lead, 1, u_scale, levels=np.zeros(1))

    if structure != "wiener-hammerstein":
        ctx["fd_order"] = _fd_order(u[:n_fit], y[:n_fit], ctx, choice.nk, skip)
    # (b), (c)
    ctx["bla_table"] = choice.table
    rec, reason, mapfit, cands = _STARTS[structure](U, y, ctx, s_bla, th_bla, skip)
    progress("reconstruction and static map")
    lazy = cands if isinstance(cands, _WHStarts) else None

    def _prepare(cs):
        # each start is wrapped in the record's lead-in, moved toward its base by the map
        # shrink and screened with a short refinement; both starts stay candidates (the
        # one that fits better before the refinement is not always the one that refines
        # better)
        for _, st, _, _ in cs:
            st.scale = scale
        return [(label, _wrap(st), th, base) for label, st, th, base in cs]

    # the map stage's own choice of degree first, over the orders and delays; then the
    # other degrees at the best order and delay (estimation data: hold-out scores); the
    # best screened candidates are refined further
    rows, screened = [], []
    if lazy is None:
        cands = _prepare(cands)
        p_c = mapfit.best_degree if mapfit is not None else ctx["degrees"][0]
        first = [c for c in cands if c[0]["degree"] == p_c] or cands
        screened += first
        progress.grow(len(first) + len(ctx["degrees"]) + REFINE_KEPT + 1)
        _screen_orders(first, u, y, n_fit, skip, ctx, lv_bla, rows, choice.order,
                       ctx.get("fd_order"))
    else:
        # Wiener-Hammerstein: the starts of a BLA order are built when the screening
        # reaches it, the (split, map) pairs of smallest least-squares error first
        prepared = {}

        def _of_order(n):
            prepared[n] = _prepare(lazy.build(n))
            group = _wh_first(prepared[n])
            screened.extend(group)
            progress.grow(len(group) + len(ctx["degrees"]) + REFINE_KEPT + 1)
            return group

        _screen_orders([], u, y, n_fit, skip, ctx, lv_bla, rows, choice.order,
                       ctx.get("fd_order"), source=(lazy.orders, _of_order))
        cands = [c for n in sorted(prepared) for c in prepared[n]]
        rec, reason, mapfit = lazy.rec, lazy.reason, lazy.mapfit
    if structure != "wiener":
        if rec is not None:
            stages.append(Stage("reconstruction", rec.z_rms,
                                "intermediate signal reconstructed by InputReconstructor (the "
                                "retrospective-cost engine, G_f from the linear part); rms = "
                                "its residual", {"samples": rec.n, "target_rms": rec.target_rms,
                                                 "delay": rec.delay,
                                                 "split_scores": getattr(rec, "split_scores",
                                                                         None)}))
        else:
            stages.append(Stage("reconstruction", float("nan"),
                                f"refused: {reason}; the starts use the least-squares map "
                                "through the linear part instead", {"refused": reason}))
            warnings.warn(f"identify ({structure}): {reason}; started from the least-squares "
                          "map instead", IdentificationWarning, stacklevel=3)
    # the other maps at the best two (order, delay, split) of the first candidates
    keys, seen = ("order", "nk", "split"), []
    for r in sorted(rows, key=lambda r: r[0]["holdout_rms"]):
        k = tuple(r[0].get(q) for q in keys)
        if np.isfinite(r[0]["holdout_rms"]) and k not in seen:
            seen.append(k)
    seen = seen[:MORE_KEPT]
    done = {id(c) for c in screened}
    more = [c for c in cands if id(c) not in done
            and tuple(c[0].get(q) for q in keys) in seen]
    _screen(more, u, y, n_fit, skip, ctx, lv_bla, rows)
    if structure == "feedback" and ctx["refine"]:
        # a map of the input too (y driven by B g(u)), started from the best feedback
        # model with g the identity: an input-side saturation (a tank's overflow)
        _screen(_input_map_candidates(_choose(rows), u[:n_fit], ctx), u, y, n_fit, skip,
                ctx, lv_bla, rows)
    starts_table = [{k: r[0].get(k) for k in ("order", "nk", "degree", "tail", "start",
                                               "split", "start_fit_rms")} for r in rows]
    rows = _retail(_finish(rows, u, y, n_fit, skip, ctx), u, y, n_fit, skip, ctx)
    # stage (c): the start at the BLA's order and delay (all starts for Wiener-Hammerstein)
    c_rows = [r for r in rows if r[0]["order"] == choice.order and r[0]["nk"] == choice.nk]
    best_c = min(c_rows or rows, key=lambda r: r[0]["start_rms"])
    stages.append(Stage("static map", best_c[0]["start_rms"],
                        "start of the nonlinear model: the linear part with the map fitted to "
                        "the reconstructed pairs or by least squares through the linear part "
                        "(free-run error)",
                        {"degree": best_c[0]["degree"], "tail": best_c[0]["tail"],
                         "start": best_c[0]["start"],
                         "map_table": mapfit.table if mapfit is not None else [],
                         "pairs_rms": mapfit.rms if mapfit is not None else float("nan"),
                         "starts": starts_table}))
    # the linear model (the BLA) is a candidate too, scored on the same hold-out
    lin_row = {"order": choice.order, "nk": choice.nk, "degree": None, "tail": None,
               "start": "linear", "ntheta": s_bla.ntheta, "start_rms": e_bla,
               "holdout_rms": bla_row["holdout_rms"], "fit_rms": bla_row["fit_rms"]}
    rows.append((lin_row, None, None))
    row, st, th = _choose(rows)
    table = [r[0] for r in rows]
    nonlinear = [r for r in rows if r[1] is not None]
    best_nl = min(nonlinear, key=lambda r: r[0]["holdout_rms"])[0] if nonlinear else None
    lo0, hi0 = _arg_range(structure, u, y, ctx, s_bla, th_bla, skip)
    p0 = _poly_degree(ctx)
    lead0 = 2 if structure == "feedback" else 1
    fm0 = PolynomialMap(np.zeros(p0 - lead0 + 1), range(lead0, p0 + 1), lo0, hi0, tail="poly")
    holdout = {"chosen": row, "candidates": table, "n_fit": n_fit, "skip": skip, "lead": lead,
               "linear_holdout_rms": bla_row["holdout_rms"]}
    if st is None:
        # the linear start won (or every nonlinear candidate was refused / within the
        # parsimony slack of it): the BLA, refitted on the whole record, in the structure
        res = refine_oe(w_bla, np.r_[th_bla, lv_bla], U, y, skip=skip,
                        max_nfev=ctx["max_nfev"])
        st_l, th_l = _linear_in_structure(structure, s_bla, res.theta[:s_bla.ntheta], fm0)
        st_l.scale = scale
        nl = (f"the best {structure} candidate scored {best_nl['holdout_rms']:.4g} on the "
              f"hold-out" if best_nl is not None and np.isfinite(best_nl["holdout_rms"])
              else f"every {structure} candidate was refused")
        msg = (f"identify ({structure}): {nl}, the linear model "
               f"{bla_row['holdout_rms']:.4g} (fewer parameters win within "
               f"{100 * MODEL_TOLERANCE:g} % of the best score); the linear model is returned "
               "in the structure (identity map)")
        warnings.warn(msg, IdentificationWarning, stacklevel=3)
        stages.append(Stage("linear kept", res.rms, msg, {"holdout_rms": bla_row["holdout_rms"],
                                                          "best_nonlinear": best_nl,
                                                          "candidates": table}))
        progress("final fit")
        summary = (f"order {choice.order} (delay {choice.nk}), linear model kept "
                   f"(no {structure} candidate beat it on the hold-out)")
        return IdentifiedModel(structure, [(st_l, th_l)], dt, stages, summary,
                               holdout=holdout,
                               init_info=[_init_info(y, lead, bla_row["holdout_rms"],
                                                     rest_lead)])
    if ctx["refine"]:
        res = refine_oe(st, th, u, y, skip=skip, max_nfev=ctx["max_nfev"])
        note = ("joint output-error refinement of all parameters (Levenberg-Marquardt, exact "
                "sensitivity Jacobian) on the whole record")
        fault = (RUNAWAY_REASON if _runaway_atom(st, res.theta) else
                 "unstable" if not st.stable(res.theta) else None)
        if fault is None:
            th = res.theta
        else:
            # the candidate as chosen (refined on the fit part) is kept
            note += f"; not kept ({fault}): the chosen candidate's fit-part parameters are used"
            warnings.warn(f"identify ({structure}): the final refinement was not kept ({fault})",
                          IdentificationWarning, stacklevel=3)
        stages.append(Stage("refinement", res.rms if fault is None else row["fit_rms"], note,
                            {"nfev": res.nfev, "holdout_rms": row["holdout_rms"],
                             "linear_holdout_rms": bla_row["holdout_rms"],
                             "candidates": table, "kept": fault is None}))
    else:
        stages[-1].details["candidates"] = table
    progress("final fit")
    summary = (f"order {row['order']} (delay {row['nk']}), map {map_name(row['degree'])} "
               f"({row['tail']} tail)")
    if row.get("input_map"):
        summary += f", input map {map_name(row['input_map'])}"
    inner, th_inner = st.inner, st.split(th)[0]
    return IdentifiedModel(structure, [(inner, th_inner)], dt, stages, summary,
                           holdout=holdout, init_info=[_init_info(y, lead, row["holdout_rms"],
                                                                  rest_lead,
                                                                  isinstance(st, DataStart))])


def _arg_range(structure, u, y, ctx, s_bla, th_bla, skip):
    """Range of the map's argument on the fit part for the linear-holding model."""
    n_fit = ctx["n_fit"]
    if structure == "hammerstein":
        x = u[:n_fit]
    elif structure == "feedback":
        x = y[skip:n_fit]
    else:
        (b, a), = s_bla.linear_coefficients(th_bla)
        x = sps.lfilter(b, a, u[:n_fit])[skip:]
    lo, hi = float(np.min(x)), float(np.max(x))
    return (lo, hi) if hi > lo else (lo - 1.0, lo + 1.0)
