"""Detecting and reporting divergence of a whole run (``diverged_at``).

A run diverges at the first sample whose recorded signals or state hold a
non-finite entry or one larger than the run's bound in magnitude,

    bound = min(DIVERGENCE_BOUND, RUN_GROWTH * (1 + max |data|)),

with data the records and initial state the run was given (command,
disturbance, noise, measurements, x0) and `DIVERGENCE_BOUND` = 1e100,
`RUN_GROWTH` = 1e12 (`retrocost.errors`). Whole-run helpers (`simulate`, `CorrectedModel.run` and the methods
built on it, the batches, `monte_carlo`) then

- stop the run there and set the result's ``diverged_at`` to that sample
  (None for a run that did not diverge);
- leave the rows of every array from that sample on NaN (the arrays keep
  their length, so ``time`` still indexes them: no 1e300 garbage, no
  truncated records);
- issue one `DivergenceWarning` naming the sample.
"""

from __future__ import annotations

import warnings

import numpy as np

from .core._kernels import NUMBA_ENABLED, first_bad_row
from .errors import DIVERGENCE_BOUND, RUN_GROWTH, DivergenceError, DivergenceWarning

__all__ = ["run_bound", "is_diverged", "first_divergence", "blank_from", "warn_diverged",
           "divergence_error", "DivergenceError", "DIVERGENCE_BOUND"]


def run_bound(*data) -> float:
    """min(DIVERGENCE_BOUND, RUN_GROWTH (1 + max |entry|)) over the given arrays (None skipped)."""
    scale = 0.0
    for a in data:
        if a is not None and np.size(a):
            scale = max(scale, float(np.max(np.abs(a))))
    return min(DIVERGENCE_BOUND, RUN_GROWTH * (1.0 + scale))


def is_diverged(a, bound: float = DIVERGENCE_BOUND) -> bool:
    """True if `a` has a non-finite entry or one with |a| > `bound`."""
    a = np.asarray(a)
    if a.size == 0:
        return False
    with np.errstate(invalid="ignore"):
        m = np.max(np.abs(a))
    return not (m <= bound)                   # NaN compares False


def first_divergence(*arrays, stop: int | None = None,
                     bound: float = DIVERGENCE_BOUND) -> int | None:
    """First row index (time is axis 0) at which any of `arrays` diverges, or None.

    Arrays with no rows (or None) are skipped; only rows before `stop` are looked at.
    """
    first = None
    for a in arrays:
        if a is None or np.ndim(a) == 0 or np.shape(a)[0] == 0:
            continue
        a = np.asarray(a)
        if stop is not None:
            a = a[:stop]
        if a.shape[0] == 0:
            continue
        rows = a.reshape(a.shape[0], -1)
        if NUMBA_ENABLED and rows.dtype == np.float64 and rows.shape[1]:
            i = first_bad_row(rows, float(bound))      # one compiled pass, no temporaries
            if i >= 0 and (first is None or i < first):
                first = int(i)
            continue
        with np.errstate(invalid="ignore"):
            bad = ~(np.abs(rows) <= bound).all(axis=1) if rows.shape[1] else \
                np.zeros(rows.shape[0], dtype=bool)
        idx = np.flatnonzero(bad)
        if idx.size and (first is None or idx[0] < first):
            first = int(idx[0])
    return first


def blank_from(k: int | None, *arrays) -> None:
    """Set rows k: of each array (axis 0 is time) to NaN, in place (no-op for k None)."""
    if k is None:
        return
    for a in arrays:
        if a is not None and np.ndim(a) >= 1 and np.shape(a)[0] > k:
            a[k:] = np.nan


def warn_diverged(owner: str, k: int, bound: float, what: str = "its signals or state", *,
                  hint: str = "", stacklevel=3):
    """Issue the `DivergenceWarning` of a run that diverged at sample `k` (`hint`: what to try)."""
    warnings.warn(DivergenceWarning(
        f"{owner}: the run diverged at sample {k} ({what} became non-finite or exceeded "
        f"{bound:.3g}); the result's diverged_at = {k} and its rows from sample {k} on "
        f"are NaN.{' ' + hint if hint else ''}"), stacklevel=stacklevel)


def divergence_error(owner: str, what: str, step: int) -> DivergenceError:
    """The `DivergenceError` of a streaming step whose own output or state diverged."""
    return DivergenceError(f"{owner}: {what} became non-finite or exceeded "
                           f"{DIVERGENCE_BOUND:.0e} at step {step}; reset() or set_state() "
                           f"to continue.", step=step, what=what)
