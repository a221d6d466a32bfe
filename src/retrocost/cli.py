"""The ``retrocost`` command: list, run, reproduce, bench.

Errors print one line on stderr and exit non-zero, without a traceback
(set ``RETROCOST_DEBUG=1`` to see one).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

__all__ = ["main"]


class _CliError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        raise _CliError(f"{message} (see `{self.prog} --help`)")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def _nonneg_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {value}")
    return value


def _add_run_options(p) -> None:
    p.add_argument("--quick", action="store_true", help="short runs (CI, make demo)")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="base random seed (default 0)")
    p.add_argument("--runs", type=_positive_int, default=None,
                   help="Monte Carlo runs, for experiments that have them")
    p.add_argument("--workers", type=_positive_int, default=None,
                   help="parallel workers (Dask LocalCluster), for Monte Carlo experiments")
    p.add_argument("--scheduler", default=None,
                   help="address of an existing Dask scheduler, for Monte Carlo experiments")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="retrocost",
                     description="Retrospective-cost methods: experiments of D'Amato (2012).")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    p_list = sub.add_parser("list", help="print the experiment names, one per line")
    p_list.add_argument("--long", action="store_true", help="also print chapter and title")
    p_run = sub.add_parser("run", help="run one experiment")
    p_run.add_argument("name", help="experiment name (see `retrocost list`)")
    p_run.add_argument("--out", default="out", help="output folder (default: out)")
    _add_run_options(p_run)
    p_rep = sub.add_parser("reproduce", help="run every experiment and write index.html")
    p_rep.add_argument("--out", required=True, help="output folder")
    p_rep.add_argument("--only", default=None,
                       help="comma-separated name prefixes to run (default: all)")
    _add_run_options(p_rep)
    p_bench = sub.add_parser("bench", help="time the kernels (per-step times and ratios)")
    p_bench.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p_bench.add_argument("--quick", action="store_true", help="fewer repetitions")
    p_bench.add_argument("--soak", action="store_true",
                         help="instead: the long-run soak of P (10^7 steps per case, minutes)")
    p_bench.add_argument("--soak-steps", type=_positive_int, default=None,
                         help="steps per soak case (default 10^7; 2*10^5 with --quick)")
    p_bench.add_argument("--plot", metavar="PNG", default=None,
                         help="also save the log-log plot of cost per step against ltheta")
    p_bench.add_argument("--docs", metavar="MD", default=None,
                         help="also rewrite the results table of this Markdown file "
                              "(docs/performance.md)")
    p_bench.add_argument("--from-json", metavar="JSON", default=None,
                         help="do not measure: use results saved by `retrocost bench --json`")
    return parser


def _options(args) -> dict:
    return {k: getattr(args, k) for k in ("runs", "workers", "scheduler")
            if getattr(args, k, None) is not None}


def _cmd_list(args) -> int:
    from .experiments import registry
    for exp in registry().values():
        print(f"{exp.name:28s} {exp.chapter:5s} {exp.title}" if args.long else exp.name)
    return 0


def _cmd_run(args) -> int:
    from .experiments import get
    from .experiments.runner import run_experiment
    from .report.progress import ProgressBar
    get(args.name)  # unknown names fail before any folder is made
    bar = ProgressBar(1)
    record = run_experiment(args.name, args.out, quick=args.quick, seed=args.seed,
                            options=_options(args), progress=bar.sub)
    folder = Path(args.out) / args.name
    print(f"{args.name}: {len(record.metrics)} metrics, {len(record.figures)} figures "
          f"in {folder} ({record.seconds:.1f} s)")
    for key, value in record.metrics.items():
        print(f"  {key} = {value:.6g}")
    return 0


def _cmd_reproduce(args) -> int:
    from .experiments import registry
    from .experiments.runner import RunRecord, run_experiment
    from .report import ProgressBar, write_index
    exps = list(registry().values())
    if args.only:
        prefixes = [p.strip() for p in args.only.split(",") if p.strip()]
        exps = [e for e in exps if any(e.name.startswith(p) for p in prefixes)]
        if not exps:
            raise _CliError(f"--only {args.only!r} matches no experiment")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bar = ProgressBar(len(exps))
    records = []
    t0 = time.perf_counter()
    for exp in exps:
        bar.show(exp.name)
        try:
            rec = run_experiment(exp.name, out, quick=args.quick, seed=args.seed,
                                 options=_options(args), progress=bar.sub)
        except Exception as exc:  # noqa: BLE001 - one failure must not stop the report
            if os.environ.get("RETROCOST_DEBUG"):
                raise
            rec = RunRecord(name=exp.name, title=exp.title, chapter=exp.chapter,
                            source=exp.source, metrics={}, figures=[], notes="",
                            seconds=0.0, quick=args.quick, seed=args.seed,
                            error=f"{type(exc).__name__}: {exc}")
        records.append(rec)
        bar.advance(exp.name + (" FAILED" if rec.error else ""))
    seconds = time.perf_counter() - t0
    path = write_index(out, records, quick=args.quick, seconds=seconds)
    with open(out / "metrics.json", "w") as fh:
        json.dump({r.name: r.metrics for r in records}, fh, indent=2, sort_keys=True)
    failed = [r.name for r in records if r.error]
    print(f"wrote {path} ({len(records)} experiments, {seconds:.1f} s)")
    if failed:
        print(f"retrocost: error: {len(failed)} experiment(s) failed: {', '.join(failed)}",
              file=sys.stderr)
        return 1
    return 0


def _cmd_bench(args) -> int:
    from .bench import run_bench
    return run_bench(as_json=args.json, quick=args.quick, soak=args.soak,
                     soak_steps=args.soak_steps, plot=args.plot, docs=args.docs,
                     from_json=args.from_json)


def main(argv=None) -> int:
    """Entry point of the ``retrocost`` console script."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        handler = {"list": _cmd_list, "run": _cmd_run, "reproduce": _cmd_reproduce,
                   "bench": _cmd_bench}[args.command]
        return handler(args)
    except _CliError as exc:
        print(f"retrocost: error: {exc}", file=sys.stderr)
        return 2
    except KeyError as exc:
        print(f"retrocost: error: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("retrocost: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI contract: one line, no traceback
        if os.environ.get("RETROCOST_DEBUG"):
            raise
        msg = " ".join(str(exc).split())
        print(f"retrocost: error: {type(exc).__name__}: {msg}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
