"""Property test: the engine's recursive update is the batch minimizer of J_k, always.

Hypothesis draws the sizes (lz, lu, ly), the filter length nf, the order nc, k0,
the integrator, the weights (Rz, Ru, Rtheta; Ru may be zero or singular), the
forgetting factor, the hold, the forgetting scheme ("constant" or "bounded"),
saturation of the applied control and the data; at every step theta must equal
the minimizer of the cumulative cost J_k built by a dense solve from its
definition (`_helpers.batch_theta_weighted`), to rounding (100 eps cond(H)).

With the per-step forgetting factors lam_k the engine reports (lam for
"constant", in [lam, 1] for "bounded"; 1 on steps without an update), the
weight of the term of sample i is lam_(i+2) ... lam_k and that of the prior
lam_1 ... lam_k. The number of examples is bounded (about 30 s on one core).
"""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import retrocost as rc
from _helpers import (Phi_reference, assert_close_to_rounding, batch_theta_weighted,
                      phi_reference, random_spd)

NSTEPS = 24


configs = st.fixed_dictionaries({
    "lz": st.integers(1, 2), "lu": st.integers(1, 2), "ly": st.integers(1, 2),
    "nf": st.integers(1, 3), "nc": st.integers(1, 2), "k0": st.sampled_from([0, 1]),
    "integrator": st.booleans(),
    "Ru": st.sampled_from(["zero", "scalar", "matrix", "singular"]),
    "weights": st.sampled_from(["scalar", "matrix"]),
    "lam": st.floats(0.8, 1.0),
    "hold": st.integers(0, 4),
    "forgetting": st.sampled_from(["constant", "bounded"]),
    "saturate": st.booleans(),
    "seed": st.integers(0, 2 ** 32 - 1),
})


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs)
def test_rls_is_the_batch_minimizer(cfg):
    rng = np.random.default_rng(cfg["seed"])
    lz, lu, ly, nf, nc = cfg["lz"], cfg["lu"], cfg["ly"], cfg["nf"], cfg["nc"]
    k0, integ, hold = cfg["k0"], cfg["integrator"], cfg["hold"]
    lt = lu * (nc * (lu + ly) + (lz if integ else 0))
    Nf = rng.standard_normal((nf, lz, lu))
    if cfg["weights"] == "scalar":
        rz, rt = float(rng.uniform(0.5, 2.0)), float(rng.uniform(0.2, 3.0))
        Rz, Rtheta, kw = rz * np.eye(lz), rt * np.eye(lt), dict(Rz=rz, Rtheta=rt)
    else:
        Rz, Rtheta = random_spd(rng, lz), random_spd(rng, lt)
        kw = dict(Rz=Rz, Rtheta=Rtheta)
    if cfg["Ru"] == "zero":
        Ru = np.zeros((lu, lu))
    elif cfg["Ru"] == "scalar":
        Ru = float(rng.uniform(0.05, 0.5)) * np.eye(lu)
    elif cfg["Ru"] == "matrix":
        Ru = random_spd(rng, lu, 0.3)
    else:                                          # positive semidefinite, rank 1
        v = rng.standard_normal(lu)
        Ru = 0.3 * np.outer(v, v)
    theta0 = 0.1 * rng.standard_normal(lt)
    extra = {}
    if cfg["forgetting"] == "bounded":
        extra = dict(forgetting="bounded",
                     trace_max=float(rng.uniform(1.0, 2.0)) * np.trace(np.linalg.inv(Rtheta)))
    ctl = rc.RCAC(nc, Nf, ly=ly, k0=k0, integrator=integ, Ru=Ru, lam=cfg["lam"], hold=hold,
                  theta0=theta0, **kw, **extra)
    assert ctl.ltheta == lt
    # excitation that switches off and on, so bounded forgetting visits both regimes
    scale = rng.choice([0.0, 1e-3, 1.0], size=NSTEPS, p=[0.3, 0.2, 0.5])
    z = scale[:, None] * rng.standard_normal((NSTEPS, lz))
    y = rng.standard_normal((NSTEPS, ly)) if ly != lz else z
    u = np.zeros((NSTEPS, lu))
    ua = np.zeros((NSTEPS, lu))
    thetas = np.zeros((NSTEPS, lt))
    lams = np.zeros(NSTEPS)
    for k in range(NSTEPS):
        args = {}
        if ly != lz:
            args["y"] = y[k]
        if cfg["saturate"] and k > 0:
            args["u_applied"] = ua[k - 1]
        u[k] = ctl.step(z[k], **args)
        ua[k] = np.clip(u[k], -0.2, 0.2) if cfg["saturate"] else u[k]
        thetas[k] = ctl.theta
        lams[k] = ctl.lam_k
        if cfg["forgetting"] == "bounded":
            assert np.trace(ctl.P) <= extra["trace_max"] * (1 + 1e-10)
    if cfg["forgetting"] == "constant":
        np.testing.assert_array_equal(lams[hold:], cfg["lam"])
    np.testing.assert_array_equal(lams[:hold], 1.0)
    Phis = np.array([Phi_reference(phi_reference(k, u, y, z, nc, k0, integ), lu)
                     for k in range(NSTEPS)])
    for k in range(1, NSTEPS + 1):
        if k <= hold:
            np.testing.assert_array_equal(thetas[k - 1], theta0)
            continue
        expected, cond = batch_theta_weighted(Nf, Phis, z, ua, Rz, Ru, Rtheta, theta0, lams,
                                              k, hold)
        assert_close_to_rounding(thetas[k - 1], expected, cond, f"step {k} of {cfg}")
    for k in range(NSTEPS):                       # u(k) = Phi(k) theta(k)
        np.testing.assert_allclose(u[k], Phis[k] @ thetas[k], rtol=1e-10, atol=1e-12)
