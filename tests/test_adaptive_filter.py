"""A target filter that changes while the engine runs: set_Nf and AdaptiveTargetFilter.

The engine recomputes Phi_f and u_f from its stored histories with the current
numerators at every step, so theta must be, at every step, the exact minimizer
of the cumulative cost in which the term of step i was built with the
numerators of step i. The reference is the dense batch solve of tests/_helpers.
"""

import copy
import pickle

import numpy as np
import pytest

import retrocost as rc
from _helpers import Phi_reference, assert_close_to_rounding, batch_theta, phi_reference
from protocol import protocol_suite
from retrocost.core import AdaptiveTargetFilter
from retrocost.core._fastpath import engine_kernel_ready


class SwitchingFilter(AdaptiveTargetFilter):
    """N1 until it has observed `switch` steps, then N2 + 0.1 tanh(sum of z) (every step).

    Keeps what it observed, to check the timing of `observe`.
    """

    _state_names = ("count", "z_sum")

    def __init__(self, N1, N2, switch):
        self.N2 = np.asarray(N2, dtype=float)
        self.switch = switch
        self.seen = []
        super().__init__(N1)

    def reset(self):
        self.count = np.zeros(1)
        self.z_sum = np.zeros(self.lz)
        self.seen = []

    def observe(self, z, y, u_applied):
        self.seen.append((z, y, u_applied))
        self.count += 1.0
        self.z_sum += z
        if self.count[0] <= self.switch:
            return None
        return self.N2 + 0.1 * np.tanh(self.z_sum.sum())


def _numerators_used(N1, N2, switch, z):
    """The numerators of each step, rebuilt from the filter's rule (not from the engine)."""
    out = []
    zsum = np.zeros(z.shape[1])
    for k in range(z.shape[0]):
        zsum = zsum + z[k]
        out.append(N1 if k + 1 <= switch else N2 + 0.1 * np.tanh(zsum.sum()))
    return np.array(out)


@pytest.mark.parametrize("lz, lu, ly, nf, nc, k0, integrator, Ru, lam",
                         [(1, 1, 1, 2, 2, 1, False, 0.0, 1.0),
                          (2, 2, 2, 2, 2, 1, True, 0.1, 0.97),
                          (1, 2, 1, 3, 1, 0, False, 0.05, 0.99)])
def test_adaptive_filter_theta_is_the_exact_minimizer(rng, lz, lu, ly, nf, nc, k0, integrator,
                                                      Ru, lam):
    N1 = rng.standard_normal((nf, lz, lu))
    N2 = rng.standard_normal((nf, lz, lu))
    switch = 15
    filt = SwitchingFilter(N1, N2, switch)
    ctl = rc.RCAC(nc, filt, ly=ly, k0=k0, integrator=integrator, Ru=Ru, lam=lam, Rtheta=0.5)
    assert not engine_kernel_ready(ctl)             # whole runs take the streaming path
    n = 40
    z = rng.standard_normal((n, lz))
    y = rng.standard_normal((n, ly)) if ly != lz else z
    u = np.zeros((n, lu))
    ua = np.zeros((n, lu))
    thetas = np.zeros((n, ctl.ltheta))
    used = np.zeros((n, nf, lz, lu))
    for k in range(n):
        kw = {"y": y[k]} if ly != lz else {}
        if k > 0:
            kw["u_applied"] = ua[k - 1]
        u[k] = ctl.step(z[k], **kw)
        ua[k] = np.clip(u[k], -0.5, 0.5)
        thetas[k] = ctl.theta
        used[k] = ctl.Nf_current
    expected_N = _numerators_used(N1, N2, switch, z)
    np.testing.assert_array_equal(used, expected_N)
    assert not np.array_equal(used[switch - 1], used[switch])     # it did change mid-run
    # observe(z(k), y(k), u_applied(k-1)), before the filtering of step k
    seen = ctl.target_filter.seen
    for k in range(n):
        np.testing.assert_array_equal(seen[k][0], z[k])
        np.testing.assert_array_equal(seen[k][1], y[k])
        np.testing.assert_array_equal(seen[k][2], ua[k - 1] if k else np.zeros(lu))
    Phis = np.array([Phi_reference(phi_reference(k, u, y, z, nc, k0, integrator), lu)
                     for k in range(n)])
    lt = ctl.ltheta
    for k in range(1, n + 1):
        expected, cond = batch_theta(expected_N, Phis, z, ua, np.eye(lz), Ru * np.eye(lu),
                                     0.5 * np.eye(lt), np.zeros(lt), lam, k)
        assert_close_to_rounding(thetas[k - 1], expected, cond, f"step {k}")


def test_set_Nf_mid_run_is_exact(rng):
    """Model refinement's use: new numerators every step through set_Nf."""
    Nfs = rng.standard_normal((30, 2, 1, 1))
    ctl = rc.RCAC(3, Nfs[0], Ru=0.1, lam=0.98)
    assert engine_kernel_ready(ctl)               # a fixed filter: set_Nf keeps the kernel path
    n = 30
    z = rng.standard_normal((n, 1))
    u = np.zeros((n, 1))
    thetas = np.zeros((n, ctl.ltheta))
    for k in range(n):
        ctl.set_Nf(Nfs[k][:, 0, 0] if k % 2 else Nfs[k])     # (nf,) accepted for SISO
        u[k] = ctl.step(z[k])
        thetas[k] = ctl.theta
    Phis = np.array([Phi_reference(phi_reference(k, u, z, z, 3, 1, False), 1)
                     for k in range(n)])
    for k in range(1, n + 1):
        expected, cond = batch_theta(Nfs, Phis, z, u, np.eye(1), 0.1 * np.eye(1),
                                     np.eye(ctl.ltheta), np.zeros(ctl.ltheta), 0.98, k)
        assert_close_to_rounding(thetas[k - 1], expected, cond, f"step {k}")
    ctl.reset()
    np.testing.assert_array_equal(ctl.Nf_current, Nfs[0])     # reset: the constructor's Nf


def test_set_Nf_validates_and_changes_nothing_on_error():
    ctl = rc.RCAC(2, np.ones((2, 2, 2)))
    before = ctl.state_vector()
    for bad, err in ((np.ones((3, 2, 2)), ValueError), (np.full((2, 2, 2), np.nan), ValueError),
                     ("1", TypeError), (np.ones((2, 2, 2), dtype=complex), TypeError),
                     (np.ones((2,)), ValueError)):
        with pytest.raises(err, match="`N`"):
            ctl.set_Nf(bad)
        np.testing.assert_array_equal(ctl.state_vector(), before)


def test_filter_state_is_part_of_the_packed_state(rng):
    filt = SwitchingFilter([1.0, 0.3], [0.8, -0.2], 5)
    a = rc.RCAC(2, filt, integrator=True)
    assert a.target_filter is not filt            # the engine holds its own copy
    assert "target_filter.count" in a.state_layout
    z = rng.standard_normal(30)
    for k in range(12):
        a.step(z[k])
    assert np.shares_memory(a.target_filter.count, a._buf)
    b = rc.RCAC(2, SwitchingFilter([1.0, 0.3], [0.8, -0.2], 5), integrator=True)
    b.set_state_vector(a.state_vector())
    c, d = pickle.loads(pickle.dumps(a)), copy.deepcopy(a)
    for other in (c, d):
        assert np.shares_memory(other.target_filter.z_sum, other._buf)
    for k in range(12, 30):
        ua = a.step(z[k])
        for other in (b, c, d):
            np.testing.assert_array_equal(other.step(z[k]), ua)
    np.testing.assert_array_equal(a.Nf_current, b.Nf_current)
    assert a.target_filter.count[0] == 30


def test_adaptive_filter_whole_run_equals_streaming(rng):
    """simulate takes the streaming loop for an adaptive filter; the result is the same."""
    G = rc.systems.mp_siso()
    Nf = rc.markov_parameters(G, 2)
    ctl = rc.RCAC(3, SwitchingFilter(Nf, 1.1 * Nf, 50), integrator=True)
    res = rc.simulate(G, ctl, np.ones(200))
    ref = rc.RCAC(3, SwitchingFilter(Nf, 1.1 * Nf, 50), integrator=True)
    x = np.zeros(2)
    A, B, C = (np.asarray(M) for M in (G.A, G.B, G.C))
    for k in range(200):
        u = ref.step(C @ x - 1.0)
        x = A @ x + B @ u
    np.testing.assert_allclose(res.u[-1], u, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="`fast`"):
        rc.simulate(G, ctl, np.ones(10), fast=True)


def _make():
    return rc.RCAC(2, SwitchingFilter([1.0, -0.4], [0.9, -0.3], 6), integrator=True, Ru=0.05)


def _stream():
    return [dict(z=np.array([np.sin(0.4 * k)])) for k in range(25)]


test_protocol = protocol_suite({"RCAC-adaptive-filter": (_make, _stream)})
