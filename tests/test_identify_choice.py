"""identify's model choice: parsimony, hold-out scoring, the linear candidate, refusals.

Each test here is written to fail on one specific bug of the choice (checked by
breaking the code on purpose): the parsimony rule ignored, candidates scored on the
fit part, the Hammerstein start's map constant not passed through the block gain, the
`holdout` bound dropped, the linear model beaten silently, a candidate's failure
escaping as an error of a downstream class.
"""

import warnings

import numpy as np
import pytest
import scipy.signal as sps

import retrocost as rc
from retrocost.methods.identification.measured import identify as idm
from retrocost.methods.identification.measured.block_structures import FeedbackOE, HammersteinOE
from retrocost.methods.identification.measured.poly_map import PolynomialMap
from retrocost.methods.identification.measured.refine import rms

B, A = [0.0, 0.3, 0.2], [1.0, -1.2, 0.5]


def _input(rng, n):
    return sps.lfilter(*sps.butter(4, 0.3), rng.standard_normal(n))


def _row(ntheta, holdout):
    return ({"ntheta": ntheta, "holdout_rms": holdout}, None, None)


def test_choose_takes_the_fewest_parameters_within_the_slack():
    # 10 parameters at 1.01 (within 2 % of the best 1.0) beat 14 parameters at 1.0;
    # 8 parameters at 1.05 are outside the slack
    rows = [_row(14, 1.0), _row(10, 1.01), _row(8, 1.05), _row(12, 1.005)]
    assert idm._choose(rows)[0] == {"ntheta": 10, "holdout_rms": 1.01}
    # refused candidates (inf) are never chosen while another is left
    rows = [_row(3, np.inf), _row(10, 2.0)]
    assert idm._choose(rows)[0]["ntheta"] == 10


def test_identify_applies_the_parsimony_rule_to_its_own_table():
    rng = np.random.default_rng(0)
    u = _input(rng, 2500)
    y = sps.lfilter(B, A, u + 0.3 * u ** 3)
    y = y + 0.03 * np.std(y) * rng.standard_normal(y.size)
    m = rc.identify(u, y, "hammerstein", degree=3, progress=False, select_nfev=10,
                    max_nfev=10)
    rows = m.holdout["candidates"]
    best = min(r["holdout_rms"] for r in rows)
    ok = [r for r in rows if r["holdout_rms"] <= (1 + idm.MODEL_TOLERANCE) * best]
    expected = min(ok, key=lambda r: (r["ntheta"], r["holdout_rms"]))
    assert m.holdout["chosen"] is expected or m.holdout["chosen"] == expected
    # the record is one where the rule matters: a larger candidate scores best
    argmin = min(rows, key=lambda r: r["holdout_rms"])
    assert argmin["ntheta"] > expected["ntheta"], rows


def test_candidates_are_scored_on_the_holdout_part():
    rng = np.random.default_rng(2)
    n, n_fit = 1200, 900
    u = _input(rng, n)
    y = sps.lfilter(B, A, u + 0.3 * u ** 3)
    # noise only on the held-out end: its score must show it, the fit part's cannot
    y[n_fit:] += 0.5 * np.std(y) * rng.standard_normal(n - n_fit)
    fm = PolynomialMap([1.0, 0.0, 0.0], [1, 2, 3], u.min(), u.max())
    st = HammersteinOE(2, 2, 1, fm)
    st.scale = float(np.std(y))
    th = np.concatenate([[-1.2, 0.5, 0.3, 0.2], [0.5 * (u.max() - u.min()), 0, 0], [0.0]])
    ctx = {"refine": False, "select_nfev": 5}
    row, st2, th2 = idm._score(({"order": 2}, st, th), u, y, n_fit, 10, ctx)
    yh = st2.simulate(th2, u)
    np.testing.assert_allclose(row["holdout_rms"], rms(yh[n_fit:] - y[n_fit:]), rtol=1e-12)
    np.testing.assert_allclose(row["fit_rms"], rms(yh[10:n_fit] - y[10:n_fit]), rtol=1e-12)
    assert row["holdout_rms"] > 2 * row["fit_rms"]


def test_hammerstein_start_passes_the_map_constant_through_the_gain():
    # y = L (2 + u + 0.3 u^3) with L(1) = 5: the map's constant reaches the output as 10
    rng = np.random.default_rng(5)
    u = 1.0 + _input(rng, 3000)
    b, a = [0.0, 0.5], [1.0, -0.9]
    y = sps.lfilter(b, a, 2.0 + u + 0.3 * (u - 1.0) ** 3)
    m = rc.identify(u, y, "hammerstein", degree=3, order=1, nk=1, refine=False,
                    progress=False)
    names = [s.name for s in m.stages]
    assert names == ["linear", "reconstruction", "static map"]
    lin, start = m.stages[0].rms, m.stages[-1].rms
    # (a wrong offset, 4 times the map's constant, is tamed by the shrink to the BLA)
    assert start < 0.25 * lin, (start, lin)


@pytest.mark.parametrize("holdout", [0.04, 0.51, 0.9])
def test_holdout_bound_is_enforced(holdout):
    rng = np.random.default_rng(0)
    u = rng.standard_normal(400)
    y = sps.lfilter(B, A, u)
    with pytest.raises(ValueError, match="holdout"):
        rc.identify(u, y, "linear", holdout=holdout, order=2, progress=False)


@pytest.mark.parametrize("holdout", [0.05, 0.5])
def test_holdout_bounds_themselves_are_allowed(holdout):
    rng = np.random.default_rng(0)
    u = rng.standard_normal(400)
    y = sps.lfilter(B, A, u)
    m = rc.identify(u, y, "linear", holdout=holdout, order=2, progress=False)
    assert m.holdout["n_fit"] == int(round((1 - holdout) * 400))


def test_a_structure_that_loses_to_linear_says_so():
    """A linear record: no Hammerstein candidate beats the BLA by the parsimony slack, so
    the BLA is returned in the structure, with a warning and a stage that says so."""
    rng = np.random.default_rng(3)
    u = _input(rng, 2000)
    y0 = sps.lfilter(B, A, u)
    y = y0 + 0.05 * np.std(y0) * rng.standard_normal(u.size)
    with pytest.warns(idm.IdentificationWarning, match="linear model is returned"):
        m = rc.identify(u, y, "hammerstein", degree=3, progress=False, select_nfev=10)
    assert m.stages[-1].name == "linear kept"
    assert m.holdout["chosen"]["start"] == "linear"
    lin = rc.identify(u, y, "linear", progress=False)
    ut = _input(np.random.default_rng(9), 1000)
    # the same linear model (refitted on the same record): equal simulations once the
    # response to the offset's start (the identity map is u - centre) has died out
    np.testing.assert_allclose(m.simulate(ut)[60:], lin.simulate(ut)[60:], rtol=1e-6,
                               atol=1e-5 * np.std(y0))
    assert callable(m.static_map)


@pytest.mark.parametrize("structure", ["hammerstein", "wiener", "wiener-hammerstein",
                                       "feedback"])
def test_never_worse_than_linear_on_the_holdout_without_a_warning(structure):
    rng = np.random.default_rng(4)
    u = _input(rng, 1500)
    y = sps.lfilter(B, A, np.tanh(u)) + 0.01 * rng.standard_normal(u.size)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = rc.identify(u, y, structure, degree=3, progress=False, select_nfev=10,
                        max_nfev=10)
    said = any(issubclass(w.category, idm.IdentificationWarning) for w in caught)
    chosen = m.holdout["chosen"]["holdout_rms"]
    assert chosen <= m.holdout["linear_holdout_rms"] or said
    assert any(r["start"] == "linear" for r in m.holdout["candidates"])


def test_a_diverging_reconstruction_is_a_refused_stage(monkeypatch):
    """The reconstruction returns garbage: the stage is refused with its reason, the
    starts come from least squares, and identify still returns a model."""
    real = idm.reconstruct_hidden

    def broken(*args, **kwargs):
        rec = real(*args, **kwargs)
        rec.vhat[229:] = np.nan
        return rec

    monkeypatch.setattr(idm, "reconstruct_hidden", broken)
    rng = np.random.default_rng(6)
    u = _input(rng, 1500)
    y = sps.lfilter(B, A, u + 0.3 * u ** 3)
    with pytest.warns(idm.IdentificationWarning, match="diverged at sample 229"):
        m = rc.identify(u, y, "hammerstein", degree=3, progress=False, select_nfev=10)
    rec = next(s for s in m.stages if s.name == "reconstruction")
    assert "diverged at sample 229" in rec.details["refused"]
    assert all(r["start"] in ("least-squares", "linear") for r in m.holdout["candidates"])
    assert m.stages[-1].rms < 0.2 * m.stages[0].rms


def test_a_failing_candidate_is_refused_not_raised():
    class Broken(HammersteinOE):
        def simulate(self, theta, U, state=None, sens=False):
            raise ValueError("PolynomialMap: `coef` must be finite")

    rng = np.random.default_rng(1)
    u = _input(rng, 300)
    y = sps.lfilter(B, A, u)
    fm = PolynomialMap([1.0], [1], u.min(), u.max())
    st = Broken(2, 2, 1, fm)
    row, _, _ = idm._score(({"order": 2}, st, np.zeros(st.ntheta)), u, y, 240, 5,
                           {"refine": True, "select_nfev": 5})
    assert row["holdout_rms"] == np.inf and "coef" in row["refused"]


@pytest.mark.parametrize("c3", [-0.1, 0.1])
def test_a_candidate_unstable_beyond_the_data_range_is_refused(c3):
    # A alone unstable (root 1.05) and a constant-tailed map: the loop is open beyond
    # the map's range. With c3 = -0.1 the tangent tail closes it (the loop linearised at
    # the map's end slopes is stable): the candidate is kept with that tail. With c3 = 0.1
    # no tail does, and the candidate is refused with the reason whatever it scores.
    from retrocost.methods.identification.measured.poly_map import TAILS

    rng = np.random.default_rng(2)
    u = _input(rng, 300)
    y = sps.lfilter(B, A, u)
    fm = PolynomialMap([0.0, c3], [2, 3], y.min(), y.max(), tail="constant")
    st = FeedbackOE(1, 1, 1, 1, fm)
    th = np.r_[-1.05, 0.1, 1.0, 0.0, c3, 0.0]
    assert not st.stable(th)
    stable = [t for t in TAILS if st.with_tail(t).stable(th)]
    assert stable == (["linear"] if c3 < 0 else [])
    row, st2, _ = idm._score(({"order": 1, "tail": "constant"}, st, th), u, y, 240, 5,
                             {"refine": False, "select_nfev": 0})
    if stable:
        assert np.isfinite(row["holdout_rms"]) and "refused" not in row
        assert row["tail"] == "linear" == st2.fmap.tail and row["tail_from"] == "stability"
    else:
        assert row["holdout_rms"] == np.inf and "unstable" in row["refused"]


def test_wiener_hammerstein_splits_the_blas_of_every_delay():
    # the BLA's own delay is chosen on its output error; the splits of both delays are
    # starts (a zero near z = -1 costs the BLA nothing but matters behind the map)
    from retrocost.methods.identification.measured.bla import fit_linear_oe

    rng = np.random.default_rng(4)
    u = _input(rng, 3000)
    x = sps.lfilter([0.3, 0.3], [1.0, -0.5], u)
    y = sps.lfilter([1.0, 0.4], [1.0, -0.6], x + 0.3 * x ** 3)
    s_bla, th_bla, _ = fit_linear_oe(u[:, None], y, 2, 2, 1)
    for delays, expect in (([0, 1], {0, 1}), ([1], {1})):
        ctx = {"delays": delays, "orders": [2, 3], "order": None, "select_nfev": 5,
               "bla_table": []}
        blas = idm._wh_blas(u, y, ctx, s_bla, th_bla, 10)
        seen = {int(np.flatnonzero(np.abs(b) > 1e-12)[0]) for v in blas.values()
                for b, _ in v}
        assert seen == expect, (delays, seen)


def _exp_hammerstein(rng, holdout_gain, spec="exp", tail="linear"):
    """A diode-like Hammerstein record (a cubic one with ``spec=3``) whose hold-out is
    `holdout_gain` times louder, and the exact model of it with `tail` on the fit part's
    input range."""
    from retrocost.methods.identification.measured.initial_state import LeadIn
    from retrocost.methods.identification.measured.map_fit import map_template

    n, n_fit, vt = 3000, 2000, 0.5
    u = _input(rng, n)
    u /= np.std(u)
    u[n_fit:] *= holdout_gain
    f = (lambda x: vt * (np.exp(x / vt) - 1.0)) if spec == "exp" else (lambda x: x + 0.3 * x ** 3)
    y = sps.lfilter(B, A, f(u))
    lo, hi = float(u[:n_fit].min()), float(u[:n_fit].max())
    fm = map_template(spec, 1, u[:n_fit], lo, hi, tail=tail, atom_x=(1.0 / vt,))
    X = np.column_stack([fm.basis(u[:n_fit]), np.ones(n_fit)])
    coef = np.linalg.lstsq(X, f(u[:n_fit]), rcond=None)[0]
    st = HammersteinOE(2, 2, 1, fm)
    gain = sum(B) / sum(A)
    th = np.concatenate([st.block.theta_of(B, A), coef[:-1], fm.atom_params, [gain * coef[-1]]])
    wrapped = LeadIn(st, 0, 1, 1.0, levels=np.zeros(1))
    label = {"order": 2, "nk": 1, "degree": spec, "tail": tail, "start": "least-squares"}
    ctx = {"refine": True}
    return u, y, n_fit, idm._score((label, wrapped, th), u, y, n_fit, 0, ctx, 0), ctx


def test_the_tail_is_chosen_on_the_holdout_after_refinement():
    # the map stage chose a linear tail; the hold-out leaves the fit part's range, where the
    # exponential's own continuation is exact and the tangent is not
    u, y, n_fit, row, ctx = _exp_hammerstein(np.random.default_rng(4), 1.3)
    assert u[n_fit:].max() > u[:n_fit].max()
    assert row[0]["holdout_rms"] > 1e-3 * np.std(y)
    (new, st, _), = idm._retail([row], u, y, n_fit, 0, ctx)
    assert new["tail"] == "poly" and new["tail_from"] == "hold-out"
    assert st.inner.fmap.tail == "poly"
    assert new["holdout_rms"] < 1e-9 * np.std(y)


def test_the_refined_map_decides_the_tail_when_the_holdout_cannot_tell():
    # a hold-out inside the fit part's range scores every tail the same; the exponential's
    # central part then predicts its ends with its own continuation, not with the tangent
    u, y, n_fit, row, ctx = _exp_hammerstein(np.random.default_rng(4), 0.5)
    assert u[n_fit:].max() < u[:n_fit].max() and u[n_fit:].min() > u[:n_fit].min()
    (new, st, _), = idm._retail([row], u, y, n_fit, 0, ctx)
    assert new["holdout_rms"] == row[0]["holdout_rms"]
    assert new["tail"] == "poly" and new["tail_from"].startswith("amplitude")
    # a tail the hold-out refuses is not taken back by the refined map's test
    u, y, n_fit, row, ctx = _exp_hammerstein(np.random.default_rng(4), 1.3)
    wrong = idm._score((dict(row[0], tail="constant"),
                        row[1].rewrap(row[1].inner.with_tail("constant")), row[2]),
                       u, y, n_fit, 0, ctx, 0)
    (new, _, _), = idm._retail([wrong], u, y, n_fit, 0, ctx)
    assert new["tail"] == "poly" and new["tail_from"] == "hold-out"


def test_a_polynomial_tail_the_refined_map_cannot_test_is_kept():
    # a cubic reproduces itself by its own continuation: with the hold-out inside the range
    # nothing tells its polynomial tail from the others, and the row keeps it; a linear tail
    # on the same map is told from the end value (the cubic keeps rising) and kept too
    for tail in ("poly", "linear"):
        u, y, n_fit, row, ctx = _exp_hammerstein(np.random.default_rng(4), 0.5, 3, tail)
        assert row[0]["holdout_rms"] < 1e-9 * np.std(y)
        (new, _, _), = idm._retail([row], u, y, n_fit, 0, ctx)
        assert new is row[0]
    u, y, n_fit, row, ctx = _exp_hammerstein(np.random.default_rng(4), 0.5, 3, "constant")
    (new, _, _), = idm._retail([row], u, y, n_fit, 0, ctx)
    assert new["tail"] == "linear" and new["tail_from"].startswith("amplitude")


def test_the_wiener_hammerstein_order_search_goes_one_order_further(monkeypatch):
    # hold-out scores by order: the BLA's order (1) and the next (2) score the same, the
    # third pays. The other structures stop after one order that does not pay; the
    # Wiener-Hammerstein splits (candidates built per BLA order by `source`) go one further
    # (a steep map hides one block's poles)
    scores = {1: 10.0, 2: 10.0, 3: 1.0, 4: 1.0, 5: 1.0, 6: 0.5}

    def fake_screen(group, u, y, n_fit, skip, ctx, lv, rows_out):
        rows_out.extend(({"order": c[0]["order"], "holdout_rms": scores[c[0]["order"]]},
                         None, None) for c in group)

    monkeypatch.setattr(idm, "_screen", fake_screen)
    cands = [({"order": n}, None, None, None) for n in scores]
    rows = []
    idm._screen_orders(cands, None, None, 0, 0, {}, None, rows, 1, None)
    assert [r[0]["order"] for r in rows] == [1, 2]
    rows = []
    source = (sorted(scores), lambda n: [({"order": n}, None, None, None)])
    idm._screen_orders([], None, None, 0, 0, {}, None, rows, 1, None, source=source)
    assert [r[0]["order"] for r in rows] == [1, 2, 3, 4, 5]


def test_an_exponential_whose_rate_ran_away_is_refused():
    # the refinement can run an exponential atom's rate to a spike at the end of its range
    # (a tanks twin: 5e49); in range it fits, its tangent tail is astronomic
    u, y, n_fit, row, ctx = _exp_hammerstein(np.random.default_rng(4), 1.0)
    assert np.isfinite(row[0]["holdout_rms"])
    _, st, th = row
    inner = st.inner
    sl = inner.slices["coef"]
    th2 = th.copy()
    th2[sl.stop - 1] = 1.5 * idm.EXP_RATE_MAX          # the atom's (scaled) rate
    assert inner.static_map(th2[:inner.ntheta]).atom_params[0] > idm.EXP_RATE_MAX
    new, _, _ = idm._score((dict(row[0]), st, th2), u, y, n_fit, 0, ctx, 0)
    assert new["holdout_rms"] == np.inf and "ran away" in new["refused"]


def test_a_final_refinement_that_breaks_the_model_is_not_kept(monkeypatch):
    # the last refinement (whole record) returns an unstable A: the chosen candidate's
    # parameters are kept, with a warning and a stage that says so
    from retrocost.methods.identification.measured.refine import RefineResult

    rng = np.random.default_rng(0)
    u = _input(rng, 1500)
    y = sps.lfilter(B, A, u + 0.3 * u ** 3)
    real = idm.refine_oe

    def broken_last(st, th, uu, yy, **kw):
        res = real(st, th, uu, yy, **kw)
        if len(yy) == len(y) and getattr(st, "inner", st).name == "hammerstein":
            bad = res.theta.copy()
            bad[0] = -2.5                                # A = 1 - 2.5 q^-1 + ...
            res = RefineResult(bad, res.rms, res.rms0, res.nfev, res.njev, res.message)
        return res

    monkeypatch.setattr(idm, "refine_oe", broken_last)
    with pytest.warns(idm.IdentificationWarning, match="final refinement was not kept"):
        m = rc.identify(u, y, "hammerstein", degree=3, progress=False, select_nfev=10,
                        max_nfev=10)
    st = [s for s in m.stages if s.name == "refinement"][0]
    assert st.details["kept"] is False and "unstable" in st.description
    assert all(np.all(np.abs(tf.poles()) < 1.0) for tf in m.linear_blocks)
    assert np.all(np.isfinite(m.simulate(u)))
