"""Executors: where simulations run. One tiny contract for every backend.

``submit(fn, *args, **kwargs) -> future`` (``future.result()`` returns the value),
``as_completed(futures)`` yields futures as they finish, ``shutdown(cancel=False)``.
``workers`` says how many runs proceed at once. Optional: ``stop(future) -> str`` ends
one task now (a run past its timeout) and says how.

- :class:`SerialExecutor`: in this process, one after the other (debugging, tests).
- :class:`LocalExecutor`: a pool of processes, one simulation per core, each worker
  with ``NUMBA_NUM_THREADS=1`` so that N workers use N cores and no more.
- :class:`DaskExecutor`: a Dask distributed cluster, by scheduler address, or
  ``"local"`` for a :class:`distributed.LocalCluster` of single-threaded workers.
- :class:`BatchExecutor` (``--executor gpu``): every task in a thread of this process,
  their simulations advanced together as one batch (:mod:`demcal.dem.batch`: one
  cooperative CUDA launch per round, or the same phases on the CPU as a reference).

Results depend only on the task's inputs (seeds included), never on the backend.

Worker processes never outlive the process that started them, however it ends: on
Linux each worker asks the kernel for SIGKILL when its parent dies
(``prctl(PR_SET_PDEATHSIG)``), and everywhere a watchdog thread in the worker exits
once its parent process is gone. A worker that dies (killed, out of memory) fails only
the task it held, with :class:`WorkerLost`; the pool starts a new worker and goes on.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from typing import Any


class WorkerLost(RuntimeError):
    """The worker process that held a task died before returning its result."""


class RunStopped(RuntimeError):
    """The task was stopped by the caller (a run past its timeout)."""


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def set_parent_death_signal(sig: int = signal.SIGKILL) -> bool:
    """Ask Linux to send ``sig`` to this process when its parent dies (True if set).

    The kernel delivers it even to a process busy in compiled code that holds the GIL,
    which a Python-level watchdog cannot interrupt. Linux sends it when the *thread*
    that created this process ends: :class:`LocalExecutor` starts its workers from its
    dispatcher thread, which lives as long as the pool.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - no prctl in this libc
        return False


def watch_parent(ppid: int, every: float = 1.0) -> threading.Thread:
    """A daemon thread that ends this process (exit status 1) once ``ppid`` is no longer
    its parent: the fallback where there is no parent-death signal (macOS)."""

    def loop():
        while True:
            time.sleep(every)
            if os.getppid() != ppid:
                os._exit(1)

    t = threading.Thread(target=loop, daemon=True, name="demcal-parent-watchdog")
    t.start()
    return t


def _init_worker(expected_parent: int | None = None) -> None:
    # before any numba import in this process: one thread per simulation
    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MPLBACKEND", "Agg")
    set_parent_death_signal()
    ppid = os.getppid()
    if expected_parent is not None and ppid != expected_parent:
        os._exit(1)  # the parent died before the death signal was set
    watch_parent(ppid)
    # Ctrl-C and a hang-up reach the whole process group: the campaign decides, and stops
    # the workers; SIGTERM (the campaign stopping a worker) ends it at once. A forked worker
    # inherits the campaign's handlers (lifecycle.stop_signals), which would raise in the
    # worker and print its traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _worker_main(conn, expected_parent: int | None) -> None:
    """A worker process: run the tasks that come down ``conn``, one at a time."""
    _init_worker(expected_parent)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        tid, fn, args, kwargs = msg
        try:
            reply = (tid, True, fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller via the future
            reply = (tid, False, exc)
        try:
            conn.send(reply)
        except Exception as exc:  # an unpicklable result or exception: say so, as text
            conn.send((tid, False, RuntimeError(
                f"the task's {'result' if reply[1] else 'exception'} cannot be sent back: "
                f"{type(exc).__name__}: {exc}; it was {reply[2]!r:.300}")))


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


class _Slot:
    """One worker process of a :class:`LocalExecutor` and the task it holds."""

    def __init__(self, process, conn):
        self.process = process
        self.conn = conn
        self.task: tuple | None = None  # (future, fn, args, kwargs)


class LocalExecutor:
    """A pool of ``workers`` processes (default: cores), one task per process at a time.

    Not :class:`concurrent.futures.ProcessPoolExecutor`: when one of its workers dies the
    whole pool breaks and every task in flight fails. Here a dead worker fails only its
    own task (:class:`WorkerLost`, with the exit status or signal) and is replaced, so
    the campaign can retry that run and keep the others. Workers end with this process
    (see :func:`set_parent_death_signal`) and ignore SIGINT (the caller stops them).
    ``mp_context``: a :mod:`multiprocessing` context (default: the platform's).
    """

    name = "local"

    def __init__(self, workers: int | None = None, mp_context=None):
        self.workers = int(workers or default_workers())
        self._ctx = mp_context or multiprocessing.get_context()
        self._queue: collections.deque = collections.deque()
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._slots: list[_Slot] = []
        self._closing = False
        self._cancel = False
        self.n_lost = 0  # workers that died holding a task
        self._ready = threading.Event()
        self._failed: BaseException | None = None
        self._thread = threading.Thread(target=self._dispatch, daemon=True,
                                        name="demcal-local-executor")
        self._thread.start()
        # wait until every worker has started: this thread then holds no lock (stderr's
        # included) that a forked worker could inherit locked
        self._ready.wait()
        if self._failed is not None:
            self._thread.join()
            raise self._failed

    # ------------------------------------------------------------------ contract
    def submit(self, fn, *args, **kwargs) -> cf.Future:
        f: cf.Future = cf.Future()
        with self._lock:
            if self._closing:
                raise RuntimeError("cannot submit to a LocalExecutor after shutdown")
            self._queue.append((f, fn, args, kwargs))
        self._wake()
        return f

    def as_completed(self, futures: Iterable[Any], timeout: float | None = None) -> Iterator:
        return cf.as_completed(list(futures), timeout=timeout)

    def shutdown(self, cancel: bool = False) -> None:
        """Wait for every task (``cancel=False``), or drop the queued ones and stop the
        running ones at once (``cancel=True``); then end the worker processes."""
        with self._lock:
            self._closing = True
            self._cancel = self._cancel or cancel
        self._wake()
        self._thread.join()

    def stop(self, future) -> str:
        """Stop the task of ``future`` now (a run past its timeout): a queued task is
        dropped, a running one's worker process is killed and replaced. The future fails
        with :class:`RunStopped`; returns what was done, in words."""
        with self._lock:
            for task in list(self._queue):
                if task[0] is future:
                    self._queue.remove(task)
                    future.cancel()
                    return "never started"
            for s in self._slots:
                if s.task is not None and s.task[0] is future:
                    s.task = None  # the dispatcher replaces the dead worker, failing nothing
                    pid = s.process.pid
                    s.process.kill()
                    try:
                        future.set_exception(RunStopped(f"worker process {pid} was killed"))
                    except cf.InvalidStateError:  # its result came back meanwhile
                        pass
                    return f"killed (process {pid}) and replaced"
        return "already finished"

    def worker_pids(self) -> list[int]:
        return [s.process.pid for s in self._slots if s.process.pid is not None]

    # ------------------------------------------------------------------ dispatcher
    def _wake(self) -> None:
        try:
            self._wake_w.send_bytes(b"!")
        except OSError:  # pragma: no cover - the dispatcher has gone
            pass

    def _spawn(self) -> _Slot:
        here, there = self._ctx.Pipe(duplex=True)
        expected = os.getpid() if self._ctx.get_start_method() == "fork" else None
        p = self._ctx.Process(target=_worker_main, args=(there, expected), daemon=True,
                              name="demcal-worker")
        p.start()
        there.close()
        return _Slot(p, here)

    def _dispatch(self) -> None:
        # every worker is started from this thread: their parent-death signal fires when
        # it ends, which is when the pool ends
        try:
            try:
                for _ in range(self.workers):
                    self._slots.append(self._spawn())
            except BaseException as exc:  # e.g. no more processes allowed: the caller's
                self._failed = exc
                return
            finally:
                self._ready.set()
            while self._step():
                pass
        finally:
            self._stop_workers()

    def _step(self) -> bool:
        with self._lock:
            if self._cancel:
                while self._queue:
                    self._queue.popleft()[0].cancel()
            busy = any(s.task is not None for s in self._slots)
            if self._closing and not self._queue and (not busy or self._cancel):
                return False
            for s in self._slots:
                if s.task is None and self._queue and not self._cancel:
                    task = self._queue.popleft()
                    if not task[0].set_running_or_notify_cancel():
                        continue
                    try:
                        s.conn.send((id(task[0]), task[1], task[2], task[3]))
                    except Exception as exc:  # e.g. an unpicklable argument
                        task[0].set_exception(exc)
                        continue
                    s.task = task
        objs = [self._wake_r] + [s.conn for s in self._slots] + \
            [s.process.sentinel for s in self._slots]
        ready = set(multiprocessing.connection.wait(objs, timeout=1.0))
        if self._wake_r in ready:
            while self._wake_r.poll():
                self._wake_r.recv_bytes()
        for i, s in enumerate(self._slots):
            if (s.conn in ready or s.process.sentinel in ready) and not self._receive(s):
                self._slots[i] = self._replace(s)
        self._slots = [s for s in self._slots if s is not None]
        return True

    def _receive(self, s: _Slot) -> bool:
        """Read what the worker sent; False if the worker has died."""
        try:
            while s.conn.poll():
                _, ok, value = s.conn.recv()
                f = s.task[0] if s.task is not None else None
                s.task = None
                if f is not None:
                    f.set_result(value) if ok else f.set_exception(value)
        except (EOFError, OSError):
            return False
        return s.process.is_alive()

    def _replace(self, s: _Slot) -> _Slot | None:
        """Fail the task of a dead worker; a new worker in its place (none when closing)."""
        s.process.join(timeout=5.0)
        code = s.process.exitcode
        if s.task is not None:
            self.n_lost += 1
            how = (f"killed by {signal.Signals(-code).name}" if code is not None and code < 0
                   else f"exit status {code}")
            s.task[0].set_exception(WorkerLost(
                f"worker process {s.process.pid} died ({how}) while running this task"))
            s.task = None
        s.conn.close()
        return None if self._closing else self._spawn()

    def _stop_workers(self) -> None:
        for s in self._slots:
            if s.task is not None:  # only with cancel=True
                s.process.terminate()
            else:
                try:
                    s.conn.send(None)
                except OSError:
                    pass
        deadline = time.monotonic() + 5.0
        for s in self._slots:
            s.process.join(timeout=max(0.0, deadline - time.monotonic()))
            if s.process.is_alive():
                s.process.kill()
                s.process.join(timeout=5.0)
            if s.task is not None:
                s.task[0].set_exception(WorkerLost("the executor was shut down while this "
                                                   "task ran"))
                s.task = None
            s.conn.close()
        self._slots = []


#: what ``--executor`` / ``[run] executor`` accept
EXECUTORS = ("local", "serial", "dask", "gpu")
#: what ``--gpu-backend`` / ``[run] gpu_backend`` accept (:data:`demcal.dem.batch.BACKENDS`)
GPU_BACKENDS = ("cuda", "cpu")
#: default batch width of the gpu executor (tasks in flight at once)
DEFAULT_WIDTH = 64


def check_gpu_backend(backend: str, where: str = "--gpu-backend") -> None:
    """Raise InputError naming ``where`` unless ``backend`` can run here: one of
    :data:`GPU_BACKENDS`, and for ``"cuda"`` numba-cuda importable and a GPU visible
    (``numba.cuda.is_available()``). Cheap: nothing is compiled."""
    from demcal.errors import InputError

    if backend not in GPU_BACKENDS:
        raise InputError(where, f"expected one of {', '.join(GPU_BACKENDS)}, got {backend!r}")
    if backend != "cuda":
        return
    try:
        from numba import cuda
    except ImportError as exc:
        raise InputError(where, f"cuda needs numba-cuda ({exc}); install it, or use "
                         "cpu (the batched reference on the CPU)") from None
    if not cuda.is_available():
        raise InputError(where, "cuda needs an NVIDIA GPU and its driver, and "
                         "numba.cuda.is_available() is False on this machine; use cpu (the "
                         "batched reference on the CPU) or another executor")


_PYPLOT_LOCK = threading.RLock()


def guard_pyplot() -> None:
    """Make pyplot's figure registry safe for the threads of one process (once).

    pyplot keeps its figures in one global registry: two threads that open or close
    figures at once can be handed the same figure number (so the same figure) or see
    the registry change under them ("OrderedDict mutated during iteration"; 8 threads
    opening, drawing on and closing 200 figures each, thread switch interval 1 us: 6
    figures shared and 3 threads failing, none with this guard). The gpu executor's runs are threads
    that finish in the same round and draw their pictures together
    (``imaging.pile``, ``virtual.level``, ``imaging.photo`` open figures with
    ``plt.figure`` / ``plt.subplots`` and draw on the objects they get), so
    ``figure``, ``subplots`` and ``close`` are serialised by one lock; the drawing on a
    figure of one's own needs none (the Agg canvas is the figure's own)."""
    import matplotlib.pyplot as plt

    if getattr(plt, "_demcal_guarded", False):
        return
    for name in ("figure", "subplots", "close"):
        fn = getattr(plt, name)

        def locked(*args, _fn=fn, **kwargs):
            with _PYPLOT_LOCK:
                return _fn(*args, **kwargs)

        locked.__doc__, locked.__name__, locked.__wrapped__ = fn.__doc__, fn.__name__, fn
        setattr(plt, name, locked)
    plt._demcal_guarded = True


class BatchExecutor:
    """Every task in a thread of this process under one shared
    :class:`~demcal.dem.batch.Gateway`: whenever all the tasks in flight wait for their
    simulation's next chunk, the gateway advances all those simulations together, as one
    batch (``backend="cuda"``: one cooperative launch per round on the GPU; ``"cpu"``:
    the same phases compiled for the CPU, serially: the reference, for testing a
    campaign's batched path without a GPU, not a fast path).

    ``width``: tasks in flight at once (``workers``; the rest wait in a queue and start
    as tasks end), so that a campaign stage of up to ``width`` runs is one batch. The
    tasks are the campaign's unchanged ``execute_run``: same inputs, same hashes, same
    store; their results agree with the CPU engine's to rounding (the sums run in
    another order), which a chaotic pile grows.

    A thread cannot be killed: :meth:`stop` drops a queued task, and takes a running
    one out of the batch, to fail at its next chunk
    (:class:`~demcal.dem.batch.BatchCancelled`); ``shutdown(cancel=True)`` fails them
    all so and does not wait (the threads are daemons). A run whose Python work between
    chunks never ends holds every other task of its batch until the campaign's timeout
    stops it.
    """

    name = "gpu"

    def __init__(self, backend: str = "cuda", width: int = DEFAULT_WIDTH,
                 max_steps: int = 5000, where: str = "--gpu-backend"):
        from demcal.errors import InputError

        check_gpu_backend(backend, where)
        if isinstance(width, bool) or not isinstance(width, int) or width < 1:
            raise InputError("--workers", f"the gpu executor's batch width must be an "
                             f"integer >= 1, got {width!r}")
        from demcal.dem.batch import Gateway

        guard_pyplot()  # the runs' pictures are drawn by threads of this process
        self.backend = backend
        self.workers = int(width)
        self.gateway = Gateway(backend, max_steps)
        self._lock = threading.Lock()
        self._queue: collections.deque = collections.deque()
        self._active: set[cf.Future] = set()  # started, not ended
        self._closing = False
        self._n = 0

    def submit(self, fn, *args, **kwargs) -> cf.Future:
        f: cf.Future = cf.Future()
        with self._lock:
            if self._closing:
                raise RuntimeError("cannot submit to a BatchExecutor after shutdown")
            self._queue.append((f, fn, args, kwargs))
        f.add_done_callback(self._ended)
        self._fill()
        return f

    def as_completed(self, futures: Iterable[Any], timeout: float | None = None) -> Iterator:
        return cf.as_completed(list(futures), timeout=timeout)

    def stop(self, future) -> str:
        """Stop the task of ``future`` (a run past its timeout) as far as a thread can
        be stopped: a queued task is dropped; a running one leaves the batch at once (the
        others no longer wait for it) and fails at its next chunk, or the one it waits
        for (:meth:`demcal.dem.batch.Gateway.stop_task`). Its thread cannot be killed:
        one stuck in Python runs on, in the background, holding its slot of ``width``
        until it ends. Returns what was done, in words."""
        with self._lock:
            queued = [t for t in self._queue if t[0] is future]
            for task in queued:
                self._queue.remove(task)
        if queued:
            future.cancel()  # outside the lock: its done-callback takes it
            return "never started"
        if self.gateway.stop_task(future, "stopped by the campaign (past its timeout)"):
            return "taken out of the batch; its thread ends at its next chunk"
        return "already finished"

    def shutdown(self, cancel: bool = False) -> None:
        """Wait for every task (``cancel=False``); or drop the queued ones, fail the
        running ones at their next chunk (:meth:`demcal.dem.batch.Gateway.cancel`) and
        return at once (``cancel=True``: the threads are daemons)."""
        with self._lock:
            self._closing = True
            queued = [t[0] for t in self._queue] if cancel else []
            if cancel:
                self._queue.clear()
        if cancel:
            for f in queued:
                f.cancel()
            self.gateway.cancel("the gpu executor was shut down")
            return
        while True:
            with self._lock:
                left = [t[0] for t in self._queue] + list(self._active)
            if not left:
                return
            cf.wait(left)

    def counts(self) -> dict:
        """What the gateway ran: launches, replica-steps, sphere-steps, widest batch."""
        g = self.gateway
        return {"launches": g.launches, "replica_steps": g.replica_steps,
                "sphere_steps": g.sphere_steps, "max_width": g.max_width}

    # ------------------------------------------------------------------ dispatch
    def _fill(self) -> None:
        """Start queued tasks while fewer than ``width`` run."""
        while True:
            with self._lock:
                if not self._queue or len(self._active) >= self.workers:
                    return
                f, fn, args, kwargs = self._queue.popleft()
                if f.cancelled():
                    continue
                self._active.add(f)
                self._n += 1
                name = f"demcal-gpu-{self._n}"
            self.gateway.start_task(fn, args, kwargs, future=f, name=name)

    def _ended(self, f) -> None:
        # in the task's thread, before it leaves the gateway: the next task joins the
        # rounds before they go on without this one
        with self._lock:
            self._active.discard(f)
        self._fill()


def describe(executor) -> dict:
    """What ran a campaign's simulations, for its result (``results.json``'s
    ``executor``): name, workers, and for the gpu executor its backend."""
    d = {"name": getattr(executor, "name", "?"), "workers": getattr(executor, "workers", 1)}
    if getattr(executor, "backend", None) is not None:
        d["backend"] = executor.backend
    return d


def executor_text(d: dict) -> str:
    """``describe``'s dict in words: ``local``, ``gpu (cuda backend)``."""
    return d.get("name", "?") + (f" ({d['backend']} backend)" if d.get("backend") else "")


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
        import dask
        from distributed import Client, LocalCluster

        self._cluster = None
        if address == "local":
            n = int(workers or default_workers())
            # One thread per simulation, set in the workers' own environment. Never in
            # this process: Numba refuses a changed NUMBA_NUM_THREADS once its thread pool
            # runs, so mutating os.environ here breaks every later compile in the caller.
            extra = {"env": {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}} if processes else {}
            # A task whose worker dies fails at once (KilledWorker) instead of being tried
            # on 3 more workers: the campaign runs it once more itself, as on local
            # processes. One task per worker at a time (saturation 1.0), so that a dying
            # worker takes no queued task down with it. Worker processes end with this
            # one: each holds a pipe to its parent and exits when it closes
            # (distributed's AsyncProcess; tested with SIGKILL).
            with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                                  "distributed.scheduler.worker-saturation": 1.0}):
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

    def stop(self, future) -> str:
        """Cancel the task of ``future`` (a run past its timeout). Dask cannot end a
        task's thread: a hung task keeps its worker busy until that worker is restarted
        (``distributed``'s own limit), but the campaign goes on with the others."""
        self._client.cancel([future])
        return "cancelled (Dask)"

    def shutdown(self, cancel: bool = False) -> None:
        try:
            self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


def check_executor(executor: str | None = None, workers: int | None = None,
                   scheduler: str | None = None, gpu_backend: str | None = None,
                   where: str = "--executor", backend_where: str = "--gpu-backend",
                   scheduler_where: str = "--scheduler") -> None:
    """Raise InputError naming the option for a choice that cannot run, before any run:
    an unknown executor, a gpu backend that cannot run here (:func:`check_gpu_backend`),
    options that contradict it (``--scheduler`` with another executor than dask, a
    gpu backend without the gpu executor, a negative ``--workers``)."""
    from demcal.errors import InputError

    if executor is not None and executor not in EXECUTORS:
        raise InputError(where, f"expected one of {', '.join(EXECUTORS)}, got {executor!r}")
    if workers is not None and (isinstance(workers, bool) or workers < 0):
        raise InputError("--workers", f"must be >= 0, got {workers!r}")
    if scheduler and executor not in (None, "dask"):
        raise InputError(scheduler_where, f"a Dask scheduler needs the dask executor, not "
                         f"{where} {executor}")
    if executor == "gpu":
        if workers == 0:
            raise InputError("--workers", "the gpu executor's batch width must be >= 1 "
                             "(0 means serial: --executor serial)")
        check_gpu_backend(gpu_backend or "cuda", backend_where)
    elif gpu_backend is not None:
        raise InputError(backend_where, f"applies to the gpu executor only ({where} gpu), "
                         f"not to {executor or 'the default executor'}")


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  executor: str | None = None, gpu_backend: str | None = None,
                  where: str = "--executor", backend_where: str = "--gpu-backend",
                  scheduler_where: str = "--scheduler"):
    """Without ``executor``: ``--scheduler ADDR|local`` -> Dask; ``--workers 0`` ->
    serial; else local processes. ``executor`` (one of :data:`EXECUTORS`) names it:
    ``"gpu"`` is a :class:`BatchExecutor` of ``gpu_backend`` (default ``"cuda"``) and
    batch width ``workers`` (default :data:`DEFAULT_WIDTH`); ``"dask"`` uses
    ``scheduler`` (default ``"local"``). Checked first (:func:`check_executor`)."""
    check_executor(executor, workers, scheduler, gpu_backend, where, backend_where,
                   scheduler_where)
    if executor == "gpu":
        return BatchExecutor(gpu_backend or "cuda", workers or DEFAULT_WIDTH,
                             where=backend_where)
    if executor == "dask" or (executor is None and scheduler):
        return DaskExecutor(scheduler or "local", workers=workers)
    if executor == "serial" or (executor is None and workers == 0):
        return SerialExecutor()
    return LocalExecutor(workers or None)
