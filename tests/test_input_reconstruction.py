"""InputReconstructor: the loop equations, the delay alignment, convergence, bad input."""

import control as ct
import numpy as np
import pytest
import scipy.signal as sps

import retrocost as rc
from protocol import protocol_suite
from retrocost import systems


def three_tones(n):
    k = np.arange(n)
    return 0.01 * np.sin(0.5 * k) + 0.63 * np.sin(0.7 * k) + 1.3 * np.sin(0.9 * k)


def outputs(G, u):
    u = np.asarray(u)
    U = u.T if u.ndim == 2 else u
    out = ct.forced_response(G, T=np.arange(u.shape[0]), U=U).outputs
    return out.T if u.ndim == 2 else out


def broadband(n, seed=1, a=0.7):
    rng = np.random.default_rng(seed)
    return sps.lfilter([np.sqrt(1 - a * a)], [1.0, -a], rng.standard_normal(n))


FIR_MP = ct.ss(ct.tf([1.0, -0.2, -0.15], [1.0, 0.0, 0.0, 0.0], dt=True))   # zeros 0.5, -0.3


@pytest.mark.parametrize("regress_on", ["z", "y"])
@pytest.mark.parametrize("delay", [0, 3])
def test_loop_equations_by_hand(regress_on, delay, rng):
    """z(k) = C xhat(k) - y(k - l); the engine regresses on z (k0 = 1) or y(k) (k0 = 0)."""
    G = systems.ch2_nmp()
    A, B, C = (np.asarray(M) for M in (G.A, G.B, G.C))
    Nf = rc.markov_parameters(G, 4)
    ir = rc.InputReconstructor(G, 3, nf=4, delay=delay, regress_on=regress_on, Rtheta=2.0)
    ref = rc.RCAC(3, Nf, k0=1 if regress_on == "z" else 0, Rtheta=2.0)
    np.testing.assert_array_equal(ir.Nf_used, Nf)
    y = rng.standard_normal(40)
    x = np.zeros(A.shape[0])
    for k in range(40):
        y_l = y[k - delay] if k >= delay else 0.0
        z = C @ x - y_l
        v_ref = ref.step(z, y=z if regress_on == "z" else y[k])
        np.testing.assert_array_equal(ir.xhat, x)
        v = ir.step(y[k])
        np.testing.assert_array_equal(ir.z, z)
        np.testing.assert_array_equal(v, v_ref)
        x = A @ x + B @ v_ref


def test_known_inputs_are_delayed_with_the_measurement(rng):
    """A model with a known input w: the model copy uses w(k - l) next to y(k - l)."""
    G = ct.ss([[0.5, 0.1], [0.0, 0.3]], [[1.0, 0.2], [0.5, 1.0]], [[1.0, 0.0]], [[0.0, 0.0]],
              dt=True)
    model = rc.core.LinearModelCopy(G, v_inputs=[0], w_inputs=[1])
    l = 2
    ir = rc.InputReconstructor(model, 2, nf=1, delay=l)
    ref = rc.RCAC(2, model.markov_parameters(1))
    x = np.zeros(2)
    ys, ws = rng.standard_normal(30), rng.standard_normal(30)
    for k in range(30):
        y_l = ys[k - l] if k >= l else 0.0
        w_l = ws[k - l] if k >= l else 0.0
        z = model.C @ x - y_l
        v = ref.step(z)
        np.testing.assert_array_equal(ir.step(ys[k], w=ws[k]), v)
        x = model.A @ x + model.Bv @ v + model.Bw @ np.array([w_l])
    with pytest.raises(ValueError, match="`w`"):
        ir.step(0.0)


def test_delay_alignment_learns_the_exact_delayed_inverse():
    """FIR MP plant, l = 1: u(k-1) = q^-1 G^-1 y is representable; the estimate is u(k-1)."""
    n = 2000
    u = broadband(n)
    y = outputs(FIR_MP, u)
    ir = rc.InputReconstructor(FIR_MP, 2, nf=3, delay=1, regress_on="y", lam=0.98)
    res = ir.run(y)
    assert res.delay == 1
    # converged to rounding (the exact inverse is in the model class, G_f = G exactly)
    assert rc.recon_rel_error_tail(res.u_hat, u, delay=1) < 1e-10
    # aligned one sample off, the same estimate is plainly wrong
    assert rc.recon_rel_error_tail(res.u_hat, u, delay=0) > 0.5
    assert rc.recon_rel_error_tail(res.u_hat, u, delay=2) > 0.5
    assert res.recon_rel_error_tail(u) == rc.recon_rel_error_tail(res.u_hat, u, delay=1)
    np.testing.assert_array_equal(res.error(u), res.u_hat[1:] - u[:-1, None])


def test_nmp_broadband_needs_the_delay():
    """Seed NMP plant, broadband input: the error falls with l (about 1.5^-l), not without it."""
    G = systems.ch2_nmp()
    n = 1500
    u = broadband(n, seed=3)
    y = outputs(G, u)
    err = {l: rc.InputReconstructor(G, l + 8, nf=6, delay=l, regress_on="y").run(y)
           .recon_rel_error_tail(u) for l in (0, 4, 10)}
    assert err[0] > 0.5                    # an NMP model cannot be inverted without delay
    assert err[4] < 0.6 * err[0]
    assert err[10] < 0.1
    z_err = rc.InputReconstructor(G, 8, nf=6).run(y).recon_rel_error_tail(u)
    assert z_err > 0.5                     # the harmonic (z) form needs a harmonic input


def test_nmp_three_tones_converges():
    """Seed plant and input (sec. 2.4), RCIR of eq. 2.17 with G_f = H1..H6: below 5%."""
    G = systems.ch2_nmp()
    u = three_tones(1500)
    res = rc.InputReconstructor(G, 8, nf=6).run(outputs(G, u))
    assert res.recon_rel_error_tail(u) < 0.05          # issue 3, done-when (noise-free)
    assert np.all(np.isfinite(res.xhat))


def test_xhat_estimates_the_delayed_state():
    G = systems.ch2_mp()
    n = 2000
    u = three_tones(n)
    x = ct.forced_response(G, T=np.arange(n), U=u, return_x=True).states.T
    y = outputs(G, u)
    l = 5
    res = rc.InputReconstructor(G, 16, nf=6, delay=l, regress_on="y").run(y)
    tail = slice(int(0.8 * n), n)
    e = res.xhat[l:][tail] - x[: n - l][tail]          # xhat(k) estimates x(k - l)
    assert np.sqrt(np.mean(e ** 2)) < 0.01 * np.sqrt(np.mean(x[tail] ** 2))


def test_mimo_two_by_two():
    G = systems.mimo_2x2()
    n = 2000
    k = np.arange(n)
    u = np.column_stack([np.sin(0.4 * k), 0.5 * np.sin(1.1 * k) + 0.3 * np.sin(0.4 * k + 1)])
    y = outputs(G, u)
    ir = rc.InputReconstructor(G, 6, nf=1)
    assert ir.Nf_used.shape == (1, 2, 2)
    res = ir.run(y)
    assert res.u_hat.shape == (n, 2)
    assert res.recon_rel_error_tail(u) < 0.05


def test_default_nf_is_the_relative_degree():
    assert rc.InputReconstructor(systems.mp_siso(), 2).Nf_used.shape[0] == 2   # H1 = 0, H2 = 0.2
    assert rc.InputReconstructor(systems.ch2_nmp(), 2).Nf_used.shape[0] == 1
    from retrocost.methods.estimation.input_reconstruction import relative_degree
    assert relative_degree(systems.mp_siso()) == 2


def test_nonlinear_model_copy_is_accepted():
    G = systems.ch2_mp()
    A, B, C = (np.asarray(M) for M in (G.A, G.B, G.C))
    model = rc.core.NonlinearModelCopy(lambda x, v, w: A @ x + B @ v, lambda x, w: C @ x,
                                       nx=3, nv=1, ny=1)
    u = three_tones(300)
    y = outputs(G, u)
    a = rc.InputReconstructor(model, 6, nf=3).run(y)
    b = rc.InputReconstructor(G, 6, nf=3).run(y)
    np.testing.assert_allclose(a.u_hat, b.u_hat, rtol=1e-6, atol=1e-8)


def test_recon_rel_error_tail_closed_form():
    n = 1000
    k = np.arange(n)
    u = np.sin(0.3 * k)
    u_hat = np.concatenate([np.zeros(3), 1.1 * u[:-3]])     # 10% gain error, delay 3
    assert rc.recon_rel_error_tail(u_hat, u, delay=3) == pytest.approx(0.1, rel=1e-12)
    bad = u_hat.copy()
    bad[-1] = np.inf
    assert rc.recon_rel_error_tail(bad, u, delay=3) == np.inf
    with pytest.raises(ValueError, match="`u`"):
        rc.recon_rel_error_tail(u_hat, u[:-1])
    with pytest.raises(ValueError, match="`fraction`"):
        rc.recon_rel_error_tail(u_hat, u, fraction=0.0)
    with pytest.raises(ValueError, match="`delay`"):
        rc.recon_rel_error_tail(u_hat, u, delay=n)


@pytest.mark.parametrize("kwargs, name", [
    (dict(nc=0), "nc"), (dict(delay=-1), "delay"), (dict(delay=1.5), "delay"),
    (dict(regress_on="x"), "regress_on"), (dict(nf=0), "nf"),
    (dict(nf=2, Nf=[1.0, 0.5]), "nf"), (dict(Nf=np.ones((2, 2, 1))), "Nf"),
    (dict(x0=[0.0, 1.0]), "x0"), (dict(lam=1.5), "lam"), (dict(Rtheta=-1.0), "Rtheta"),
])
def test_bad_settings(kwargs, name):
    args = dict(model=systems.ch2_nmp(), nc=3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=f"`{name}`"):
        rc.InputReconstructor(**args)


def test_bad_models_and_measurements():
    with pytest.raises(ValueError, match="discrete-time"):
        rc.InputReconstructor(ct.tf([1], [1, 1]), 2)
    with pytest.raises(ValueError, match="proper"):
        rc.InputReconstructor(ct.tf([1, 2, 3], [1, 0.5], dt=True), 2)
    with pytest.raises(ValueError, match="feedthrough"):
        rc.InputReconstructor(ct.ss(0.5, 1.0, 1.0, 1.0, dt=True), 2)
    ir = rc.InputReconstructor(systems.ch2_nmp(), 3)
    ir.step(0.1)
    before = ir.get_state()
    for bad in (np.nan, np.inf, [0.1, 0.2], "a"):
        with pytest.raises(ValueError, match="`y`"):
            ir.step(bad)
    after = ir.get_state()
    np.testing.assert_array_equal(after["corrected"]["xhat"], before["corrected"]["xhat"])
    with pytest.raises(ValueError, match="`y`"):
        ir.run([0.0, np.nan])


def test_result_plot():
    G = systems.ch2_nmp()
    u = three_tones(200)
    res = rc.InputReconstructor(G, 6, nf=6, delay=2, regress_on="y").run(outputs(G, u))
    fig = res.plot(u, title="x")
    assert len(fig.axes) == 3


def _stream(n=30, p=1, seed=0):
    rng = np.random.default_rng(seed)
    return [dict(y=rng.standard_normal(p)) for _ in range(n)]


test_protocol = protocol_suite({
    "InputReconstructor-z": (lambda: rc.InputReconstructor(systems.ch2_nmp(), 3, nf=3),
                             lambda: _stream()),
    "InputReconstructor-y-delay": (
        lambda: rc.InputReconstructor(systems.ch2_nmp(), 4, nf=2, delay=3, regress_on="y",
                                      lam=0.99, Ru=0.01),
        lambda: _stream()),
    "InputReconstructor-mimo": (lambda: rc.InputReconstructor(systems.mimo_2x2(), 2, delay=1),
                                lambda: _stream(p=2)),
    "DirectInversion": (lambda: rc.DirectInversion(systems.mp_siso()), lambda: _stream()),
    "GillijnsDeMoorFilter": (lambda: rc.GillijnsDeMoorFilter(systems.ch2_mp(), Q=0.01, R=0.1),
                             lambda: _stream()),
})


def test_corrected_model_passes_the_regressor_signal(rng):
    """CorrectedModel.step(y, regressor_y=r) is subsystem.step(z, y=r); default r = z."""
    G = systems.ch2_nmp()
    cm = rc.CorrectedModel(G, rc.RCAC(2, [1.0], k0=0))
    ref = rc.RCAC(2, [1.0], k0=0)
    x = np.zeros(3)
    for y, r in rng.standard_normal((30, 2)):
        z = np.asarray(G.C) @ x - y
        v = ref.step(z, y=[r])
        np.testing.assert_array_equal(cm.step(y, regressor_y=[r]), v)
        x = np.asarray(G.A) @ x + np.asarray(G.B) @ v


# -- the whole-run kernel of InputReconstructor.run -------------------------------------
@pytest.mark.parametrize("kw", [dict(nc=8, nf=6), dict(nc=11, nf=6, delay=3, regress_on="y"),
                                dict(nc=8, nf=6, delay=2, v_limits=(-1.5, 1.5), lam=0.999),
                                dict(nc=8, nf=6, delay=1, regress_on="z", Ru=0.01)])
def test_run_kernel_equals_the_streaming_loop(rng, kw):
    """fast (one compiled kernel) and the streaming loop: same record, same state after."""
    G = rc.systems.ch2_nmp()
    k = np.arange(700)
    u = 0.63 * np.sin(0.7 * k) + 1.3 * np.sin(0.9 * k)
    y = ct.forced_response(G, T=k, U=u).outputs + 0.01 * rng.standard_normal(k.size)
    a, b = rc.InputReconstructor(G, **kw), rc.InputReconstructor(G, **kw)
    ra, rb = a.run(y[:400], fast=False), b.run(y[:400])
    for f in ("u_hat", "z", "yhat", "xhat", "theta"):
        np.testing.assert_allclose(getattr(rb, f), getattr(ra, f), rtol=1e-12, atol=1e-12,
                                   err_msg=f)
    np.testing.assert_allclose(b.state_vector(), a.state_vector(), rtol=1e-12, atol=1e-12)
    # continue without reset (the delay line carries over), then streaming steps; the
    # recursion amplifies the last-bit differences of the model arithmetic (NumPy
    # products vs the kernel's loops) a little over 700 samples: 1e-10 is still rounding
    ra, rb = a.run(y[400:], reset=False, fast=False), b.run(y[400:], reset=False)
    np.testing.assert_allclose(rb.u_hat, ra.u_hat, rtol=1e-9, atol=1e-10)
    assert a.k == b.k == 700
    np.testing.assert_allclose(b.step(y[5]), a.step(y[5]), rtol=1e-9, atol=1e-10)


def test_run_kernel_with_known_inputs(rng):
    G = rc.systems.mp_siso_rd1()
    Gw = ct.ss(G.A, np.hstack([G.B, [[0.3], [0.1]]]), G.C, [[0.0, 0.5]], dt=True)
    mc = rc.core.LinearModelCopy(Gw, v_inputs=[0])
    n = 300
    w = np.cos(0.2 * np.arange(n))[:, None]
    y = rng.standard_normal(n)
    a, b = (rc.InputReconstructor(mc, 3, nf=1, delay=2) for _ in range(2))
    ra, rb = a.run(y, w, fast=False), b.run(y, w, fast=True)
    np.testing.assert_allclose(rb.u_hat, ra.u_hat, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.state_vector(), a.state_vector(), rtol=1e-12, atol=1e-12)
