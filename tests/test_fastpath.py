"""The whole-run kernel equals the streaming loop: results and the state left behind.

`simulate(..., fast=None)` and `CorrectedModel.run(...)` hand eligible runs to
`core._kernels.closed_loop_run`; `fast=False` forces the streaming loop (one
`step()` per sample). The kernel does the same arithmetic in the same order,
so the two agree to rounding; 1e-12 (relative to the signal size) is the
contract, far below any physical meaning and far above what differs in
practice (the runs here agree bit for bit on this machine).
"""


import copy

import control as ct
import numpy as np
import pytest

import retrocost as rc
from retrocost import systems
from retrocost.core import DenseRegressor, Regressor
from retrocost.core._fastpath import engine_kernel_ready
from retrocost.errors import DivergenceWarning

TOL = 1e-12


def assert_same(a, b, what=""):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
    np.testing.assert_allclose(a, b, rtol=TOL, atol=TOL * scale, err_msg=what)


def assert_same_state(s1, s2, path=""):
    assert s1.keys() == s2.keys()
    for k in s1:
        if isinstance(s1[k], dict):
            assert_same_state(s1[k], s2[k], path + k + ".")
        else:
            assert_same(s1[k], s2[k], path + k)


def _compare_simulate(G, make, r, **kw):
    c1, c2 = make(), make()
    assert engine_kernel_ready(c2)
    slow = rc.simulate(G, c1, r, fast=False, **kw)
    fast = rc.simulate(G, c2, r, **kw)
    for f in ("y", "z", "u", "u_applied", "x", "theta"):
        assert_same(getattr(fast, f), getattr(slow, f), f)
    assert_same_state(c2.get_state(), c1.get_state())
    # the plant arithmetic (NumPy products vs the kernel's loops) differs in the last
    # bits, so lam_k (a ratio of traces) agrees to rounding, not always bit for bit
    assert c1.k == c2.k == len(r)
    assert abs(c1.lam_k - c2.lam_k) <= TOL
    return c1, c2


SIM_CASES = {
    "siso-nc4-integrator": (systems.mp_siso, lambda G: rc.RCAC(
        4, rc.markov_parameters(G, 2), integrator=True), 1),
    "siso-nmp-Ru-lam": (systems.nmp_siso, lambda G: rc.RCAC(
        3, [1.0, -1.2], Rtheta=10.0, Ru=0.1, lam=0.995), 1),
    "mimo-Ru-lam": (systems.mimo_2x2, lambda G: rc.RCAC(
        2, rc.markov_parameters(G, 2), integrator=True, Ru=0.05, lam=0.99), 2),
    "mimo-matrix-weights-k0": (systems.mimo_2x2, lambda G: rc.RCAC(
        2, rc.markov_parameters(G, 1), k0=0, Rz=np.diag([1.0, 2.0]),
        Ru=np.array([[0.1, 0.02], [0.02, 0.05]]), Rtheta=2.0, hold=7), 2),
    "siso-bounded-forgetting": (systems.mp_siso, lambda G: rc.RCAC(
        2, rc.markov_parameters(G, 2), integrator=True, lam=0.9, forgetting="bounded",
        trace_max=20.0), 1),
    "engine-nc0-integrator": (systems.mp_siso_rd1, lambda G: rc.AdaptiveSubsystem(
        DenseRegressor(0, 1, 1, 1, integrator=True), [1.0], Rtheta=5.0), 1),
}


@pytest.mark.parametrize("case", list(SIM_CASES))
@pytest.mark.parametrize("extras", ["plain", "limits-w-v-x0"])
def test_simulate_kernel_equals_streaming(rng, case, extras):
    plant, make_ctl, p = SIM_CASES[case]
    G = plant()
    n = 400
    r = np.repeat(rng.standard_normal((4, p)), n // 4, axis=0)
    kw = {}
    if extras != "plain":
        kw = dict(u_limits=(-0.8, 0.8), w=0.1 * rng.standard_normal((n, 1)),
                  Bw=0.5 * np.ones((G.nstates, 1)), v=0.01 * rng.standard_normal((n, p)),
                  x0=rng.standard_normal(G.nstates))
    _compare_simulate(G, lambda: make_ctl(G), r, **kw)


def test_simulate_kernel_continues_a_run(rng):
    """reset=False continues from the state a previous run (either path) left."""
    G = systems.mimo_2x2()
    r = rng.standard_normal((300, 2))
    make = lambda: rc.RCAC(2, rc.markov_parameters(G, 1), Ru=0.1, lam=0.99)  # noqa: E731
    c1, c2 = make(), make()
    for c in (c1, c2):
        for _ in range(17):
            c.step(rng.standard_normal(2) * 0 + 0.1)
    a = rc.simulate(G, c1, r, reset=False, fast=False, u_limits=(-1, 1))
    b = rc.simulate(G, c2, r, reset=False, u_limits=(-1, 1))
    assert_same(b.u, a.u)
    assert_same_state(c2.get_state(), c1.get_state())
    assert c1.k == c2.k == 317


def test_fast_flag():
    G = systems.mp_siso_rd1()
    with pytest.raises(ValueError, match="`fast`"):
        rc.simulate(G, rc.TwoStepRCAC(2, 1.0), np.ones(10), fast=True)
    with pytest.raises(ValueError, match="`fast`"):
        rc.simulate(G, rc.RCAC(2, [1.0]), np.ones(10), fast="yes")
    res = rc.simulate(G, rc.TwoStepRCAC(2, 1.0), np.ones(10))  # streaming, no error
    assert res.z.shape == (10, 1)


class _Wrapped(Regressor):
    """A non-dense regressor class (a wrapper): the engine takes its generic path."""

    def __init__(self, inner):
        self.inner = inner
        self.lu, self.ly, self.lz, self.lphi, self.S = (inner.lu, inner.ly, inner.lz,
                                                        inner.lphi, inner.S)

    def reset(self):
        self.inner.reset()

    def advance(self, u_prev, y, z):
        return self.inner.advance(u_prev, y, z)

    def get_state(self):
        return self.inner.get_state()

    def set_state(self, state):
        self.inner.set_state(state)


def test_fused_dense_step_equals_the_generic_engine_path(rng):
    """The fused dense kernel (streaming step) equals regressor.advance + engine_update."""
    Nf = rng.standard_normal((2, 2, 2))
    kw = dict(Ru=0.1, lam=0.97, forgetting="bounded", trace_max=30.0)
    fused = rc.AdaptiveSubsystem(DenseRegressor(2, 2, 2, 2, 1, True), Nf, **kw)
    generic = rc.AdaptiveSubsystem(_Wrapped(DenseRegressor(2, 2, 2, 2, 1, True)), Nf, **kw)
    assert fused._compiled and not generic._compiled
    assert not engine_kernel_ready(generic)
    for _ in range(60):
        z = rng.standard_normal(2)
        ua = rng.standard_normal(2)
        assert_same(fused.step(z, u_applied=ua), generic.step(z, u_applied=ua))
        assert fused.lam_k == generic.lam_k
    assert_same(fused.theta, generic.theta)
    assert_same(fused.P, generic.P)


def test_a_diverging_loop_reports_the_same_sample_on_both_paths():
    """An unstable loop: both paths stop at the same sample, warn, and agree up to it."""
    G = ct.ss([[1.5]], [[1.0]], [[1.0]], 0, dt=True)
    res = []
    for fast in (False, None):
        ctl = rc.RCAC(1, [-1.0], Rtheta=1e6)       # wrong sign: the loop diverges
        with pytest.warns(DivergenceWarning, match="diverged at sample"):
            res.append(rc.simulate(G, ctl, np.ones(5000), fast=fast))
    k = res[0].diverged_at
    assert k is not None and k == res[1].diverged_at and 0 < k < 5000
    for r in res:
        assert np.all(np.isnan(r.u[k:])) and np.all(np.isnan(r.x[k:]))
        assert np.all(np.isfinite(r.u[:k])) and np.abs(r.x[:k]).max() <= 1e12 * 2
    assert_same(res[1].u[:k], res[0].u[:k])


# -- CorrectedModel.run ------------------------------------------------------
def _record(rng, G, n):
    k = np.arange(n)
    u = np.sin(0.5 * k) + 0.5 * np.sin(1.3 * k)
    return ct.forced_response(G, T=k, U=u).outputs + 0.01 * rng.standard_normal(n)


@pytest.mark.parametrize("limits", [None, (-0.7, 0.7)])
def test_corrected_model_kernel_equals_streaming(rng, limits):
    G = systems.mp_siso_rd1()
    y = _record(rng, G, 600)

    def make():
        return rc.CorrectedModel(G, rc.RCAC(5, rc.markov_parameters(G, 1), Rtheta=1e-2,
                                            lam=0.999), v_limits=limits)
    a, b = make(), make()
    assert b.kernel_ready()
    ra, rb = a.run(y, fast=False), b.run(y)
    for f in ("y", "yhat", "z", "v", "xhat", "theta"):
        assert_same(getattr(rb, f), getattr(ra, f), f)
    assert_same_state(b.get_state(), a.get_state())
    # continue without reset, then streaming steps: still together
    ra, rb = a.run(y[:100], reset=False, fast=False), b.run(y[:100], reset=False)
    assert_same(rb.v, ra.v)
    assert_same(a.step(y[0]), b.step(y[0]))
    assert a.k == b.k == 701


def test_corrected_model_kernel_with_known_inputs_and_feedthrough(rng):
    """A model with a known input w entering the state and (Dw) the output."""
    G = systems.mp_siso_rd1()
    Gw = ct.ss(G.A, np.hstack([G.B, [[0.3], [0.1]]]), G.C, [[0.0, 0.5]], dt=True)
    mc = rc.core.LinearModelCopy(Gw, v_inputs=[0])
    n = 500
    w = np.cos(0.2 * np.arange(n))[:, None]
    y = _record(rng, G, n)
    a, b = (rc.CorrectedModel(mc, rc.RCAC(4, mc.markov_parameters(1))) for _ in range(2))
    ra, rb = a.run(y, w, fast=False), b.run(y, w)
    for f in ("yhat", "z", "v", "xhat", "theta"):
        assert_same(getattr(rb, f), getattr(ra, f), f)
    assert_same_state(b.get_state(), a.get_state())


def test_corrected_model_subclass_with_its_own_step_uses_the_loop(rng):
    class Scaled(rc.CorrectedModel):
        def step(self, y, w=None):
            return super().step(2.0 * np.asarray(y), w)

    G = systems.mp_siso_rd1()
    est = Scaled(G, rc.RCAC(3, [1.0]))
    assert not est.kernel_ready()
    y = _record(rng, G, 50)
    res = est.run(y)
    ref = rc.CorrectedModel(G, rc.RCAC(3, [1.0])).run(2.0 * y, fast=False)
    assert_same(res.v, ref.v)
    with pytest.raises(ValueError, match="`fast`"):
        est.run(y, fast=True)


def test_corrected_model_nan_record_is_refused_before_anything_changes():
    G = systems.mp_siso_rd1()
    est = rc.CorrectedModel(G, rc.RCAC(3, [1.0]))
    est.run(np.ones(5))
    y = np.ones(30)
    y[12] = np.nan
    with pytest.raises(ValueError, match="`y` must be finite"):
        est.run(y)
    assert est.k == 5


def test_numba_flag_follows_the_environment():
    import os
    from retrocost.core import _kernels
    if os.environ.get("RETROCOST_DISABLE_NUMBA", "") == "1":
        assert not _kernels.NUMBA_ENABLED
    else:
        try:
            import numba  # noqa: F401
        except ImportError:  # pragma: no cover
            assert not _kernels.NUMBA_ENABLED
        else:
            assert _kernels.NUMBA_ENABLED


FUSED_CASES = {           # ltheta >= 16 and lam = 1: the run carries its pass over P
    "siso-nc20-one-row": (systems.mp_siso, lambda: rc.RCAC(
        20, rc.markov_parameters(systems.mp_siso(), 2), integrator=True)),
    "siso-nc12-Ru-two-rows-hold": (systems.nmp_siso, lambda: rc.RCAC(
        12, [1.0, -1.2, 0.3], Rtheta=10.0, Ru=0.1, hold=9)),
    "mimo-Rz-full-Ru": (systems.mimo_2x2, lambda: rc.RCAC(
        3, rc.markov_parameters(systems.mimo_2x2(), 2), integrator=True,
        Rz=np.array([[2.0, 0.5], [0.5, 1.0]]), Ru=0.05 * np.eye(2))),
}


@pytest.mark.parametrize("case", list(FUSED_CASES))
def test_whole_run_equals_its_samples_run_one_at_a_time_bit_for_bit(rng, case):
    """The run's pass over P carried from step to step changes no bit.

    Independent of the plant arithmetic: the same kernel run once over the
    record and once per sample (a run of one sample carries nothing over),
    on the same plant state. u, the records and the packed state must match
    exactly; ltheta >= 16 and lam = 1 make the whole run carry its pass.
    """
    from retrocost.core import _kernels as K
    from retrocost.core._fastpath import run_engine_loop
    plant, make = FUSED_CASES[case]
    G = plant()
    A, B, C = (np.ascontiguousarray(M, dtype=float) for M in (G.A, G.B, G.C))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    R = np.repeat(rng.standard_normal((5, p)), 60, axis=0)
    c1, c2 = make(), make()
    assert c1.ltheta >= K._FUSE_FROM
    args = (np.zeros((n, 0)), np.zeros((0, 0)), np.zeros((0, p)))
    lim = (np.zeros(m), np.zeros(m), False)
    x1, ua1 = np.zeros(n), np.zeros(m)
    done, status, whole = run_engine_loop(c1, A, B, C, *args, R, x1, *lim, ua1, False)
    assert (done, status) == (len(R), 0)
    x2, ua2 = np.zeros(n), np.zeros(m)
    parts = [run_engine_loop(c2, A, B, C, *args, R[i:i + 1], x2, *lim, ua2, False)[2]
             for i in range(len(R))]
    for key in ("u", "z", "theta"):
        assert np.array_equal(whole[key], np.concatenate([q[key] for q in parts])), key
    assert np.array_equal(c1._mem[:c1._nstate], c2._mem[:c2._nstate])
    assert np.array_equal(x1, x2)


def test_rls_rows_update_is_the_exact_rls_step(rng):
    """rls_rows_update (used by AdaptivePID, TwoStepRCAC, model refinement): one block step."""
    from retrocost.core import _kernels as K
    theta, P = np.zeros(3), np.eye(3)
    X, t = rng.standard_normal((2, 3)), rng.standard_normal(2)
    K.rls_rows_update(theta, P, X, t, 0.9)
    H = 0.9 * np.eye(3) + X.T @ X                  # information after one update
    np.testing.assert_allclose(P, np.linalg.inv(H), rtol=1e-12)
    np.testing.assert_allclose(theta, np.linalg.solve(H, X.T @ t), rtol=1e-12)
    assert np.array_equal(P, P.T)


def test_corrected_model_with_a_regressor_signal_uses_the_loop(rng):
    """A model signal for the regressor (model refinement's hook) is not in the kernel."""
    G = systems.mp_siso_rd1()
    sig = lambda x, w: x[:1]                      # noqa: E731
    est = rc.CorrectedModel(G, rc.RCAC(2, [1.0]), regressor_signal=sig)
    assert not est.kernel_ready()
    y = _record(rng, G, 60)
    a = est.run(y)
    b = rc.CorrectedModel(G, rc.RCAC(2, [1.0]), regressor_signal=sig).run(y, fast=False)
    np.testing.assert_array_equal(a.v, b.v)


@pytest.mark.parametrize("structure, order, k0",
                         [("iir", 2, 0), ("fir", 3, 1), ("gain", None, None)])
def test_model_refinement_loop_in_the_kernel(rng, structure, order, k0):
    """The subsystem regressor (taps) and the linear regressor signal y0 = C0 x + D0 w."""
    case = systems.smd_chain_maxwell()
    mr = rc.ModelRefinement(case.model, 3, structure=structure, order=order, k0=k0, Rtheta=0.1,
                            lam=0.999, **case.indices)
    loop = mr.loop
    assert loop.subsystem._compiled and loop.kernel_ready()
    n = 300
    w = rng.standard_normal((n, 1))
    y = 0.1 * rng.standard_normal((n, 3))
    a, b = copy.deepcopy(loop), copy.deepcopy(loop)
    ra, rb = a.run(y, w, fast=False), b.run(y, w, fast=True)
    for f in ("yhat", "z", "v", "xhat", "theta"):
        assert_same(getattr(rb, f), getattr(ra, f), f)
    assert_same_state(b.get_state(), a.get_state())

    # the compiled taps regressor is SubsystemRegressor.advance, bit for bit
    class PythonTaps(type(loop.subsystem.regressor)):
        def advance(self, u_prev, y, z):
            return super().advance(u_prev, y, z)

    reg = loop.subsystem.regressor
    Nf = loop.subsystem.Nf_current.copy()
    args = (reg.na, reg.nb, reg.lu, reg.ly, reg.lz, reg.k0)
    fast = rc.AdaptiveSubsystem(type(reg)(*args), Nf, Rtheta=0.1, Ru=0.01)
    slow = rc.AdaptiveSubsystem(PythonTaps(*args), Nf, Rtheta=0.1, Ru=0.01)
    assert fast._compiled and not slow._compiled
    for _ in range(50):
        z, y0 = rng.standard_normal(reg.lz), rng.standard_normal(reg.ly)
        np.testing.assert_array_equal(fast.step(z, y=y0), slow.step(z, y=y0))
    np.testing.assert_array_equal(fast.state_vector(), slow.state_vector())
