"""The streaming-protocol checks, reusable by every test module.

Usage in a test module::

    from protocol import protocol_suite
    test_protocol = protocol_suite({
        "MyEstimator": (lambda: MyEstimator(...),            # a fresh object
                        lambda: [dict(y=...), ...]),         # keyword dicts for step()
    })

Each case is checked for: reset == fresh object; pickle and deepcopy continue
bit-identically; get_state/set_state round trip, also into a fresh object;
corrupted states (missing key, wrong shape, NaN, k < 0) refused without any
change; the packed state vector (state_vector / set_state_vector into a fresh
object continues bit-identically; a wrong length or NaN is rejected and
changes nothing); clone; step() does not mutate its inputs and returns a copy;
NaN input raises ValueError and leaves the state unchanged; an informative
one-line repr. Streams need >= 20 samples.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest


def _run(obj, stream):
    return np.array([np.asarray(obj.step(**copy.deepcopy(kw))) for kw in stream])


def _arrays(state):
    out = {}
    for k, v in state.items():
        if isinstance(v, dict):
            out.update({f"{k}.{a}": b for a, b in _arrays(v).items()})
        elif isinstance(v, np.ndarray):
            out[k] = v
    return out


def check_reset(make, stream):
    s = stream()
    a = make()
    _run(a, s)
    a.reset()
    np.testing.assert_array_equal(_run(a, s), _run(make(), s))


def check_pickle(make, stream):
    s = stream()
    a = make()
    _run(a, s[:10])
    b = pickle.loads(pickle.dumps(a))
    c = copy.deepcopy(a)
    ra = _run(a, s[10:])
    np.testing.assert_array_equal(ra, _run(b, s[10:]))
    np.testing.assert_array_equal(ra, _run(c, s[10:]))


def check_pickle_keeps_settings(make, stream):
    """pickle and deepcopy keep each setting's type (python-control systems stay themselves)."""
    import control as ct
    a = make()
    _run(a, stream()[:5])
    params = a.get_params()
    for b in (pickle.loads(pickle.dumps(a)), copy.deepcopy(a)):
        other = b.get_params()
        assert other.keys() == params.keys()
        for k, v in params.items():
            assert type(other[k]) is type(v), f"{k}: {type(v).__name__} -> {type(other[k]).__name__}"
            if isinstance(v, ct.StateSpace):
                for M in ("A", "B", "C", "D"):
                    np.testing.assert_array_equal(getattr(other[k], M), getattr(v, M))
                assert other[k].dt == v.dt and other[k].input_labels == v.input_labels


def check_state_round_trip(make, stream):
    s = stream()
    a = make()
    _run(a, s[:8])
    saved = a.get_state()
    first = _run(a, s[8:])
    a.set_state(saved)
    np.testing.assert_array_equal(_run(a, s[8:]), first)


def check_state_into_fresh(make, stream):
    """A fresh object given another's state continues exactly like it (no aliasing)."""
    s = stream()
    a = make()
    _run(a, s[:8])
    b = make()
    b.set_state(a.get_state())
    np.testing.assert_array_equal(_run(b, s[8:]), _run(a, s[8:]))


def _corruptions(state):
    """(description, corrupted copy) pairs of a saved state: each must be refused."""
    out = []
    flat = [(k, v) for k, v in state.items() if isinstance(v, np.ndarray) and v.size]
    key0 = next(iter(state))
    missing = copy.deepcopy(state)
    del missing[key0]
    out.append((f"missing {key0}", missing))
    if flat:
        k, v = flat[0]
        bad = copy.deepcopy(state)
        bad[k] = np.zeros(v.shape + (2,))
        out.append((f"{k} wrongly shaped", bad))
        bad = copy.deepcopy(state)
        bad[k] = np.full(v.shape, np.nan)
        out.append((f"{k} NaN", bad))
    if "k" in state:
        bad = copy.deepcopy(state)
        bad["k"] = -5
        out.append(("k = -5", bad))
    child = next((k for k, v in state.items() if isinstance(v, dict)), None)
    if child is not None:
        for what, c in _corruptions(state[child])[:2]:
            bad = copy.deepcopy(state)
            bad[child] = c
            out.append((f"{child}: {what}", bad))
    return out


def check_bad_state_refused(make, stream):
    """A corrupted state is refused with a ValueError/TypeError, and nothing changes."""
    s = stream()
    a = make()
    _run(a, s[:10])
    saved = _arrays(a.get_state())
    for what, bad in _corruptions(a.get_state()):
        with pytest.raises((ValueError, TypeError)):
            a.set_state(bad)
        after = _arrays(a.get_state())
        for k, v in saved.items():
            np.testing.assert_array_equal(after[k], v, err_msg=f"{what}: {k} changed")


def check_state_vector(make, stream):
    """set_state_vector(a.state_vector()) on a fresh object: both continue bit-identically."""
    s = stream()
    a = make()
    _run(a, s[:10])
    v = a.state_vector()
    assert v.dtype == np.float64 and v.shape == (a.state_size,)
    b = make()
    assert b.state_size == a.state_size
    b.set_state_vector(v)
    np.testing.assert_array_equal(b.state_vector(), v)
    v[...] = 1e9                               # a copy: changing it changes neither object
    np.testing.assert_array_equal(_run(a, s[10:]), _run(b, s[10:]))
    np.testing.assert_array_equal(a.state_vector(), b.state_vector())


def check_state_vector_rejects(make, stream):
    """Wrong length, NaN or a string: an error, and the state is unchanged."""
    a = make()
    _run(a, stream()[:6])
    before = a.state_vector()
    bads = [np.append(before, 0.0), "x"]
    if before.size:
        bads.append(np.full_like(before, np.nan))
    for bad in bads:
        with pytest.raises((ValueError, TypeError)):
            a.set_state_vector(bad)
        np.testing.assert_array_equal(a.state_vector(), before)


def check_clone(make, stream):
    s = stream()
    a = make()
    _run(a, s[:5])
    np.testing.assert_array_equal(_run(a.clone(), s), _run(make(), s))


def check_inputs_not_mutated(make, stream):
    a = make()
    for kw in stream()[:10]:
        before = copy.deepcopy(kw)
        out = a.step(**kw)
        for k in kw:
            np.testing.assert_array_equal(kw[k], before[k])
        np.asarray(out)[...] = 1e9          # the returned array must be a copy
    assert not any(np.any(v == 1e9) for v in _arrays(a.get_state()).values())


def check_nan_leaves_state(make, stream):
    a = make()
    s = stream()
    _run(a, s[:10])
    saved = _arrays(a.get_state())
    bad = copy.deepcopy(s[10])
    first = next(iter(bad))
    bad[first] = np.full_like(np.atleast_1d(np.asarray(bad[first], dtype=float)), np.nan)
    with pytest.raises(ValueError, match="finite"):
        a.step(**bad)
    after = _arrays(a.get_state())
    for k, v in saved.items():
        np.testing.assert_array_equal(after[k], v, err_msg=k)


def check_repr(make, stream):
    text = repr(make())
    assert type(make()).__name__ in text
    assert "\n" not in text and len(text) < 400, text


CHECKS = [check_reset, check_pickle, check_pickle_keeps_settings, check_state_round_trip,
          check_state_into_fresh, check_bad_state_refused, check_state_vector,
          check_state_vector_rejects, check_clone,
          check_inputs_not_mutated, check_nan_leaves_state, check_repr]


def protocol_suite(cases: dict):
    """One parametrized test running every check on every case."""
    params = [pytest.param(make, stream, check, id=f"{name}-{check.__name__[6:]}")
              for name, (make, stream) in cases.items() for check in CHECKS]

    @pytest.mark.parametrize("make, stream, check", params)
    def test_protocol(make, stream, check):
        check(make, stream)

    return test_protocol
