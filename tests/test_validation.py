"""Bad input gives a ValueError naming the argument (and leaves the state unchanged)."""

import control as ct
import numpy as np
import pytest

import retrocost as rc


@pytest.mark.parametrize("kwargs, name", [
    (dict(nc=0, Nf=[1.0]), "nc"),
    (dict(nc=1.5, Nf=[1.0]), "nc"),
    (dict(nc=2, Nf=[0.0, 0.0]), "Nf"),
    (dict(nc=2, Nf=[np.nan]), "Nf"),
    (dict(nc=2, Nf=np.ones((2, 2))), "Nf"),
    (dict(nc=2, Nf=[1.0], lam=0.0), "lam"),
    (dict(nc=2, Nf=[1.0], lam=1.5), "lam"),
    (dict(nc=2, Nf=[1.0], Rz=-1.0), "Rz"),
    (dict(nc=2, Nf=[1.0], Ru=-0.1), "Ru"),
    (dict(nc=2, Nf=[1.0], Rtheta=0.0), "Rtheta"),
    (dict(nc=1, Nf=np.ones((1, 2, 2)), Rz=[[1.0, 0.5], [0.0, 1.0]]), "Rz"),
    (dict(nc=1, Nf=np.ones((1, 2, 2)), Ru=[[1.0, 2.0], [2.0, 1.0]]), "Ru"),
    (dict(nc=1, Nf=np.ones((1, 2, 2)), Rz=np.eye(3)), "Rz"),
    (dict(nc=2, Nf=[1.0], k0=2), "k0"),
    (dict(nc=2, Nf=[1.0], hold=-1), "hold"),
    (dict(nc=2, Nf=[1.0], theta0=np.ones(3)), "theta0"),
    (dict(nc=2, Nf=[1.0], lz=2), "lz"),
    (dict(nc=2, Nf=[1.0], integrator="yes"), "integrator"),
])
def test_constructor_rejects_bad_settings(kwargs, name):
    with pytest.raises(ValueError, match=f"`{name}`"):
        rc.RCAC(**kwargs)


def test_step_rejects_wrong_shape_and_keeps_state():
    ctl = rc.RCAC(2, np.ones((1, 2, 2)))
    ctl.step([0.1, 0.2])
    saved = ctl.get_state()
    for bad in ([1.0, 2.0, 3.0], [[1.0, 2.0], [3.0, 4.0]]):
        with pytest.raises(ValueError, match="`z`"):
            ctl.step(bad)
    for bad in ("x", [True, False], [1j, 0.0]):
        with pytest.raises(TypeError, match="`z`"):
            ctl.step(bad)
    with pytest.raises(ValueError, match="`u_applied`"):
        ctl.step([0.1, 0.2], u_applied=[np.inf, 0.0])
    with pytest.raises(ValueError, match="`y`"):
        ctl.step([0.1, 0.2], y=[np.nan, 0.0])
    for k, v in saved.items():
        if isinstance(v, np.ndarray):
            np.testing.assert_array_equal(ctl.get_state()[k], v)


def test_y_required_when_its_size_differs():
    ctl = rc.RCAC(2, [1.0], ly=3)
    with pytest.raises(ValueError, match="`y`"):
        ctl.step(0.1)
    ctl.step(0.1, y=[1.0, 2.0, 3.0])


def test_message_names_rule_and_value():
    with pytest.raises(ValueError) as info:
        rc.RCAC(2, [1.0], lam=2.0)
    msg = str(info.value)
    assert msg.startswith("RCAC: `lam` must be") and "(0.0, 1.0]" in msg and "2.0" in msg


def test_semidefinite_Ru_is_allowed():
    ctl = rc.RCAC(1, np.ones((1, 2, 2)), Ru=[[1.0, 0.0], [0.0, 0.0]])
    assert ctl._Su.shape == (1, 2)


def test_fir_control_system_as_Nf():
    Gf = ct.tf([1.0, -1.2], [1.0, 0.0, 0.0], dt=1)   # q^-1 - 1.2 q^-2
    ctl = rc.RCAC(2, Gf)
    np.testing.assert_allclose(ctl.target_filter.Nf[:, 0, 0], [1.0, -1.2])


def test_iir_control_system_as_Nf_is_refused_with_advice():
    with pytest.raises(ValueError, match="markov_parameters"):
        rc.RCAC(2, ct.tf([1.0], [1.0, -0.5], dt=1))


def test_continuous_system_is_refused():
    with pytest.raises(ValueError, match="discrete"):
        rc.markov_parameters(ct.tf([1.0], [1.0, 1.0]), 3)


def test_improper_system_is_refused():
    with pytest.raises(ValueError, match="proper"):
        rc.markov_parameters(ct.tf([1.0, 0.0, 0.0], [1.0, 0.5], dt=1), 3)


def test_markov_parameters_order_must_be_positive():
    with pytest.raises(ValueError, match="`n`"):
        rc.markov_parameters(ct.tf([1.0], [1.0, 0.5], dt=1), 0)
