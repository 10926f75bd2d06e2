"""Where a batch of candidates is evaluated: this process, local processes, or a Dask cluster.

An evaluator splits a batch into parts (index arrays) and maps a function over them, returning
the results in order. Every candidate's score is computed by element-wise arithmetic that does not
depend on which other candidates share its chunk, so results are bit-identical whatever the
evaluator and however many workers.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import numpy as np

from hapticsim.loop.extras import require
from hapticsim.loop.params import ParameterError

__all__ = ["Serial", "Processes", "DaskEvaluator", "make_evaluator"]


def _single_threaded() -> None:
    """Run a worker's BLAS single-threaded: with one worker per core, BLAS threads on top of
    them only oversubscribe the cores."""
    import scipy.linalg  # noqa: F401 - load both BLAS copies first: limits apply to loaded ones
    from threadpoolctl import threadpool_limits

    import hapticsim  # noqa: F401

    threadpool_limits(limits=1)


def _local_worker() -> None:
    """A local worker process: single-threaded BLAS, and Ctrl-C left to the main process, which
    keeps what is done and shuts the pool down (the terminal sends SIGINT to every process of
    the command; a worker that took it would end in a traceback of its own)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _single_threaded()


def _slices(n: int, parts: int) -> list[np.ndarray]:
    # Interleaved (candidate i to part i mod parts): neighbours in a population tend to cost
    # alike (a diverging run stops early), so dealing them out balances the parts better.
    return [np.arange(i, n, parts) for i in range(min(parts, n))]


class Serial:
    """Everything in this process, as one chunk."""

    workers = 1

    def split(self, n: int) -> list[np.ndarray]:
        """Index arrays of the parts a batch of ``n`` is cut into."""
        return [np.arange(n)]

    def map(self, fn, tasks):
        return [fn(t) for t in tasks]

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Processes(Serial):
    """N local processes, one part of each batch per process: this one and N - 1 workers.

    This process computes the first part itself while the workers compute the others, so that
    N processes do the work and none waits idle for the rest (``scripts/bench.py`` measures the
    speedup against the bare MuJoCo loop split the same way).
    """

    def __init__(self, workers: int):
        if int(workers) != workers or workers < 1:
            raise ParameterError(f"workers must be a whole number >= 1, got {workers!r}")
        self.workers = int(workers)
        self._pool = (ProcessPoolExecutor(max_workers=self.workers - 1,
                                          initializer=_local_worker)
                      if self.workers > 1 else None)
        self._threads = None

    def split(self, n: int) -> list[np.ndarray]:
        return _slices(n, self.workers)

    def map(self, fn, tasks):
        tasks = list(tasks)
        if not tasks:
            return []
        futures = [] if self._pool is None else [self._pool.submit(fn, t) for t in tasks[1:]]
        rest = tasks[1:] if self._pool is None else []
        if self._threads is None:             # found once: a fresh lookup costs ~0.5 ms a call
            from threadpoolctl import ThreadpoolController

            self._threads = ThreadpoolController()
        with self._threads.limit(limits=1):   # one core's worth, as each worker
            first = fn(tasks[0])
            done = [fn(t) for t in rest]
        return [first] + done + [f.result() for f in futures]

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)


class DaskEvaluator(Serial):
    """A Dask distributed cluster: an existing scheduler, or a LocalCluster started here.

    Parameters
    ----------
    address : str, optional
        Scheduler address of an existing cluster (``tcp://host:8786``).
    local_workers : int, optional
        Start a ``LocalCluster`` of this many single-threaded worker processes instead.
    timeout : float
        Seconds to wait for the scheduler at ``address`` to answer.

    Raises
    ------
    ParameterError
        If both or neither of ``address`` and ``local_workers`` are given, or the scheduler
        does not answer within ``timeout``.
    """

    def __init__(self, *, address: str | None = None, local_workers: int | None = None,
                 timeout: float = 5.0):
        if (address is None) == (local_workers is None):
            raise ParameterError("give either a scheduler address or a local worker count")
        if address is None and (int(local_workers) != local_workers or local_workers < 1):
            raise ParameterError(f"local workers must be a whole number >= 1, "
                                 f"got {local_workers!r}")
        if not timeout > 0:
            raise ParameterError(f"timeout must be > 0 s, got {timeout!r}")
        distributed = require("dask.distributed", "dask", "the Dask evaluator")
        Client, LocalCluster = distributed.Client, distributed.LocalCluster
        self._cluster = None
        if address is None:
            self._cluster = LocalCluster(n_workers=int(local_workers), threads_per_worker=1,
                                         processes=True, dashboard_address=None)
            self._client = Client(self._cluster)
        else:
            self._client = _connect(Client, address, timeout)
        self._client.run(_single_threaded)
        self.workers = max(1, len(self._client.scheduler_info().get("workers", {})) or 1)

    def split(self, n: int) -> list[np.ndarray]:
        return _slices(n, self.workers)

    def map(self, fn, tasks):
        futures = self._client.map(fn, tasks, pure=False)
        return self._client.gather(futures)

    def close(self):
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _connect(Client, address: str, timeout: float):
    """A Dask client of the scheduler at ``address``, or a ParameterError that says it did not
    answer: Dask's own retries and log lines are kept quiet, the one line says why."""
    import logging

    quiet = [logging.getLogger(n) for n in ("distributed", "distributed.client",
                                             "distributed.comm", "distributed.core")]
    levels = [q.level for q in quiet]
    for q in quiet:
        q.setLevel(logging.CRITICAL)
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise ParameterError(f"scheduler at {address} cannot be reached within {timeout:g} s "
                             f"({why}); is the cluster running?") from None
    finally:
        for q, level in zip(quiet, levels):
            q.setLevel(level)


def make_evaluator(*, workers: int = 1, scheduler: str | None = None,
                   dask_local: int | None = None, timeout: float = 5.0):
    """The evaluator a command line asks for: Dask if an address or local count is given,
    local processes for ``workers`` > 1, otherwise serial (``timeout``: seconds to wait for the
    scheduler).

    Raises
    ------
    ParameterError
        If ``workers`` is not a whole number >= 1, or more than one of ``workers`` > 1,
        ``scheduler`` and ``dask_local`` is given, or the scheduler cannot be reached.
    """
    if int(workers) != workers or workers < 1:
        raise ParameterError(f"workers must be a whole number >= 1, got {workers!r}")
    if workers > 1 and (scheduler is not None or dask_local is not None):
        raise ParameterError("workers > 1 runs local processes; a Dask cluster (scheduler or "
                             "local workers) has its own: give one of them")
    if scheduler is not None or dask_local is not None:
        return DaskEvaluator(address=scheduler, local_workers=dask_local, timeout=timeout)
    return Processes(workers) if workers > 1 else Serial()
