"""`retrocost bench`: per-step times of the engine against fair baselines.

Every case is timed along six paths: a plain per-step NumPy loop
(`bench.reference`), `RCAC.step`, a minimal compiled streaming call, the whole
run `simulate`, the batch `simulate_batch`, and a minimal compiled whole-run
loop (`bench.limit`, "the limit"). Timings are measured here, never in unit
tests. Each case first checks that all paths give the same numbers, then times
them. `docs_table` renders the results table of docs/performance.md.
"""

from .present import docs_table
from .run import run_bench

__all__ = ["run_bench", "docs_table"]
