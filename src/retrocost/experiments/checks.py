"""Checks: the target each headline metric of an experiment is held to.

An experiment returns its checks beside its metrics (``Outcome(checks=[...])``);
the runner evaluates them against the metrics it just measured and writes
``checks.json``, a list of objects

    {"metric", "op", "target", "tolerance" (op "within" only), "unit", "source", "passed"}

``passed`` is always computed here from the metric, never written by hand.
Sources say where a target comes from, in one of three forms:
``"dissertation Fig. 2.3"`` (a value the dissertation gives),
``"reconstructed: criterion of this library"`` (a commitment of retrocost),
``"published benchmark result"`` (a figure from the literature, with its citation).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

__all__ = ["Check", "OPS", "evaluate_checks", "CheckError"]

#: The comparisons a check may use: metric OP target.
OPS = ("<=", "<", ">=", ">", "within")


class CheckError(ValueError):
    """A check is malformed or names a metric the experiment did not return."""


@dataclass(frozen=True)
class Check:
    """One target for one metric.

    Parameters
    ----------
    metric : str
        A key of the experiment's metrics.
    op : {"<=", "<", ">=", ">", "within"}
        ``metric op target``; ``"within"`` means ``|metric - target| <= tolerance``.
    target : float
        The value the metric is held to.
    tolerance : float, optional
        Required for (and only for) ``op="within"``; absolute, in the metric's unit.
    unit : str
        Unit of metric and target ("mV", "s", "" for a ratio, "% of the command"...).
    source : str
        Where the target comes from (see the module docstring).
    """

    metric: str
    op: str
    target: float
    tolerance: float | None = None
    unit: str = ""
    source: str = "reconstructed: criterion of this library"

    def __post_init__(self):
        if not isinstance(self.metric, str) or not self.metric:
            raise CheckError(f"Check: `metric` must be a nonempty string; got {self.metric!r}.")
        if self.op not in OPS:
            raise CheckError(f"Check({self.metric!r}): `op` must be one of {', '.join(OPS)}; "
                             f"got {self.op!r}.")
        if not _finite(self.target):
            raise CheckError(f"Check({self.metric!r}): `target` must be a finite number; "
                             f"got {self.target!r}.")
        if self.op == "within":
            if not _finite(self.tolerance) or self.tolerance < 0:
                raise CheckError(f"Check({self.metric!r}): op 'within' needs a finite "
                                 f"`tolerance` >= 0; got {self.tolerance!r}.")
        elif self.tolerance is not None:
            raise CheckError(f"Check({self.metric!r}): `tolerance` is only for op 'within'; "
                             f"got {self.tolerance!r} with op {self.op!r}.")

    def passes(self, value: float) -> bool:
        """True if the measured `value` meets the target."""
        t = float(self.target)
        if self.op == "<=":
            return value <= t
        if self.op == "<":
            return value < t
        if self.op == ">=":
            return value >= t
        if self.op == ">":
            return value > t
        return abs(value - t) <= float(self.tolerance)

    def to_json(self, value: float) -> dict:
        """The checks.json object for a measured `value`."""
        out = {"metric": self.metric, "op": self.op, "target": float(self.target)}
        if self.op == "within":
            out["tolerance"] = float(self.tolerance)
        out.update(unit=self.unit, source=self.source, measured=float(value),
                   passed=bool(self.passes(value)))
        return out


def evaluate_checks(name: str, checks, metrics: dict) -> list[dict]:
    """Evaluate `checks` against `metrics`; the list written to checks.json."""
    if checks is None:
        return []
    out = []
    for c in checks:
        if not isinstance(c, Check):
            raise CheckError(f"{name}: checks must be Check objects; got {type(c).__name__}")
        if c.metric not in metrics:
            raise CheckError(f"{name}: check on {c.metric!r}, which is not a metric "
                             f"(metrics: {', '.join(sorted(metrics))})")
        out.append(c.to_json(metrics[c.metric]))
    return out


def _finite(x) -> bool:
    return (isinstance(x, numbers.Real) and not isinstance(x, bool)
            and math.isfinite(float(x)))
