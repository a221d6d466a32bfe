"""Regression bars that follow measured values (tests/test_experiments_*.py).

Each experiment test compares a metric of the quick form with the value
measured when the bar was set (given beside it): ``below`` fails a metric that
grew by more than `factor` (2.5x by default, so a 3x regression fails), with
a floor for values at rounding level; ``band`` fails one that moved by more
than `factor` either way (for metrics that report a fact rather than an
error, e.g. the error of a deliberately mismatched fit).
"""

from __future__ import annotations

import math

FACTOR = 2.5


def below(metrics: dict, key: str, measured: float, *, factor: float = FACTOR,
          floor: float = 0.0) -> None:
    value = metrics[key]
    bar = max(factor * measured, floor)
    assert math.isfinite(value) and value <= bar, (
        f"{key} = {value:.4g} exceeds {bar:.4g} ({factor}x the measured {measured:.4g})")


def above(metrics: dict, key: str, measured: float, *, factor: float = FACTOR) -> None:
    value = metrics[key]
    bar = measured / factor
    assert math.isfinite(value) and value >= bar, (
        f"{key} = {value:.4g} is below {bar:.4g} (the measured {measured:.4g} / {factor})")


def band(metrics: dict, key: str, measured: float, *, factor: float = FACTOR) -> None:
    below(metrics, key, measured, factor=factor)
    above(metrics, key, measured, factor=factor)
