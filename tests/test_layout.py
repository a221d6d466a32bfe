"""One time and layout convention: time in seconds, (time, signal) arrays, TimeResponseData in, to_pandas out."""

import sys

import control as ct
import numpy as np
import pytest

import retrocost as rc
from retrocost import systems

DT = 0.1


def _nmp(dt=DT):
    G = systems.ch2_nmp()
    return ct.ss(G.A, G.B, G.C, G.D, dt=dt)


def _record(G, n=200):
    k = np.arange(n)
    u = 0.63 * np.sin(0.7 * k) + 1.3 * np.sin(0.9 * k)
    return u, ct.forced_response(G, T=k * (1 if G.dt is True else G.dt), U=u)


def _smd_known_input(n=150):
    """dual_smd with f1 unknown (v) and f2 known (w), and its response to both."""
    G = systems.dual_smd("mp")
    k = np.arange(n)
    U = np.vstack([0.5 * np.sin(0.05 * k), np.sin(0.3 * k)])
    return G, ct.forced_response(G, T=k * G.dt, U=U)


@pytest.mark.parametrize("dt, step", [(DT, DT), (True, 1.0)])
def test_time_is_in_seconds_when_the_model_has_a_dt(dt, step):
    G = _nmp(dt)
    _, resp = _record(G)
    y = resp.outputs
    n = y.shape[0]
    expect = np.arange(n) * step
    ir = rc.InputReconstructor(G, nc=4, nf=4)
    for fast in (True, False):
        np.testing.assert_allclose(ir.run(y, fast=fast).time, expect)
    cm = rc.CorrectedModel(G, rc.RCAC(4, rc.markov_parameters(G, 4)))
    for fast in (True, False):
        np.testing.assert_allclose(cm.run(y, fast=fast).time, expect)
    ase = rc.AdaptiveStateEstimator(G, nc=4, nf=4)
    np.testing.assert_allclose(ase.run(y).time, expect)
    np.testing.assert_allclose(rc.run_batch(cm, y).time, expect)
    sim = rc.simulate(ct.ss(G.A, G.B, G.C, 0, dt=dt), rc.RCAC(2, [1.0]), np.zeros(n))
    np.testing.assert_allclose(sim.time, expect)


def test_model_refinement_time_in_seconds_and_response_input(rng):
    case = systems.rlc_series()
    n = 80
    w = rng.standard_normal((n, 1))
    y = np.zeros((n, 1))
    make = lambda: rc.ModelRefinement(case.model, 2, structure="gain", **case.indices)
    res = make().run(y, w)
    np.testing.assert_allclose(res.time, np.arange(n) * case.dt)
    resp = ct.TimeResponseData(res.time, y[:, 0], inputs=w[:, 0])
    np.testing.assert_array_equal(make().run(resp).estimates, res.estimates)


def test_nonlinear_model_copy_with_a_dt():
    model = systems.sdof_compliance()
    mr = rc.ModelRefinement(model, structure="parameter", v_limits=(0.05, 5.0))
    res = mr.run(np.zeros((50, 1)), np.ones((50, 1)))
    np.testing.assert_allclose(res.time, np.arange(50) * systems.refinement.SDOF_DT)


def test_time_response_data_is_accepted_everywhere():
    G = _nmp()
    u, resp = _record(G)
    y = resp.outputs[:, None]
    # estimators: the response's outputs are the measurement
    for make in (lambda: rc.InputReconstructor(G, nc=4, nf=4),
                 lambda: rc.AdaptiveStateEstimator(G, nc=4, nf=4),
                 lambda: rc.CorrectedModel(G, rc.RCAC(4, rc.markov_parameters(G, 4)))):
        a, b = make().run(resp), make().run(y)
        np.testing.assert_array_equal(a.z, b.z)
    cm = rc.CorrectedModel(G, rc.RCAC(4, rc.markov_parameters(G, 4)))
    np.testing.assert_array_equal(rc.run_batch(cm, resp).z, rc.run_batch(cm, y).z)
    # simulate: a command given as a response (its outputs, transposed)
    Gm = rc.systems.mp_siso()                  # minimum phase: the loop converges
    Gr = ct.ss(Gm.A, Gm.B, Gm.C, 0, dt=DT)
    ref = ct.forced_response(ct.ss([[0.9]], [[0.1]], [[1.0]], 0, dt=DT), T=resp.time,
                             U=np.ones(resp.time.size))
    ctl = rc.RCAC(2, rc.markov_parameters(Gr, 2))
    a, b = rc.simulate(Gr, ctl, ref), rc.simulate(Gr, ctl, ref.outputs[:, None])
    assert a.diverged_at is None and np.all(np.isfinite(a.z))
    np.testing.assert_array_equal(a.z, b.z)


def test_time_response_data_supplies_the_known_inputs():
    """A response of the whole system: outputs -> y, its known-input channels -> w."""
    G, resp = _smd_known_input()
    model = rc.core.LinearModelCopy(G, v_inputs=[0], w_inputs=[1])
    ase = rc.AdaptiveStateEstimator(model, nc=4, nf=20)
    a = ase.run(resp)
    b = ase.run(np.atleast_2d(resp.outputs).T, resp.inputs[1][:, None])
    np.testing.assert_array_equal(a.xhat, b.xhat)
    np.testing.assert_allclose(a.time, resp.time)
    only_w = ct.TimeResponseData(resp.time, resp.outputs, inputs=resp.inputs[1])
    np.testing.assert_array_equal(ase.run(only_w).xhat, b.xhat)
    with pytest.raises(ValueError, match="`w` must be given"):
        ase.run(ct.TimeResponseData(resp.time, resp.outputs, issiso=False))


def test_to_pandas():
    pd = pytest.importorskip("pandas")
    G = ct.ss(np.diag([0.5, 0.3]), np.eye(2), np.eye(2), 0, dt=DT)
    res = rc.simulate(G, rc.RCAC(2, np.eye(2)[None]), np.ones((30, 2)))
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame) and df.index.name == "time"
    np.testing.assert_allclose(df.index.to_numpy(), res.time)
    np.testing.assert_array_equal(df["z[1]"].to_numpy(), res.z[:, 1])
    assert {"r[0]", "y[0]", "u[1]", "u_applied[0]", "x[1]", "theta[0]"} <= set(df.columns)
    _, rec = _record(_nmp())
    ir_df = rc.InputReconstructor(_nmp(), nc=4, nf=4).run(rec).to_pandas()
    assert "u_hat[0]" in ir_df and "delay" not in ir_df
    batch = rc.simulate_batch(G, rc.RCAC(2, np.eye(2)[None]), np.ones((30, 2)),
                              v=0.01 * np.ones((3, 30, 2)))
    bdf = batch.to_pandas()
    assert bdf.index.names == ["run", "time"] and len(bdf) == 90
    np.testing.assert_array_equal(bdf.loc[2]["z[0]"].to_numpy(), batch.z[2, :, 0])


def test_to_pandas_without_pandas(monkeypatch):
    res = rc.simulate(ct.ss([[0.5]], [[1.0]], [[1.0]], 0, dt=True), rc.RCAC(1, [1.0]),
                      np.ones(5))
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"needs pandas.*retrocost\[pandas\]"):
        res.to_pandas()


def test_mimo_transfer_function_gets_a_hint():
    G = ct.tf([[[1], [0.5]], [[0], [1]]], [[[1, -0.5], [1, -0.5]], [[1, -0.5], [1, -0.5]]],
              dt=True)
    try:
        ct.ss(G)
    except ct.ControlMIMONotImplemented:
        pass
    else:
        pytest.skip("this python-control has Slycot: MIMO tf converts")
    with pytest.raises(ValueError, match=r"needs Slycot; pass ct.ss\(A, B, C, D\)"):
        rc.simulate(G, rc.RCAC(2, np.eye(2)[None]), np.ones((10, 2)))
    with pytest.raises(ValueError, match="mimo_tf"):
        rc.markov_parameters(G, 2)
