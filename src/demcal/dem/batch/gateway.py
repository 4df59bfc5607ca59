"""Run many virtual tests at once, their simulations' chunks batched together.

Each task (a virtual test, unchanged: it builds its Simulation and calls ``run`` as
always) runs in a thread of its own. Whenever a task's Simulation needs a chunk of
time steps, it hands it to the :class:`Gateway` and waits; once every live task is
waiting (or has finished), the gateway packs all the waiting Simulations that can share
a launch (``pack.batch_key``: the same laws, time step, gravity, domain) into one
:class:`~demcal.dem.batch.pack.Batch`, advances them together (each replica to its own
step count or stop time; those that stop early are masked), writes them back, and
releases their tasks. The tasks' Python work between chunks (insertion, measurement,
decisions) therefore runs as it does on the CPU engine, and the simulations of a stage
advance in lockstep rounds.

Backends: ``"cuda"`` (numba-cuda, one cooperative launch per round, ``_cuda.py``) and
``"cpu"`` (the same phases, serial, ``_cpu.py``: the reference the tests check the
batched logic with; not a fast path). A replica that moves faster than the batch's
cells allow (``_phases.STATUS_TOO_FAST``) finishes its chunk on the CPU engine.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import threading
from collections import defaultdict

from demcal.dem import _arrays as A
from demcal.dem.batch import pack as P
from demcal.dem.batch._phases import STATUS_TOO_FAST
from demcal.dem.batch.context import set_gateway
from demcal.errors import InputError

BACKENDS = ("cpu", "cuda")


class BatchCancelled(RuntimeError):
    """The gateway was cancelled (:meth:`Gateway.cancel`): raised by a task's next chunk."""


class _Request:
    __slots__ = ("sim", "n_steps", "t_stop", "result", "error", "done", "thread")

    def __init__(self, sim, n_steps, t_stop):
        self.sim = sim
        self.n_steps = int(n_steps)
        self.t_stop = float(t_stop)
        self.result = None
        self.error = None
        self.done = False
        self.thread = threading.get_ident()


class _Task:
    """A task of :meth:`Gateway.start_task`: its thread, and whether it was stopped
    (then it no longer counts as live, and its next chunk raises)."""

    __slots__ = ("thread", "stopped")

    def __init__(self):
        self.thread = None
        self.stopped = None  # a BatchCancelled once stopped


class Gateway:
    """Collects the chunks of the simulations of many threads and runs them as batches.

    ``backend``: ``"cpu"`` or ``"cuda"``; ``max_steps``: the longest launch [steps].
    ``launches``, ``replica_steps``, ``sphere_steps`` count what it ran (for the
    benchmarks: sphere-steps per second).

    A round runs in the thread of one of its tasks, with the lock released: tasks can be
    started (a campaign submitting its next run), end or be stopped meanwhile without
    waiting for it. The tasks of a running round count as live and not waiting, and
    ``_busy`` keeps a second round from starting; a round that became due meanwhile is
    started by one of its waiting tasks once the first ends.
    """

    def __init__(self, backend="cpu", max_steps=5000):
        if backend not in BACKENDS:
            raise InputError("backend", f"expected one of {', '.join(BACKENDS)}, got {backend!r}")
        self.backend = backend
        self.max_steps = int(max_steps)
        self._cv = threading.Condition()
        self._live = 0
        self._waiting: list[_Request] = []
        self.launches = 0
        self.replica_steps = 0
        self.sphere_steps = 0
        self.max_width = 0
        self._driver = None
        self._busy = False  # a round is running (outside the lock)
        self._cancelled: BatchCancelled | None = None
        self._tasks: dict[cf.Future, _Task] = {}  # of start_task, until they end
        self._stopped: dict[int, BatchCancelled] = {}  # thread id -> why

    # --- the tasks' side -----------------------------------------------------------
    def register(self):
        with self._cv:
            self._live += 1

    def unregister(self):
        with self._cv:
            self._live -= 1
            self._cv.notify_all()  # the waiting tasks may now be all the live ones

    @contextlib.contextmanager
    def holding(self):
        """No round starts while this is held: the tasks started inside it share their
        first round (the holder counts as one more live task that is not waiting)."""
        self.register()
        try:
            yield self
        finally:
            self.unregister()

    def start_task(self, fn, args=(), kwargs=None, future=None, name=None) -> cf.Future:
        """Run ``fn(*args, **kwargs)`` in a new thread whose simulations join this
        gateway's rounds; returns a :class:`concurrent.futures.Future` of its value (or
        the exception it raised). ``future``: a pending future to resolve instead of a
        new one (a cancelled one is returned as it is). The task is registered before
        its thread starts, and unregistered after its future is resolved, so that a
        done-callback that starts the next task registers it before the rounds go on
        without this one."""
        f = future if future is not None else cf.Future()
        if not f.set_running_or_notify_cancel():
            return f
        kwargs = {} if kwargs is None else kwargs
        task = _Task()

        def work():
            with self._cv:
                task.thread = threading.get_ident()
                if task.stopped is not None:  # stopped before it began
                    self._stopped[task.thread] = task.stopped
            set_gateway(self)
            try:
                value = fn(*args, **kwargs)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller via the future
                f.set_exception(exc)
            else:
                f.set_result(value)
            finally:
                set_gateway(None)
                with self._cv:
                    self._tasks.pop(f, None)
                    self._stopped.pop(task.thread, None)
                    if task.stopped is None:  # a stopped task left the count already
                        self._live -= 1
                    self._cv.notify_all()

        t = threading.Thread(target=work, daemon=True, name=name or "demcal-batch")
        with self._cv:
            self._live += 1
            self._tasks[f] = task
        try:
            t.start()
        except BaseException:
            with self._cv:
                self._live -= 1
                self._tasks.pop(f, None)
                self._cv.notify_all()
            raise
        return f

    def stop_task(self, future, reason="the task was stopped") -> bool:
        """Stop the task of ``future`` (of :meth:`start_task`) as far as a thread can be:
        it leaves the batch at once (the others no longer wait for it) and its next
        chunk, or the one it waits for, raises :class:`BatchCancelled`; a round it is in
        finishes first. False if it had ended."""
        with self._cv:
            task = self._tasks.get(future)
            if task is None or task.stopped is not None:
                return False
            task.stopped = BatchCancelled(reason)
            if task.thread is not None:
                self._stopped[task.thread] = task.stopped
            self._live -= 1
            for q in [q for q in self._waiting if q.thread == task.thread]:
                self._waiting.remove(q)
                q.error, q.done = task.stopped, True
            self._cv.notify_all()
        return True

    def run_chunk(self, sim, n_steps, t_stop):
        """Called by ``Simulation._run_chunk`` in a task's thread: returns (steps done,
        status, info) once the batch it joined has run. The last task to wait runs the
        round."""
        req = _Request(sim, n_steps, t_stop)
        with self._cv:
            why = self._cancelled or self._stopped.get(req.thread)
            if why is not None:
                raise why
            self._waiting.append(req)
            while not req.done:
                if self._due():
                    self._run_round()
                else:
                    self._cv.wait()
        if req.error is not None:
            raise req.error
        return req.result

    def cancel(self, reason="the batch was cancelled"):
        """Fail every chunk waiting now and every later one with :class:`BatchCancelled`
        (a thread cannot be killed: each task ends at its next chunk, a round running
        now first finishes)."""
        with self._cv:
            self._cancelled = BatchCancelled(reason)
            for q in self._waiting:
                q.error, q.done = self._cancelled, True
            self._waiting = []
            self._cv.notify_all()

    # --- the rounds ----------------------------------------------------------------
    def _due(self):
        """With the lock held: every live task waits, and no round runs."""
        return not self._busy and bool(self._waiting) and len(self._waiting) >= self._live

    def _run_round(self):
        """With the lock held: run the waiting chunks, the lock released meanwhile."""
        reqs, self._waiting = self._waiting, []
        self._busy = True
        self._cv.release()
        try:
            self._round(reqs)
        except BaseException as exc:  # noqa: BLE001 - handed to every waiting task
            for q in reqs:
                if not q.done:
                    q.error = exc
        finally:
            self._cv.acquire()
            self._busy = False
        for q in reqs:
            q.done = True
        self._cv.notify_all()

    def _round(self, reqs):
        groups = defaultdict(list)
        for q in reqs:
            groups[P.batch_key(q.sim)].append(q)
        for group in groups.values():
            self._run_group(group)

    def _run_group(self, group):
        left = {id(q): q.n_steps for q in group}
        done = {id(q): 0 for q in group}
        todo = list(group)
        while todo:
            batch = P.pack([q.sim for q in todo],
                           [(min(left[id(q)], self.max_steps), q.t_stop) for q in todo])
            self._launch(batch)
            results = P.unpack(batch)
            again = []
            for q, (n, status, info) in zip(todo, results, strict=True):
                done[id(q)] += n
                left[id(q)] -= n
                self.replica_steps += n
                self.sphere_steps += n * q.sim.state.n_spheres
                if status in (A.STATUS_OVERFLOW, A.STATUS_WALL_OVERFLOW) or (
                        status == A.STATUS_OK and left[id(q)] > 0):
                    again.append(q)  # regions grown in unpack, or a launch's step limit
                    continue
                if status == STATUS_TOO_FAST:
                    q.sim._refresh_kinematics()
                    n2, status, info = q.sim._run_chunk(left[id(q)], q.t_stop, batched=False)
                    done[id(q)] += n2
                q.result = (done[id(q)], status, info)
                q.done = True
            todo = again

    def _launch(self, batch):
        self.launches += 1
        self.max_width = max(self.max_width, len(batch.sims))
        n = max(int(x) for x in batch.rep.n_target) if len(batch.sims) else 0
        if self.backend == "cpu":
            from demcal.dem.batch._cpu import run_batch_cpu

            run_batch_cpu(n, batch.normal, batch.rolling, batch.params, batch.rep, batch.cells,
                          batch.tables, batch.bodies, batch.spheres, batch.walls, batch.lists,
                          batch.work)
        else:
            if self._driver is None:
                from demcal.dem.batch._cuda import CudaDriver

                self._driver = CudaDriver()
            self._driver.run(n, batch)


def run_batched(tasks, backend="cpu", max_steps=5000, gateway=None):
    """Run the zero-argument callables ``tasks`` (each a virtual test) at once, their
    simulations batched; returns, in order, each task's value or the exception it raised.
    ``gateway``: a :class:`Gateway` to use (and read its counters afterwards)."""
    gw = gateway if gateway is not None else Gateway(backend, max_steps)
    with gw.holding():  # every task in the first round
        futures = [gw.start_task(fn, name=f"demcal-batch-{k}") for k, fn in enumerate(tasks)]
    return [f.exception() if f.exception() is not None else f.result() for f in futures]
