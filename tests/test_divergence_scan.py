"""`first_divergence`: the compiled scan agrees with a plain NumPy scan of the records."""

import numpy as np
import pytest

from retrocost._divergence import first_divergence


def _numpy_first(arrays, stop, bound):
    """Independent reference: the first row with a non-finite or too-large entry."""
    first = None
    for a in arrays:
        a = np.asarray(a, dtype=float)[:stop]
        bad = [i for i in range(a.shape[0])
               if not (np.all(np.isfinite(a[i])) and np.all(np.abs(a[i]) <= bound))]
        if bad and (first is None or bad[0] < first):
            first = bad[0]
    return first


@pytest.mark.parametrize("seed", range(40))
def test_scan_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    arrays = [rng.standard_normal((n, int(rng.integers(1, 5)))) for _ in range(3)]
    arrays.append(rng.standard_normal((n, 2, 2)))             # a 3-D record (theta of MIMO)
    for a in arrays:
        for _ in range(int(rng.integers(0, 3))):
            idx = tuple(int(rng.integers(0, s)) for s in a.shape)
            a[idx] = rng.choice([np.nan, np.inf, -np.inf, 1e20, -3.0])
    stop = int(rng.integers(0, n + 1)) if seed % 3 else None
    bound = 1e10
    assert first_divergence(*arrays, stop=stop, bound=bound) == _numpy_first(arrays, stop, bound)


def test_scan_skips_empty_and_none():
    assert first_divergence(None, np.zeros((0, 3)), np.ones((5, 0)), np.ones((4, 2))) is None
    a = np.ones((6, 2))
    a[4, 1] = np.nan
    assert first_divergence(a, np.ones((6, 0))) == 4
    assert first_divergence(a, stop=4) is None
