"""The streaming-protocol checks, reusable by every test module.

Usage in a test module::

    from protocol import protocol_suite
    test_protocol = protocol_suite({
        "MyEstimator": (lambda: MyEstimator(...),            # a fresh object
                        lambda: [dict(y=...), ...]),         # keyword dicts for step()
    })

Each case is checked for: reset == fresh object; pickle and deepcopy continue
bit-identically; get_state/set_state round trip; a rejected set_state (missing
key, NaN) changes nothing; the packed state vector (state_vector /
set_state_vector into a fresh object continues bit-identically; a wrong length
or NaN is rejected and changes nothing); clone; step() does not mutate its
inputs and returns a copy; NaN input raises ValueError and leaves the state
unchanged; an informative one-line repr. Streams need >= 20 samples.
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


def check_state_round_trip(make, stream):
    s = stream()
    a = make()
    _run(a, s[:8])
    saved = a.get_state()
    first = _run(a, s[8:])
    a.set_state(saved)
    np.testing.assert_array_equal(_run(a, s[8:]), first)


def check_set_state_rejects(make, stream):
    """A state with a missing key or a NaN is refused, and nothing changes."""
    s = stream()
    a = make()
    _run(a, s[:8])
    saved = a.get_state()
    before = a.state_vector()
    if not saved:
        return
    missing = dict(saved)
    missing.pop(next(iter(missing)))
    with pytest.raises(ValueError):
        a.set_state(missing)
    np.testing.assert_array_equal(a.state_vector(), before)
    path = _first_float_array(saved)
    if path is not None:
        bad = copy.deepcopy(saved)
        leaf = bad
        for key in path[:-1]:
            leaf = leaf[key]
        leaf[path[-1]] = np.full_like(leaf[path[-1]], np.nan)
        with pytest.raises(ValueError, match="finite"):
            a.set_state(bad)
        np.testing.assert_array_equal(a.state_vector(), before)
    a.set_state(saved)
    np.testing.assert_array_equal(a.state_vector(), before)


def _first_float_array(state, path=()):
    for k, v in state.items():
        if isinstance(v, dict):
            found = _first_float_array(v, path + (k,))
            if found is not None:
                return found
        elif isinstance(v, np.ndarray) and v.dtype.kind == "f" and v.size:
            return path + (k,)
    return None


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


CHECKS = [check_reset, check_pickle, check_state_round_trip, check_set_state_rejects,
          check_state_vector, check_state_vector_rejects, check_clone,
          check_inputs_not_mutated, check_nan_leaves_state, check_repr]


def protocol_suite(cases: dict):
    """One parametrized test running every check on every case."""
    params = [pytest.param(make, stream, check, id=f"{name}-{check.__name__[6:]}")
              for name, (make, stream) in cases.items() for check in CHECKS]

    @pytest.mark.parametrize("make, stream, check", params)
    def test_protocol(make, stream, check):
        check(make, stream)

    return test_protocol
