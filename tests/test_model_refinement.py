"""ModelRefinement: the shared loop, the fit stage, convergence, bounds, and the protocol."""

import control as ct
import numpy as np
import pytest

import retrocost as rc
from retrocost import systems
from retrocost.core import AdaptiveSubsystem, DenseRegressor
from retrocost.methods.identification import (SubsystemStructure, close_subsystem_loop,
                                              simulate_ss)
from protocol import protocol_suite


def _first_order_case():
    """x+ = 0.8 x + v + w, y = x, y0 = x (inputs [v, w], outputs [y, y0])."""
    G = ct.ss([[0.8]], [[1.0, 1.0]], [[1.0], [1.0]], 0, dt=True)
    return G, dict(v_inputs=[0], w_inputs=[1], y_outputs=[0], y0_outputs=[1])


def _data(G, Gs, idx, n, rng, noise=0.0):
    T = close_subsystem_loop(G, Gs, **idx)
    w = rng.standard_normal((n, len(idx["w_inputs"])))
    y = simulate_ss(T, w)
    return w, y + noise * rng.standard_normal(y.shape)


def test_loop_equations_by_hand(rng):
    """yhat = C xhat + D w, z = yhat - y, v = engine.step(z, y=y0hat), xhat+ = A xhat + Bv v + Bw w."""
    case = systems.smd_chain_maxwell()
    G = case.model
    mr = rc.ModelRefinement(G, 3, structure="iir", order=1, Rtheta=0.1, **case.indices)
    st = SubsystemStructure.make("iir", 1, 1, 1, 0)
    ref = AdaptiveSubsystem(st.regressor(3), rc.markov_parameters(
        (G.A, G.B[:, :1], G.C[:3], np.zeros((3, 1))), 3), Rtheta=0.1)
    x = np.zeros(6)
    for _ in range(60):
        w = rng.standard_normal(1)
        y = rng.standard_normal(3)
        mr.step(y, w)
        z = G.C[:3] @ x - y
        v = ref.step(z, y=G.C[3] @ x)
        np.testing.assert_array_equal(mr.z, z)
        np.testing.assert_array_equal(mr.v, v)
        x = G.A @ x + G.B[:, 0] * v[0] + G.B[:, 1] * w[0]
        np.testing.assert_allclose(mr.xhat, x, rtol=0, atol=1e-14)


def _sdof_construction():
    """The battery/thermosphere construction, written out."""
    mc = systems.sdof_compliance()
    sub = AdaptiveSubsystem(DenseRegressor(0, 1, 1, 1, integrator=True), [1.0], Rtheta=1e5)
    return rc.CorrectedModel(mc, sub, v_limits=(0.05, 5.0))


def test_parameter_mode_is_the_corrected_model_construction(rng):
    n = 400
    w = 1.0 + 0.5 * rng.standard_normal((n, 1))
    y = 0.5 + 0.1 * rng.standard_normal((n, 1))
    cm = _sdof_construction()
    mr = rc.ModelRefinement(systems.sdof_compliance(), structure="parameter",
                            parameter_regressor="integrator", Rtheta=1e5, v_limits=(0.05, 5.0))
    for k in range(n):
        v_cm = cm.step(y[k], w[k])
        v_mr = mr.step(y[k], w[k])
        np.testing.assert_array_equal(v_mr, v_cm)        # bit-identical: same construction
        np.testing.assert_array_equal(mr.xhat, cm.xhat)
    np.testing.assert_array_equal(mr.subsystem.theta, cm.subsystem.theta)
    res_cm = cm.run(y, w)
    res_mr = mr.run(y, w)
    np.testing.assert_array_equal(res_mr.v, res_cm.v)
    np.testing.assert_array_equal(res_mr.estimates, res_cm.v)


def test_parameter_mode_estimates_a_compliance():
    """Noise-free truth from a separate model instance with the true compliance."""
    truth = systems.sdof_compliance()
    s_true = systems.refinement.SDOF_VALUES["s"]
    rng = np.random.default_rng(3)
    n = 1500
    w = 1.0 + 0.5 * rng.standard_normal((n, 1))
    x = np.zeros(2)
    y = np.zeros((n, 1))
    for k in range(n):
        y[k] = truth.output(x, w[k])
        x = truth.advance(x, [s_true], w[k])
    mr = rc.ModelRefinement(systems.sdof_compliance(), structure="parameter",
                            parameter_regressor="integrator", Rtheta=1e5, v_limits=(0.05, 5.0))
    res = mr.run(y, w)
    assert res.estimates.min() >= 0.05 and res.estimates.max() <= 5.0
    assert abs(res.estimates[-1, 0] - s_true) < 1e-3 * s_true     # converged (exact model class)
    np.testing.assert_allclose(mr.predict(w, [s_true]), y, atol=1e-12)


def test_parameter_mode_linear_unknown_constant_input():
    """A linear model whose adaptive input is an unknown constant load."""
    G = systems.mp_siso_rd1()
    y = ct.forced_response(G, T=np.arange(800), U=0.7 * np.ones(800)).outputs
    mr = rc.ModelRefinement(G, structure="parameter", parameter_regressor="integrator",
                            Rtheta=1e-2)
    res = mr.run(y)
    assert abs(res.estimates[-1, 0] - 0.7) < 1e-3
    np.testing.assert_allclose(mr.predict(None, [0.7], nsteps=800)[:, 0], y, atol=1e-12)


def test_fit_is_the_batch_least_squares_of_its_rows(rng):
    """theta_fit(k) = argmin sum lam^(k-i) |Phi(i-1) theta - v_rec(i-1)|^2 + lam^n (theta - theta0)' R (theta - theta0)."""
    case = systems.smd_chain_maxwell()
    lam, R, hold = 0.97, 0.5, 5
    theta0 = np.array([0.1, -0.2, 0.3])
    mr = rc.ModelRefinement(case.model, 4, structure="iir", order=1, Rtheta=0.1, fit_lam=lam,
                            fit_Rtheta=R, fit_hold=hold, theta0=theta0, **case.indices)
    w = rng.standard_normal((80, 1))
    y = rng.standard_normal((80, 3))
    rows, targets = [], []
    for k in range(80):
        Phi_prev = mr.subsystem.Phi.copy()
        mr.step(y[k], w[k])
        np.testing.assert_allclose(mr.v_rec, Phi_prev @ mr.subsystem.theta, atol=0)
        if k >= hold:
            rows.append(Phi_prev)
            targets.append(mr.v_rec.copy())
        n = len(rows)
        H = lam ** n * R * np.eye(3)
        g = lam ** n * R * theta0
        for i, (X, t) in enumerate(zip(rows, targets)):
            wgt = lam ** (n - 1 - i)
            H += wgt * X.T @ X
            g += wgt * X.T @ t
        expected = np.linalg.solve(H, g)
        err = np.linalg.norm(mr.theta_fit - expected)
        # equal to rounding: eps * cond(H), times 100 for the accumulation over the steps
        assert err <= 100 * np.finfo(float).eps * np.linalg.cond(H) * np.linalg.norm(expected)


def test_static_gain_is_identified_exactly():
    """Noise-free, discrete-time truth: the gain is in the model class."""
    G, idx = _first_order_case()
    Gs = ct.ss([], [], [], [[-0.3]], dt=True)
    w, y = _data(G, Gs, idx, 1500, np.random.default_rng(1))
    mr = rc.ModelRefinement(G, 2, structure="gain", Rtheta=1e-2, **idx)
    res = mr.run(y, w)
    # the cumulative cost still carries the start-up rows, so the error decays like 1/k
    # (measured 3e-6 for the engine, 2e-5 for the fit); an order of margin each
    assert abs(res.theta[-1, 0] + 0.3) < 1e-4
    assert abs(res.estimates[-1, 0] + 0.3) < 1e-3
    assert np.sqrt(np.mean(res.z[-300:] ** 2)) < 1e-3 * np.sqrt(np.mean(y ** 2))


def test_iir_subsystem_is_identified():
    """A first-order subsystem in feedback with a lightly damped SMD chain (mr-smd-impedance)."""
    case = systems.smd_chain_maxwell()
    T = close_subsystem_loop(case.model, case.subsystem, **case.indices)
    rng = np.random.default_rng(0)
    w = rng.standard_normal((6000, 1))
    y = simulate_ss(T, w)
    mr = rc.ModelRefinement(case.model, 40, structure="iir", order=1, Rtheta=1e-3, lam=0.9995,
                            **case.indices)
    mr.run(y, w)
    omega = np.linspace(0.01, np.pi, 200)
    H_true = case.subsystem(np.exp(1j * omega))
    H = mr.frequency_response(omega)[:, 0, 0]
    assert np.linalg.norm(H - H_true) / np.linalg.norm(H_true) < 0.01
    # the refined model reproduces the truth on fresh data
    wv = rng.standard_normal((1000, 1))
    yv = simulate_ss(T, wv)
    e_ref = np.sqrt(np.mean((mr.predict(wv) - yv) ** 2))
    e_ini = np.sqrt(np.mean((simulate_ss(mr.initial_model(), wv) - yv) ** 2))
    assert e_ref < 0.01 * e_ini


def test_refined_model_with_the_true_subsystem_is_the_truth(rng):
    case = systems.smd_chain_maxwell()
    T = close_subsystem_loop(case.model, case.subsystem, **case.indices)
    mr = rc.ModelRefinement(case.model, 4, structure="iir", order=1, **case.indices)
    num, den = ct.tfdata(ct.tf(case.subsystem))
    num, den = np.ravel(num[0][0]), np.ravel(den[0][0])
    theta = np.array([-den[1] / den[0], num[0] / den[0], num[1] / den[0]])
    omega = np.array([0.05, 0.3, 1.0, 2.5])
    np.testing.assert_allclose(np.asarray(mr.refined_model(theta)(np.exp(1j * omega))),
                               np.asarray(T(np.exp(1j * omega))), rtol=1e-9, atol=1e-12)
    w = rng.standard_normal((200, 1))
    np.testing.assert_allclose(mr.predict(w, theta), simulate_ss(T, w), atol=1e-12)
    np.testing.assert_allclose(mr.frequency_response(omega, theta)[:, 0, 0],
                               case.subsystem(np.exp(1j * omega)), rtol=1e-12)


def test_theta_limits_clip_the_estimates():
    G, idx = _first_order_case()
    Gs = ct.ss([], [], [], [[-0.3]], dt=True)
    w, y = _data(G, Gs, idx, 600, np.random.default_rng(2))
    mr = rc.ModelRefinement(G, 2, structure="gain", theta_limits=(-0.2, 1.0), **idx)
    res = mr.run(y, w)
    assert res.estimates.min() >= -0.2
    assert res.estimates[-1, 0] == -0.2                 # the bound is active
    assert mr.theta_fit[0] < -0.25                      # the fit itself is not clipped


def test_bad_settings_name_the_argument():
    G, idx = _first_order_case()
    with pytest.raises(ValueError, match="`structure`"):
        rc.ModelRefinement(G, 2, structure="arx", **idx)
    with pytest.raises(ValueError, match="`y0_outputs`"):
        rc.ModelRefinement(G, 2, structure="gain", v_inputs=[0], w_inputs=[1])
    with pytest.raises(ValueError, match="`Nf`"):
        rc.ModelRefinement(G, structure="gain", **idx)
    with pytest.raises(ValueError, match="`model`"):
        rc.ModelRefinement(systems.sdof_compliance(), 1, structure="iir")
    with pytest.raises(ValueError, match="`theta_limits`"):
        rc.ModelRefinement(systems.sdof_compliance(), structure="parameter",
                           theta_limits=(0, 1), v_limits=(0, 1))
    with pytest.raises(ValueError, match="`theta_limits`"):
        rc.ModelRefinement(G, 2, structure="gain", theta_limits=(1.0, 0.0), **idx)
    with pytest.raises(ValueError, match="`y0_outputs`"):
        rc.ModelRefinement(G, 2, structure="gain", v_inputs=[0], w_inputs=[1],
                           y_outputs=[0], y0_outputs=[5])
    Gd = ct.ss([[0.8]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [1.0, 0.0]], dt=True)
    with pytest.raises(ValueError, match="`model`"):
        rc.ModelRefinement(Gd, 2, structure="gain", **idx)
    mr = rc.ModelRefinement(G, 2, structure="gain", **idx)
    with pytest.raises(ValueError, match="`w`"):
        mr.step([0.1])
    with pytest.raises(ValueError, match="`y`"):
        mr.step([np.nan], [0.0])
    with pytest.raises(ValueError, match="`structure`"):
        rc.ModelRefinement(systems.sdof_compliance(), structure="parameter").refined_model()


def _stream(n, ny, nw, seed=0):
    rng = np.random.default_rng(seed)
    return [dict(y=rng.standard_normal(ny), w=rng.standard_normal(nw)) for _ in range(n)]


test_protocol = protocol_suite({
    "ModelRefinement-iir": (
        lambda: rc.ModelRefinement(systems.smd_chain_maxwell().model, 3, structure="iir",
                                   order=1, Rtheta=0.1, fit_hold=3,
                                   **systems.smd_chain_maxwell().indices),
        lambda: _stream(30, 3, 1)),
    "ModelRefinement-gain-limits": (
        lambda: rc.ModelRefinement(*_first_order_case()[:1], 2, structure="gain",
                                   theta_limits=(-0.1, 0.1), v_limits=(-1, 1),
                                   **_first_order_case()[1]),
        lambda: _stream(30, 1, 1)),
    "ModelRefinement-fir": (
        lambda: rc.ModelRefinement(*_first_order_case()[:1], 2, structure="fir", order=2,
                                   k0=1, **_first_order_case()[1]),
        lambda: _stream(30, 1, 1)),
    "ModelRefinement-parameter-integrator": (
        lambda: rc.ModelRefinement(systems.sdof_compliance(), structure="parameter",
                                   parameter_regressor="integrator", Rtheta=1e5,
                                   v_limits=(0.05, 5.0)),
        lambda: _stream(30, 1, 1)),
})


def test_corrected_model_regressor_signal_hook(rng):
    """CorrectedModel(regressor_signal=f) passes f(xhat, w) to the engine as y; None keeps z."""
    G, idx = _first_order_case()
    mc = rc.core.LinearModelCopy(ct.ss([[0.8]], [[1.0, 1.0]], [[1.0]], 0, dt=True),
                                 v_inputs=[0], w_inputs=[1])
    st = SubsystemStructure.make("fir", 1, 1, 1, 0)
    seen = []

    def signal(x, w):
        seen.append((x.copy(), np.array(w)))
        return 2.0 * x + w

    cm = rc.CorrectedModel(mc, AdaptiveSubsystem(st.regressor(1), [1.0]), regressor_signal=signal)
    ref = AdaptiveSubsystem(st.regressor(1), [1.0])
    x = np.zeros(1)
    for _ in range(20):
        w, y = rng.standard_normal(1), rng.standard_normal(1)
        v = cm.step(y, w)
        np.testing.assert_array_equal(seen[-1][0], x)        # evaluated before the update
        np.testing.assert_array_equal(v, ref.step(x - y, y=2.0 * x + w))
        x = 0.8 * x + v + w
    with pytest.raises(ValueError, match="`regressor_signal`"):
        rc.CorrectedModel(mc, AdaptiveSubsystem(st.regressor(1), [1.0]), regressor_signal=3)


@pytest.mark.slow
def test_noise_runs_on_a_dask_cluster_equal_serial():
    from retrocost.experiments import Context
    from retrocost.experiments._common import map_runs
    from retrocost.experiments.ch04_model_refinement import _noise_run

    items = [(21, 20.0, 1200, False), (22, 20.0, 1200, False)]
    serial = map_runs(Context(), _noise_run, items)
    dask = map_runs(Context(options={"workers": 2}), _noise_run, items)
    assert [o["param_rel_error"] for o in serial] == [o["param_rel_error"] for o in dask]
