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

import threading
from collections import defaultdict

from demcal.dem import _arrays as A
from demcal.dem.batch import pack as P
from demcal.dem.batch._phases import STATUS_TOO_FAST
from demcal.dem.batch.context import set_gateway
from demcal.errors import InputError

BACKENDS = ("cpu", "cuda")


class _Request:
    __slots__ = ("sim", "n_steps", "t_stop", "result", "error", "done")

    def __init__(self, sim, n_steps, t_stop):
        self.sim = sim
        self.n_steps = int(n_steps)
        self.t_stop = float(t_stop)
        self.result = None
        self.error = None
        self.done = False


class Gateway:
    """Collects the chunks of the simulations of many threads and runs them as batches.

    ``backend``: ``"cpu"`` or ``"cuda"``; ``max_steps``: the longest launch [steps].
    ``launches``, ``replica_steps``, ``sphere_steps`` count what it ran (for the
    benchmarks: sphere-steps per second).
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

    # --- the tasks' side -----------------------------------------------------------
    def register(self):
        with self._cv:
            self._live += 1

    def unregister(self):
        with self._cv:
            self._live -= 1
            self._maybe_launch()

    def run_chunk(self, sim, n_steps, t_stop):
        """Called by ``Simulation._run_chunk`` in a task's thread: returns (steps done,
        status, info) once the batch it joined has run."""
        req = _Request(sim, n_steps, t_stop)
        with self._cv:
            self._waiting.append(req)
            self._maybe_launch()
            while not req.done:
                self._cv.wait()
        if req.error is not None:
            raise req.error
        return req.result

    # --- the rounds ----------------------------------------------------------------
    def _maybe_launch(self):
        """With the lock held: when every live task waits, run their chunks."""
        if not self._waiting or len(self._waiting) < self._live:
            return
        reqs, self._waiting = self._waiting, []
        try:
            self._round(reqs)
        except BaseException as exc:  # noqa: BLE001 - handed to every waiting task
            for q in reqs:
                if not q.done:
                    q.error = exc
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
    out = [None] * len(tasks)

    def work(k, fn):
        set_gateway(gw)
        try:
            out[k] = fn()
        except BaseException as exc:  # noqa: BLE001 - returned to the caller
            out[k] = exc
        finally:
            set_gateway(None)
            gw.unregister()

    threads = []
    for k, fn in enumerate(tasks):
        gw.register()
        threads.append(threading.Thread(target=work, args=(k, fn), daemon=True,
                                        name=f"demcal-batch-{k}"))
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return out
