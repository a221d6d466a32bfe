"""The shared runner: folders, seeds, metrics.json, figures, timing."""

from __future__ import annotations

import json
import math
import numbers
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import Context, Outcome, get
from .checks import evaluate_checks

__all__ = ["ExperimentError", "RunRecord", "run_experiment", "check_metrics"]


class ExperimentError(RuntimeError):
    """An experiment returned something the runner cannot write."""


@dataclass
class RunRecord:
    """What one run wrote; read back by the report."""

    name: str
    title: str
    chapter: str
    source: str
    metrics: dict
    figures: list
    notes: str
    seconds: float
    quick: bool
    seed: int
    error: str | None = None
    extra: dict = field(default_factory=dict)
    checks: list = field(default_factory=list)

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in ("name", "title", "chapter", "source", "figures",
                                               "notes", "seconds", "quick", "seed", "error",
                                               "checks")}


def check_metrics(name: str, metrics) -> dict:
    """Metrics must be a flat dict of str -> finite real number."""
    if not isinstance(metrics, dict):
        raise ExperimentError(f"{name}: metrics must be a dict, got {type(metrics).__name__}")
    clean = {}
    for key, value in metrics.items():
        if not isinstance(key, str):
            raise ExperimentError(f"{name}: metric key {key!r} is not a string")
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ExperimentError(f"{name}: metric {key!r} is not a number ({value!r})")
        value = float(value) if not isinstance(value, numbers.Integral) else int(value)
        if not math.isfinite(value):
            raise ExperimentError(f"{name}: metric {key!r} is not finite ({value})")
        clean[key] = value
    return clean


def run_experiment(name: str, out, *, quick: bool = False, seed: int = 0,
                   options: dict | None = None, progress=None) -> RunRecord:
    """Run experiment `name`; write ``out/name/metrics.json``, ``checks.json`` and PNG figures.

    Returns the `RunRecord` (also written as ``out/name/run.json``). Raises
    `KeyError` for an unknown name and `ExperimentError` for bad metrics;
    exceptions of the experiment itself propagate.
    """
    exp = get(name)
    folder = Path(out) / name
    folder.mkdir(parents=True, exist_ok=True)
    ctx = Context(seed=seed, quick=quick, options=dict(options or {}), progress=progress,
                  cache_dir=Path(out) / "_cache")
    t0 = time.perf_counter()
    outcome = exp(ctx)
    seconds = time.perf_counter() - t0
    if not isinstance(outcome, Outcome):
        raise ExperimentError(f"{name}: run() must return an Outcome")
    metrics = check_metrics(name, outcome.metrics)
    checks = evaluate_checks(name, outcome.checks, metrics)
    for old in folder.glob("*.png"):
        old.unlink()
    figures = []
    for fig_name, fig in outcome.figures.items():
        path = folder / f"{fig_name}.png"
        fig.savefig(path, dpi=110)
        figures.append(path.name)
        _close(fig)
    with open(folder / "metrics.json", "w") as fh:
        json.dump(metrics, fh, indent=2, sort_keys=True, allow_nan=False)
        fh.write("\n")
    with open(folder / "checks.json", "w") as fh:
        json.dump(checks, fh, indent=2, allow_nan=False)
        fh.write("\n")
    record = RunRecord(name=name, title=exp.title, chapter=exp.chapter, source=exp.source,
                       metrics=metrics, figures=figures, notes=outcome.notes,
                       seconds=round(seconds, 3), quick=quick, seed=seed, checks=checks)
    with open(folder / "run.json", "w") as fh:
        json.dump(record.to_json(), fh, indent=2)
        fh.write("\n")
    return record


def _close(fig) -> None:
    """Release a figure whether or not it came from pyplot."""
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None and plt.fignum_exists(getattr(fig, "number", -1)):
        plt.close(fig)
