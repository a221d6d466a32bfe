"""Errors and warnings shared by the whole library, and the divergence bound.

- `DivergenceError`: a streaming ``step()`` whose own output or state became
  non-finite (or exceeded `DIVERGENCE_BOUND`). It names the step, never an
  argument the caller did not pass.
- `DivergenceWarning`: a whole run (``simulate``, ``run``, batches, Monte Carlo)
  that diverged; the result carries ``diverged_at`` and its arrays stop there.
- `DIVERGENCE_BOUND`: a signal or state entry larger than this in magnitude
  counts as diverged (well below float overflow, far above any physical signal
  of the library's examples).
"""

from __future__ import annotations

__all__ = ["DIVERGENCE_BOUND", "DivergenceError", "DivergenceWarning"]

#: |value| above this counts as divergence (finite values beyond it overflow
#: within a few more products of the RLS update).
DIVERGENCE_BOUND = 1e100


class DivergenceError(ArithmeticError):
    """The object's own output or state became non-finite or exceeded the bound.

    Attributes
    ----------
    step : int
        The (0-based) step at which it happened: the call that raised.
    what : str
        Which quantity diverged (e.g. "output u", "theta", "P", "model state xhat").
    """

    def __init__(self, message: str, *, step: int, what: str):
        super().__init__(message)
        self.step = int(step)
        self.what = str(what)


class DivergenceWarning(RuntimeWarning):
    """A whole run diverged at ``diverged_at``; the arrays stop there."""
