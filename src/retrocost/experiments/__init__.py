"""Experiments: one small declarative module per chapter group.

An experiment is a function ``run(ctx) -> Outcome`` registered with
`experiment`. It builds its system and method, runs them, and returns metrics
(a flat dict of str -> finite number) and figures; the shared runner
(`retrocost.experiments.runner`) owns the output folder, the seed, ``--quick``,
``metrics.json``, the PNGs and the report. No experiment writes files itself.

Modules in this package are discovered automatically: adding
``retrocost/experiments/ch05_thermosphere.py`` with decorated functions is all
it takes for ``retrocost list`` to show them.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .checks import Check

__all__ = ["Context", "Outcome", "Check", "Experiment", "experiment", "registry", "get"]


@dataclass
class Context:
    """What the runner hands an experiment.

    Attributes
    ----------
    seed : int
        Base seed; `rng` is ``np.random.default_rng(seed)``.
    quick : bool
        Short run for CI and ``make demo``.
    options : dict
        Extra command-line options (``runs``, ``workers``, ``scheduler``), only
        those given.
    progress : callable or None
        ``progress(done, total)`` for long inner loops (Monte Carlo).
    cache_dir : pathlib.Path or None
        A folder for data worth keeping between runs (e.g. PyBaMM truth
        solutions), under the output folder (``<out>/_cache``); None when the
        experiment is called directly. Only caches go there, never results.
    """

    seed: int = 0
    quick: bool = False
    options: dict = field(default_factory=dict)
    progress: Callable[[int, int], None] | None = None
    cache_dir: Path | None = None

    def __post_init__(self):
        self.rng = np.random.default_rng(self.seed)

    def nsteps(self, full: int, quick: int) -> int:
        """`quick` samples in quick mode, `full` otherwise."""
        return quick if self.quick else full

    def option(self, name: str, default: Any = None) -> Any:
        """A command-line option, or `default` when it was not given."""
        value = self.options.get(name)
        return default if value is None else value

    def report_progress(self, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(done, total)


@dataclass
class Outcome:
    """What an experiment returns.

    Attributes
    ----------
    metrics : dict of str -> float
        Flat and finite; written to ``metrics.json``.
    figures : dict of str -> matplotlib Figure
        Saved as ``<name>.png``.
    notes : str
        A short paragraph shown in the report (settings, caveats).
    checks : list of Check
        The targets of the headline metrics (`retrocost.experiments.checks`);
        the runner evaluates them and writes ``checks.json``.
    """

    metrics: dict
    figures: dict = field(default_factory=dict)
    notes: str = ""
    checks: list = field(default_factory=list)


@dataclass(frozen=True)
class Experiment:
    """A registered experiment (see `experiment`)."""

    name: str
    func: Callable[[Context], Outcome]
    chapter: str
    title: str
    source: str
    order: int

    def __call__(self, ctx: Context) -> Outcome:
        return self.func(ctx)


_REGISTRY: dict[str, Experiment] = {}
_LOADED = False


def experiment(name: str, *, chapter: str, title: str, source: str = "reconstructed"):
    """Register ``run(ctx) -> Outcome`` under `name` (the CLI name).

    Parameters
    ----------
    name : str
        Unique CLI name, lowercase with dashes (``rcac-siso-mp``).
    chapter : str
        Dissertation chapter, e.g. ``"IX"``; orders the report.
    title : str
        One line for the report.
    source : str
        Where the settings come from: ``"seed ch. II, Example 2.4.1"``,
        ``"caption of Fig. 9.4"``, ``"reconstructed"``...
    """

    def register(func):
        if name in _REGISTRY and _REGISTRY[name].func is not func:
            raise RuntimeError(f"experiment {name!r} registered twice")
        _REGISTRY[name] = Experiment(name, func, chapter, title, source, len(_REGISTRY))
        return func

    return register


_CHAPTERS = ["I", "II", "III", "IV", "V", "VI", "VII", "VIII", "IX", "X", "XI", "XII"]


def registry() -> dict[str, Experiment]:
    """All experiments, ordered by chapter then registration order."""
    global _LOADED
    if not _LOADED:
        for mod in pkgutil.iter_modules(__path__):
            if not mod.name.startswith("_") and mod.name not in ("runner", "checks"):
                importlib.import_module(f"{__name__}.{mod.name}")
        _LOADED = True

    def key(e: Experiment):
        ch = _CHAPTERS.index(e.chapter) if e.chapter in _CHAPTERS else len(_CHAPTERS)
        return (ch, e.order)

    return {e.name: e for e in sorted(_REGISTRY.values(), key=key)}


def get(name: str) -> Experiment:
    """The experiment called `name`; `KeyError` with the known names otherwise."""
    exps = registry()
    if name not in exps:
        raise KeyError(f"unknown experiment {name!r}; `retrocost list` shows the "
                       f"{len(exps)} known ones")
    return exps[name]
