"""The shipped Silverbox records: exact bytes, standard splits, package data."""

import gzip
import hashlib
from importlib import resources

import numpy as np
import pytest

import retrocost as rc
from retrocost.datasets.silverbox import FS, SHA256, SPLITS


@pytest.mark.parametrize("name", sorted(SHA256))
def test_files_decompress_to_the_original_csv(name):
    raw = resources.files("retrocost.datasets").joinpath("data", "silverbox", f"{name}.csv.gz")
    data = gzip.decompress(raw.read_bytes())
    assert hashlib.sha256(data).hexdigest() == SHA256[name]
    assert data.startswith(b'"')


def test_standard_splits():
    d = rc.datasets.silverbox()
    assert d.u.shape == d.y.shape == (131072,)
    assert d.fs == FS == 1e7 / 2 ** 14 and d.dt == pytest.approx(1.6384e-3)
    assert d.estimation.u.shape == (105712 - 40650,)
    assert d["test_arrow_full"].u.shape == (40575 - 100,)
    assert d.test_arrow_no_extrapolation.y.shape == (32000,)
    for name, s in SPLITS.items():
        np.testing.assert_array_equal(d[name].y, d.y[s])
        assert d[name].start == s.start
    # the values of the first line of the CSV, exactly
    assert d.u[0] == 0.0057756 and d.y[0] == 0.0093978
    # the estimation data never overlap the test records
    assert SPLITS["estimation"].start >= SPLITS["test_arrow_full"].stop
    assert SPLITS["estimation"].stop <= SPLITS["test_multisine"].start
    assert "Wigren" in d.citation and d.init_window == 50
    with pytest.raises(ValueError, match="`split`"):
        d["validation"]


def test_second_record_and_bad_name():
    s = rc.datasets.silverbox("Schroeder80mV")
    assert s.u[0] == 0.005885 and s.y[0] == 0.033315
    assert s.estimation.u.size + s.test.u.size == 131072
    with pytest.raises(ValueError, match="`record`"):
        rc.datasets.silverbox("WienerHammerBenchmark")
