"""Monte Carlo over independent runs: serial or on dask.distributed, same numbers.

Run i always gets the random stream of ``SeedSequence(seed, spawn_key=(i,))``
(the i-th child of ``SeedSequence(seed)``), so its result depends only on the
base seed and its index, never on how runs are chunked or which worker ran
them. Results come back ordered by run index.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from ._validation import check_int, fail

__all__ = ["run_seed", "monte_carlo", "MonteCarloResult", "dask_client"]


def run_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of run `index` under base `seed`.

    Equal to ``np.random.SeedSequence(seed).spawn(index + 1)[index]``.
    """
    check_int("run_seed", "seed", seed, minimum=0)
    check_int("run_seed", "index", index, minimum=0)
    return np.random.SeedSequence(seed, spawn_key=(index,))


def _run_chunk(func, seed, indices, args):
    out = []
    for i in indices:
        out.append(func(i, run_seed(seed, i), *args))
    return out


@dataclass
class MonteCarloResult:
    """Results of `monte_carlo`.

    Attributes
    ----------
    results : list
        ``func``'s return value for each run, ordered by run index.
    seconds : float
        Wall time of the runs (excluding cluster start-up), s.
    backend : str
        ``"serial"`` or the scheduler address.
    nworkers : int
        Workers used (1 when serial).

    Methods
    -------
    runs_per_second
        Property: runs per second of wall time.

    Examples
    --------
    >>> import numpy as np, retrocost as rc
    >>> def draw(index, seedseq, scale):
    ...     return scale * np.random.default_rng(seedseq).standard_normal()
    >>> res = rc.monte_carlo(draw, 8, seed=1, args=(2.0,))
    >>> len(res.results), res.backend, res.nworkers
    (8, 'serial', 1)
    >>> res.results == rc.monte_carlo(draw, 8, seed=1, args=(2.0,)).results   # reproducible
    True
    """

    results: list
    seconds: float
    backend: str
    nworkers: int

    @property
    def runs_per_second(self) -> float:
        return len(self.results) / self.seconds if self.seconds > 0 else math.inf


def monte_carlo(func, runs: int, *, seed: int = 0, args=(), client=None,
                chunk_size: int | None = None, progress=None) -> MonteCarloResult:
    """Map ``func(index, seedseq, *args)`` over ``index = 0..runs-1``.

    Parameters
    ----------
    func : callable
        Module-level function (it is pickled for the workers); ``seedseq`` is
        `run_seed` (seed, index); make the run's generator with
        ``np.random.default_rng(seedseq)``.
    runs : int
        Number of runs, >= 1.
    seed : int
        Base seed, >= 0.
    args : tuple
        Extra arguments, the same for every run (pickled once per task).
    client : distributed.Client, optional
        Run on this Dask cluster; serially in this process when None.
    chunk_size : int, optional
        Runs per task (default: about four tasks per worker).
    progress : callable, optional
        ``progress(done, total)`` after each finished chunk.

    Returns
    -------
    MonteCarloResult
    """
    own = "monte_carlo"
    if not callable(func):
        raise fail(own, "func", "callable", func)
    runs = check_int(own, "runs", runs, minimum=1)
    seed = check_int(own, "seed", seed, minimum=0)
    if not isinstance(args, tuple):
        raise fail(own, "args", "a tuple", type(args).__name__)
    nworkers = 1
    if client is not None:
        nworkers = max(1, len(client.scheduler_info().get("workers", {})))
    if chunk_size is None:
        chunk_size = max(1, math.ceil(runs / (4 * nworkers)))
    chunk_size = check_int(own, "chunk_size", chunk_size, minimum=1)
    chunks = [list(range(a, min(a + chunk_size, runs))) for a in range(0, runs, chunk_size)]
    results: list = [None] * runs
    done = 0
    t0 = time.perf_counter()
    if client is None:
        for idx in chunks:
            for i, r in zip(idx, _run_chunk(func, seed, idx, args)):
                results[i] = r
            done += len(idx)
            if progress is not None:
                progress(done, runs)
        backend = "serial"
    else:
        from distributed import as_completed
        [fut_args] = client.scatter([args], broadcast=True) if args else [()]
        futures = {client.submit(_run_chunk, func, seed, idx, fut_args, pure=False): idx
                   for idx in chunks}
        for fut in as_completed(list(futures)):
            idx = futures[fut]
            for i, r in zip(idx, fut.result()):
                results[i] = r
            done += len(idx)
            if progress is not None:
                progress(done, runs)
        backend = str(client.scheduler.address)
    return MonteCarloResult(results, time.perf_counter() - t0, backend, nworkers)


@contextlib.contextmanager
def dask_client(*, workers: int | None = None, scheduler: str | None = None,
                processes: bool = True):
    """A `distributed.Client`: connect to `scheduler`, else start a LocalCluster.

    Parameters
    ----------
    workers : int, optional
        LocalCluster workers (single-threaded); default: the CPU count (at most 8).
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``); `workers` is then ignored.
    processes : bool
        Worker processes (True) or threads in this process (False, for tests).

    Yields
    ------
    client : distributed.Client
    """
    from distributed import Client, LocalCluster
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler:
            raise fail("dask_client", "scheduler", "a scheduler address string", scheduler)
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    n = workers if workers is not None else min(os.cpu_count() or 1, 8)
    n = check_int("dask_client", "workers", n, minimum=1)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                           dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
