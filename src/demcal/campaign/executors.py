"""Executors: where simulations run. One tiny contract for every backend.

``submit(fn, *args, **kwargs) -> future`` (``future.result()`` returns the value),
``as_completed(futures)`` yields futures as they finish, ``shutdown(cancel=False)``.
``workers`` says how many runs proceed at once.

- :class:`SerialExecutor`: in this process, one after the other (debugging, tests).
- :class:`LocalExecutor`: a pool of processes, one simulation per core, each worker
  with ``NUMBA_NUM_THREADS=1`` so that N workers use N cores and no more.
- :class:`DaskExecutor`: a Dask distributed cluster, by scheduler address, or
  ``"local"`` for a :class:`distributed.LocalCluster` of single-threaded workers.

Results depend only on the task's inputs (seeds included), never on the backend.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Iterable, Iterator
from typing import Any


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _init_worker() -> None:
    # before any numba import in this process: one thread per simulation
    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MPLBACKEND", "Agg")


class SerialExecutor:
    """Runs each task at ``submit`` time in this process."""

    name = "serial"
    workers = 1

    def submit(self, fn, *args, **kwargs) -> cf.Future:
        f: cf.Future = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller via the future
            f.set_exception(exc)
        return f

    def as_completed(self, futures: Iterable[Any], timeout: float | None = None) -> Iterator:
        return iter(list(futures))

    def shutdown(self, cancel: bool = False) -> None:
        pass


class LocalExecutor:
    """A :class:`concurrent.futures.ProcessPoolExecutor`, ``workers`` processes (default: cores)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or default_workers())
        self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, initializer=_init_worker)

    def submit(self, fn, *args, **kwargs) -> cf.Future:
        return self._pool.submit(fn, *args, **kwargs)

    def as_completed(self, futures: Iterable[Any], timeout: float | None = None) -> Iterator:
        return cf.as_completed(list(futures), timeout=timeout)

    def shutdown(self, cancel: bool = False) -> None:
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


def _one_thread_plugin_class():
    from distributed.diagnostics.plugin import WorkerPlugin

    class OneThread(WorkerPlugin):
        """Sets NUMBA_NUM_THREADS=1 in each worker process before its first simulation
        (and never in the caller's process: Numba refuses a changed value once its
        thread pool runs)."""

        def setup(self, worker):
            import sys

            if "numba" not in sys.modules:
                os.environ["NUMBA_NUM_THREADS"] = "1"
                os.environ.setdefault("OMP_NUM_THREADS", "1")

    return OneThread


def _OneThreadPerWorker():
    return _one_thread_plugin_class()()


class DaskExecutor:
    """Dask distributed: ``address`` of a running scheduler, or ``"local"``.

    ``"local"`` starts a :class:`distributed.LocalCluster` of ``workers``
    single-threaded workers (``processes=True``: one process per worker, as the local
    executor; ``processes=False``: threads in this process, for tests). Workers of a
    remote cluster should be started with ``NUMBA_NUM_THREADS=1`` in their environment.
    """

    name = "dask"

    def __init__(self, address: str = "local", workers: int | None = None,
                 processes: bool = True):
        from distributed import Client, LocalCluster

        self._cluster = None
        if address == "local":
            n = int(workers or default_workers())
            # One thread per simulation, set in the workers' own environment. Never in
            # this process: Numba refuses a changed NUMBA_NUM_THREADS once its thread pool
            # runs, so mutating os.environ here breaks every later compile in the caller.
            extra = {"env": {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}} if processes else {}
            self._cluster = LocalCluster(
                n_workers=n, threads_per_worker=1, processes=processes,
                dashboard_address=None, silence_logs=40, **extra,
            )
            self._client = Client(self._cluster)
        else:
            self._client = Client(address)
        if address != "local" or processes:
            self._client.register_plugin(_OneThreadPerWorker(), name="demcal-one-thread")
        info = self._client.scheduler_info()
        self.workers = max(
            1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
        )
        self.address = address

    def submit(self, fn, *args, **kwargs):
        # pure=False: a rerun of the same task really runs (the store decides reuse)
        return self._client.submit(fn, *args, pure=False, **kwargs)

    def as_completed(self, futures: Iterable[Any], timeout: float | None = None) -> Iterator:
        from distributed import as_completed

        return iter(as_completed(list(futures), timeout=timeout))

    def shutdown(self, cancel: bool = False) -> None:
        try:
            self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


def make_executor(workers: int | None = None, scheduler: str | None = None):
    """``--scheduler ADDR|local`` -> Dask; ``--workers 0`` -> serial; else local processes."""
    if scheduler:
        return DaskExecutor(scheduler, workers=workers)
    if workers == 0:
        return SerialExecutor()
    return LocalExecutor(workers)
