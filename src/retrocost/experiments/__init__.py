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

import difflib
import fnmatch
import importlib
import pkgutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ._catalog import CHAPTER_ORDER
from .checks import Check

__all__ = ["Context", "Outcome", "Check", "Table", "Experiment", "experiment", "registry", "get",
           "OPTIONS", "CHAPTER_TITLES"]

#: The command-line options an experiment may declare (``@experiment(options=...)``).
OPTIONS = ("runs", "workers", "scheduler")

#: Chapter titles of the dissertation (its table of contents), for the report's headings.
CHAPTER_TITLES = {
    "I": "Introduction",
    "II": "Adaptive Forward-Propagating Input Reconstruction for Nonminimum Phase Systems",
    "III": "Application of Input Reconstruction to Semi-Parametric Identification of "
           "Hammerstein Systems",
    "IV": "Model Refinement",
    "V": "Application of Model Refinement to the Ionosphere and Thermosphere",
    "VI": "Retrospective-Cost Subsystem Identification: battery film growth",
    "VII": "Application of Model Refinement to Semi-Parametric Identification of Wiener "
           "Systems",
    "VIII": "Adaptive State Estimation for Nonminimum-Phase Systems with Uncertain Harmonic "
            "Inputs",
    "IX": "Adaptive Control",
    "X": "Application of Adaptive Control to a Seeker-Guided 2D Missile with Unmodeled "
         "Aerodynamics",
    "XI": "Application of Adaptive Control to Proportional Integral Derivative Problems",
    "XII": "Measured data (beyond the dissertation)",
}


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
        those given and only those the experiment declares (``options=`` of
        `experiment`).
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
        import numpy as np          # here, so `retrocost list` can import this package cheaply
        self.rng = np.random.default_rng(self.seed)

    def nsteps(self, full: int, quick: int) -> int:
        """`quick` samples in quick mode, `full` otherwise."""
        return quick if self.quick else full

    def option(self, name: str, default: Any = None) -> Any:
        """A command-line option, or `default` when it was not given."""
        value = self.options.get(name)
        return default if value is None else value

    def report_progress(self, done: int, total: int) -> None:
        """Tell the runner's progress bar that `done` of `total` inner steps are finished."""
        if self.progress is not None:
            self.progress(done, total)


@dataclass
class Table:
    """A table an experiment returns (``Outcome(tables={name: Table(...)})``).

    Written as ``<name>.csv`` and shown as an HTML table in the report. A plain
    ``(header, rows)`` tuple is accepted too.

    Attributes
    ----------
    header : list of str
        Column names (with units, e.g. ``"median miss (m)"``).
    rows : list of list
        Cells: numbers or short strings.
    title : str
        Caption shown above the table.
    per_run : bool
        One row per Monte Carlo run: the report shows median, 10th/90th
        percentiles and the count of failed (non-finite) entries of each numeric
        column, and links the full table (CSV).
    """

    header: list
    rows: list
    title: str = ""
    per_run: bool = False

    @classmethod
    def of(cls, value) -> "Table":
        """`value` as a Table (a Table, or a ``(header, rows)`` / ``(header, rows, title)`` tuple)."""
        if isinstance(value, cls):
            return value
        if isinstance(value, tuple) and len(value) in (2, 3):
            return cls(list(value[0]), [list(r) for r in value[1]],
                       *(value[2:] if len(value) == 3 else ()))
        raise TypeError(f"a table must be a Table or a (header, rows) tuple; got "
                        f"{type(value).__name__}")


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
        Targets computed at run time, evaluated with those declared in the
        decorator (`experiment`); the runner writes ``checks.json``.
    tables : dict of str -> Table or (header, rows)
        Tables for the report, each also written as ``<name>.csv``.
    captions : dict of str -> str
        One sentence per figure saying what it shows (the report's alt text and
        caption); a figure without one is described by its title.
    """

    metrics: dict
    figures: dict = field(default_factory=dict)
    notes: str = ""
    checks: list = field(default_factory=list)
    tables: dict = field(default_factory=dict)
    captions: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """A registered experiment (see `experiment`).

    Attributes
    ----------
    name, chapter, title, source : str
        As given to `experiment`.
    func : callable
        ``func(ctx) -> Outcome``.
    order : int
        Registration order (orders the report within a chapter).
    options : tuple of str
        Command-line options it takes (a subset of `OPTIONS`).
    checks : tuple of Check
        The targets declared with it (evaluated after each run).
    docs : str or None
        The docs page (file name in ``docs/``) that explains it.
    not_reproduced : str
        What of the dissertation it does not reproduce (shown in the report).
    """

    name: str
    func: Callable[[Context], Outcome]
    chapter: str
    title: str
    source: str
    order: int
    options: tuple = ()
    checks: tuple = ()
    docs: str | None = None
    not_reproduced: str = ""

    def __call__(self, ctx: Context) -> Outcome:
        return self.func(ctx)

    def declared_checks(self, quick: bool) -> list:
        """The declared checks as they apply to the quick or full form."""
        return [c.resolved(quick) for c in self.checks]


_REGISTRY: dict[str, Experiment] = {}
_LOADED = False


def experiment(name: str, *, chapter: str, title: str, source: str = "reconstructed",
               options=(), checks=(), docs: str | None = None, not_reproduced: str = ""):
    """Register ``run(ctx) -> Outcome`` under `name` (the CLI name).

    Parameters
    ----------
    name : str
        Unique CLI name, lowercase with dashes (``rcac-siso-mp``). Written as a
        string literal, as `chapter` and `title` are: ``retrocost list`` reads
        them from the source without importing the module.
    chapter : str
        Dissertation chapter, e.g. ``"IX"``; orders the report.
    title : str
        One line for the report.
    source : str
        Where the settings come from: ``"dissertation ch. II, Example 2.4.1"``,
        ``"caption of Fig. 9.4"``, ``"reconstructed"``...
    options : tuple of str
        The command-line options it reads with `Context.option` (of `OPTIONS`:
        ``"runs"``, ``"workers"``, ``"scheduler"``); giving it any other is an error.
    checks : sequence of Check
        The targets of its headline metrics: at least one per experiment (a test
        holds every registered experiment to it). Targets known only at run time
        go in ``Outcome(checks=...)``.
    docs : str, optional
        File name of its page in ``docs/`` (default: the module's ``DOCS_PAGE``).
    not_reproduced : str, optional
        What the dissertation reports that this experiment does not reproduce, and
        why (the report lists it under "not reproduced").

    Examples
    --------
    >>> from retrocost.experiments import Check, Context, Outcome, experiment
    >>> @experiment("demo-square", chapter="XII", title="a square", options=("runs",),
    ...             checks=[Check("area", "within", 4.0, tolerance=1e-12)])
    ... def demo(ctx: Context) -> Outcome:
    ...     return Outcome({"area": 2.0 * 2.0})
    """
    options = tuple(options)
    bad = [o for o in options if o not in OPTIONS]
    if bad:
        raise ValueError(f"experiment {name!r}: unknown option(s) {bad}; options are {OPTIONS}")
    checks = tuple(checks)
    for c in checks:
        if not isinstance(c, Check):
            raise TypeError(f"experiment {name!r}: checks must be Check objects; got "
                            f"{type(c).__name__}")

    def register(func):
        if name in _REGISTRY and _REGISTRY[name].func is not func:
            raise RuntimeError(f"experiment {name!r} registered twice")
        page = docs if docs is not None else getattr(
            sys.modules.get(func.__module__), "DOCS_PAGE", None)
        _REGISTRY[name] = Experiment(name, func, chapter, title, source, len(_REGISTRY),
                                     options, checks, page, not_reproduced)
        return func

    return register


def _module_names() -> list:
    return sorted(m.name for m in pkgutil.iter_modules(__path__)
                  if not m.name.startswith("_") and m.name not in ("runner", "checks"))


def registry() -> dict[str, Experiment]:
    """All experiments, ordered by chapter, then module (file name), then line.

    The same order as the source scan behind ``retrocost list``
    (`retrocost.experiments._catalog`).
    """
    global _LOADED
    modules = _module_names()
    if not _LOADED:
        for name in modules:
            importlib.import_module(f"{__name__}.{name}")
        _LOADED = True
    rank = {f"{__name__}.{m}": i for i, m in enumerate(modules)}

    def key(e: Experiment):
        ch = (CHAPTER_ORDER.index(e.chapter) if e.chapter in CHAPTER_ORDER
              else len(CHAPTER_ORDER))
        mod = rank.get(e.func.__module__, len(rank))
        line = getattr(getattr(e.func, "__code__", None), "co_firstlineno", 0)
        return (ch, mod, line, e.order)

    return {e.name: e for e in sorted(_REGISTRY.values(), key=key)}


def unknown_name_message(name: str, names) -> str:
    """``unknown experiment 'x'; did you mean 'y'?`` (difflib), or the pointer to the list."""
    names = list(names)
    close = difflib.get_close_matches(name, names, n=2, cutoff=0.6)
    hint = (f"did you mean {' or '.join(repr(c) for c in close)}?" if close else
            f"`retrocost list` shows the {len(names)} known ones")
    return f"unknown experiment {name!r}; {hint}"


def is_pattern(text: str) -> bool:
    """True if `text` is a shell-style pattern (``*``, ``?``, ``[...]``)."""
    return any(ch in text for ch in "*?[")


def match(patterns, names) -> list:
    """Names (in `names`' order) matching any of the names or shell patterns in `patterns`.

    Raises `KeyError` (with a "did you mean") for a plain name that is unknown, and
    for a pattern that matches nothing.
    """
    names = list(names)
    chosen = set()
    for p in patterns:
        if is_pattern(p):
            hits = fnmatch.filter(names, p)
            if not hits:
                raise KeyError(f"pattern {p!r} matches no experiment; `retrocost list` "
                               f"shows the {len(names)} known ones")
            chosen.update(hits)
        elif p in names:
            chosen.add(p)
        else:
            raise KeyError(unknown_name_message(p, names))
    return [n for n in names if n in chosen]


def get(name: str) -> Experiment:
    """The experiment called `name`; `KeyError` (with a "did you mean") otherwise."""
    exps = registry()
    if name not in exps:
        raise KeyError(unknown_name_message(name, exps))
    return exps[name]
