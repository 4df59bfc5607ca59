"""Simulation: a state, a model and scheduled operations, advanced by compiled chunks.

``Simulation.run`` advances the state in *chunks*: one compiled call
(``_chunk.run_chunk_kernel``) runs thousands of time steps (neighbour-list rebuilds
included) until the next scheduled operation, the end time, or an event that needs
Python (a buffer to grow, a body that left the domain, an overlap too large).
Operations (factories, writers, wall motions, user callbacks) run between chunks at
their trigger times. This module is the launcher: it owns the buffers (neighbour lists,
force sums), hands the kernels the named structures of ``_arrays.py`` and the laws'
parameter tuples of ``_laws.py``, and answers their status codes.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass

import numpy as np

from demcal.dem import _arrays as A
from demcal.dem._laws import law_params
from demcal.dem.errors import SimulationError
from demcal.dem.model import Model
from demcal.dem.state import State
from demcal.dem.timestep import DEFAULT_FRACTION, WARN_FRACTION
from demcal.errors import InputError, check_range

_THREADING_DONE = False

#: bounds of the adaptive skin, in units of the smallest sphere radius
SKIN_MIN, SKIN_MAX = 0.1, 1.5
#: cost of one list build over the cost per step of one metre of skin [m]: measured on
#: the funnel case (4165 spheres: a build 1.9 ms; forces 45 us/step for a 0.63 mm skin
#: over the skin-free list -> 1.9e-3 / (45e-6 / 0.63e-3) = 0.027 m)
SKIN_COST_RATIO = 0.027


def configure_threading(threads=None):
    """Prefer Numba's OpenMP threading layer (25-30 % faster than TBB on this workload).

    Must run before the first parallel kernel executes; falls back to Numba's default
    when the OpenMP layer cannot be loaded. ``threads`` sets the number of threads.
    """
    global _THREADING_DONE
    import numba

    if not _THREADING_DONE:
        _THREADING_DONE = True
        if os.environ.get("NUMBA_THREADING_LAYER") is None and \
                numba.config.THREADING_LAYER == "default":
            try:
                from numba.np.ufunc import omppool  # noqa: F401

                numba.config.THREADING_LAYER = "omp"
            except Exception:  # pragma: no cover - depends on the installation
                pass
    if threads is not None:
        n = int(threads)
        if n < 1:
            raise InputError("threads", f"must be >= 1, got {threads!r}")
        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    return numba.get_num_threads()


@dataclass
class _Op:
    fn: object
    every: float | None
    steps: int | None
    next_t: float
    next_step: int


@dataclass
class RunResult:
    """What :meth:`Simulation.run` did: end time [s], steps, reason, wall time [s]."""

    t: float
    steps: int
    reason: str
    wall_s: float


class Simulation:
    """Run a :class:`Model`.

    Parameters
    ----------
    model : Model from :meth:`ModelBuilder.finalize`
    dt : float [s] or None: None = 20 % of the Rayleigh step of the smallest sphere.
        A warning is issued above 40 % of it.
    skin : float [m] or None: Verlet skin of the neighbour lists, fixed; None = adaptive,
        between 0.1 and 1.5 x the smallest radius (0.7 x at the start): at each build the
        skin that balances the cost of builds against the length of the lists at the
        present rate of motion, s = sqrt(K rate) (K = SKIN_COST_RATIO), and a resting
        system rebuilds once with a thinner skin. Lists are rebuilt when the two bodies that
        moved most since the last build moved more than the skin together (or the fastest
        body plus the walls): the lists are exact whatever the skin.
    threads : int or None: Numba threads (None = Numba's current setting).
    max_chunk_steps : int: the longest compiled call between two Python checks.
    sort_every : int or None: with at least ``sort_min_bodies`` bodies, sort the bodies in
        space every this many steps (between chunks): neighbours then sit close in memory
        and each thread owns one region, so that little data moves between the cores.
        Body *indices* change then; ``state.body_id`` stays. None = never.
    sort_min_bodies : int: below this many bodies the order is left alone.
    """

    def __init__(self, model: Model, dt=None, skin=None, threads=None, max_chunk_steps=5000,
                 sort_every=2000, sort_min_bodies=256):
        if not isinstance(model, Model):
            raise InputError("model", "expected a Model from ModelBuilder.finalize()")
        self.model = model
        t_r = model.rayleigh_time_step()
        self.rayleigh_time_step = t_r
        if dt is None:
            if not math.isfinite(t_r):
                raise InputError("dt", "no templates to derive a time step from; give dt")
            dt = DEFAULT_FRACTION * t_r
        self.dt = check_range("dt", dt, 0.0, None, lo_open=True)
        if math.isfinite(t_r) and self.dt > WARN_FRACTION * t_r:
            warnings.warn(
                f"dt = {self.dt:.3g} s is {100 * self.dt / t_r:.0f} % of the Rayleigh time "
                f"step {t_r:.3g} s (above {100 * WARN_FRACTION:.0f} %); contacts may be "
                "unstable", RuntimeWarning, stacklevel=2)
        r_min = model.min_sphere_radius()
        r_ref = r_min if math.isfinite(r_min) else 1e-3 / 0.7
        if skin is None:
            self._skin_range = (SKIN_MIN * r_ref, SKIN_MAX * r_ref)
            skin = 0.7 * r_ref
        else:
            skin = check_range("skin", skin, 0.0, None, lo_open=True)
            self._skin_range = (skin, skin)
        self._skin0 = float(skin)
        self.threads = configure_threading(threads)
        self.max_chunk_steps = int(max_chunk_steps)
        if sort_every is not None:
            sort_every = int(check_range("sort_every", sort_every, 1))
        self.sort_every = sort_every
        self.sort_min_bodies = int(check_range("sort_min_bodies", sort_min_bodies, 2))
        self._last_sort = -(10 ** 18)
        self.n_sorts = 0
        self.state = State()
        self.state.walls = model.walls.copy()
        self._ops: list[_Op] = []
        self.history: list[dict] = []
        self.stop_reason = None
        self.n_removed = 0
        self._work = None
        self._nchunk = max(1, self.threads)
        self._init_params()
        self._init_lists()
        if model.bodies:
            b = model.bodies
            self.add_bodies([x.template for x in b], [x.position for x in b],
                            [x.quat for x in b], [x.velocity for x in b],
                            [x.omega for x in b], fixed=[x.fixed for x in b])
        for f in model.factories:
            self.attach(f.insert, every=getattr(f, "interval", 0.01), at_start=True)

    # --- setup --------------------------------------------------------------------------
    def _init_params(self):
        m = self.model
        if m.domain is None:
            lo, hi = np.full(3, -np.inf), np.full(3, np.inf)
        else:
            lo, hi = (np.array(x, dtype=np.float64) for x in m.domain)
        skin_min, skin_max = self._skin_range
        g = [float(x) for x in m.gravity]
        self._params = A.Params(
            dt=float(self.dt), gx=g[0], gy=g[1], gz=g[2], domain_lo=lo, domain_hi=hi,
            max_overlap=float(m.max_overlap_ratio),
            r_max=max((float(t.radii.max()) for t in m.templates), default=1e-3),
            skin_min=float(skin_min), skin_max=float(skin_max), skin_k=SKIN_COST_RATIO)
        book = np.zeros(A.N_BOOK, np.int64)
        book[A.BOOK_FORCE_REBUILD] = 1
        self._run = A.RunState(time=self.state.time, step=self.state.steps,
                               skin=np.array([self._skin0]), wall_disp=np.zeros(1), book=book,
                               wall_impulse=np.zeros((self.state.walls.n_groups, 3)))
        self._normal, self._rolling = law_params(m)
        tb = m.tables
        self._tables = A.Tables(*(np.ascontiguousarray(tb[k]) for k in A.Tables._fields))

    def _init_lists(self, cap=1024, wcap=256):
        ns = self.state.n_spheres
        rows = [np.zeros(ns + 1, np.int64) for _ in range(4)]
        empty = A.ContactList(np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros((0, 6)),
                              np.zeros(0, np.uint8))
        self._pairs, self._old_pairs, self._wlist, self._old_walls = (
            empty._replace(row=r) for r in rows)
        self._wgap = np.zeros(0)
        self._alloc_slots(cap, wcap)
        self._chunk = np.zeros(self._nchunk + 1, np.int64)
        self._bchunk = np.zeros(self._nchunk + 1, np.int64)
        self._old_of_new = np.arange(ns, dtype=np.int64)
        self._alloc_work()

    def _alloc_slots(self, cap, wcap, keep=False):
        """Room for ``cap`` pair and ``wcap`` wall slots (the contents kept if ``keep``)."""
        def grow(old, n, shape=()):
            new = np.zeros((n, *shape), old.dtype)
            if keep:
                new[: len(old)] = old
            return new

        def grown(lst, n):
            return lst._replace(nbr=grow(lst.nbr, n), hist=grow(lst.hist, n, (6,)),
                                touch=grow(lst.touch, n))

        self._pairs = grown(self._pairs, cap)
        self._old_pairs = grown(self._old_pairs, cap)
        self._wlist = grown(self._wlist, wcap)
        self._old_walls = grown(self._old_walls, wcap)
        self._wgap = grow(self._wgap, wcap)

    def _alloc_work(self):
        ns = self.state.n_spheres
        nc = self._nchunk
        # per-body force, torque, rolling torque and stick capacity of each chunk
        acc = np.zeros((nc, self.state.n_bodies, A.N_ACC))
        stats = self._work.stats if self._work is not None else np.zeros((nc, A.N_STAT))
        wall_force = np.zeros((nc, self.state.walls.n_groups, 3))
        self._work = A.Work(acc, stats, np.zeros(ns, np.int64), wall_force)  # stats kept

    # --- bodies -------------------------------------------------------------------------
    def add_bodies(self, template_ids, positions, quats=None, velocities=None, omegas=None,
                   fixed=None):
        """Insert bodies between chunks (centres of mass [m], template-frame quats).

        Existing contacts keep their history; the neighbour lists are rebuilt before
        the next step. Returns the new body indices.
        """
        ids = np.asarray(template_ids, dtype=np.int64).reshape(-1)
        n = len(ids)
        nt = len(self.model.templates)
        if n and (ids.min() < 0 or ids.max() >= nt):
            raise InputError("template_ids", f"template ids must be in [0, {nt - 1}]")
        quats = np.tile([1.0, 0, 0, 0], (n, 1)) if quats is None else quats
        velocities = np.zeros((n, 3)) if velocities is None else velocities
        omegas = np.zeros((n, 3)) if omegas is None else omegas
        st = self.state
        saved = self._save_list()
        ns0 = st.n_spheres
        idx = st.add_bodies(self.model.templates, ids, positions, quats, velocities, omegas,
                            fixed)
        old_of_new = np.full(st.n_spheres, -1, np.int64)
        old_of_new[:ns0] = np.arange(ns0)
        self._restore_list(saved, old_of_new)
        self._alloc_work()
        self._refresh_kinematics()
        return idx

    def remove_bodies(self, index):
        """Delete bodies ``index``; the other contacts keep their history."""
        self._reindex(lambda: self.state.remove_bodies(index))

    def _reindex(self, change):
        """Apply ``change()`` (a state change returning the old sphere index of each new
        sphere) and carry the contact history through it."""
        saved = self._save_list()
        old_sphere = change()
        self._restore_list(saved, old_sphere)
        self._alloc_work()
        self._refresh_kinematics()

    def _save_list(self):
        """The current lists, in the current indexing (or the pending old ones)."""
        book = self._run.book
        if book[A.BOOK_FORCE_REBUILD] == 2:
            # a change is pending: the old list is already in the old buffers
            ns_old = int(book[A.BOOK_NOLD])
            pairs, walls = self._old_pairs, self._old_walls
            remap = self._old_of_new
        else:
            ns_old = self.state.n_spheres
            pairs, walls = self._pairs, self._wlist
            remap = None

        def taken(lst):  # rows and slots of the ns_old spheres, copied
            n = int(lst.row[ns_old])
            return A.ContactList(lst.row[: ns_old + 1].copy(), lst.nbr[:n].copy(),
                                 lst.hist[:n].copy(), lst.touch[:n].copy())

        return ns_old, taken(pairs), taken(walls), remap

    def _restore_list(self, saved, old_of_new):
        """Put the saved list in the old buffers; the next step rebuilds and carries the
        history through ``old_of_new`` (new sphere -> old sphere index, -1 = new)."""
        ns_old, pairs, walls, remap = saved
        if remap is not None:  # compose with the pending remap
            old_of_new = np.where(old_of_new >= 0, remap[np.maximum(old_of_new, 0)], -1)
        ns = self.state.n_spheres

        def restored(buf, lst):  # buf's slot buffers with lst's slots, rows for ns spheres
            row = np.zeros(max(ns, ns_old) + 1, np.int64)
            row[: ns_old + 1] = lst.row
            n = len(lst.nbr)
            buf.nbr[:n], buf.hist[:n], buf.touch[:n] = lst.nbr, lst.hist, lst.touch
            return buf._replace(row=row)

        self._pairs = self._pairs._replace(row=np.zeros(ns + 1, np.int64))
        self._wlist = self._wlist._replace(row=np.zeros(ns + 1, np.int64))
        self._old_pairs = restored(self._old_pairs, pairs)
        self._old_walls = restored(self._old_walls, walls)
        self._old_of_new = np.ascontiguousarray(old_of_new, dtype=np.int64)
        self._run.book[A.BOOK_NOLD] = ns_old
        self._run.book[A.BOOK_FORCE_REBUILD] = 2

    def sort_bodies(self, order=None):
        """Reorder the bodies now, keeping every contact history; ``state.body_id`` stays.

        ``order`` (new body k = old body order[k]) or, by default, the spatial order used
        every ``sort_every`` steps: coarse cells of two neighbour-cell widths, the axis of
        the largest extent of the bodies most significant, so that the equal-work ranges
        of the threads are slabs across that axis and neighbours within a slab are close
        in memory."""
        st = self.state
        if order is not None:
            self._permute(np.asarray(order, dtype=np.int64))
            return
        if st.n_bodies < 2:
            return
        p = st.body_pos
        ok = np.all(np.isfinite(p), axis=1)
        lo = p[ok].min(axis=0) if ok.any() else np.zeros(3)
        ext = (p[ok].max(axis=0) - lo) if ok.any() else np.ones(3)
        h = 2.0 * (2.0 * self._params.r_max + self._skin0)
        c = np.floor((np.where(ok[:, None], p, lo) - lo) / h).astype(np.int64)
        ax = np.argsort(ext)  # ascending: lexsort takes its last key as the primary
        order = np.lexsort((c[:, ax[0]], c[:, ax[1]], c[:, ax[2]]))
        self._last_sort = self.step_count
        if not np.array_equal(order, np.arange(st.n_bodies)):
            self._permute(order)

    def _permute(self, order):
        self._reindex(lambda: self.state.permute_bodies(order))
        self.n_sorts += 1

    def _maybe_sort(self):
        if (self.sort_every is not None and self.state.n_bodies >= self.sort_min_bodies
                and self.step_count - self._last_sort >= self.sort_every):
            self.sort_bodies()

    # --- operations ---------------------------------------------------------------------
    def attach(self, operation, every=None, steps=None, at_start=False):
        """Run ``operation(sim)`` every ``every`` seconds or every ``steps`` steps.

        With neither, it runs once per chunk. ``at_start`` also runs it at the current
        time before the first step.
        """
        if every is not None:
            every = check_range("every", every, 0.0, None, lo_open=True)
        if steps is not None:
            steps = int(check_range("steps", steps, 1))
        t0 = self.t if at_start else self.t + (every or 0.0)
        s0 = self.step_count + (0 if at_start or steps is None else steps)
        self._ops.append(_Op(operation, every, steps, t0, s0))
        return operation

    @property
    def skin(self) -> float:
        """The Verlet skin [m] of the current neighbour lists."""
        return float(self._run.skin[0])

    @property
    def t(self) -> float:
        """Simulated time [s] (the state's clock, ``state.t``)."""
        return self.state.t

    @property
    def step_count(self) -> int:
        """Time steps taken (``state.step_count``)."""
        return self.state.step_count

    @property
    def wall_impulse(self) -> np.ndarray:
        """(ng, 3) [N s]: the contact impulse on each wall group (user-level wall k is
        group k), the sum of F dt over the steps since :meth:`reset_wall_impulse` (or the
        start); F is the reaction of the spheres' wall contacts, summed in the force
        kernel. A copy. Divided by the elapsed time it is the time-averaged force."""
        return self._run.wall_impulse.copy()

    def reset_wall_impulse(self):
        """Zero :attr:`wall_impulse` (start of a sampling interval)."""
        self._run.wall_impulse[:] = 0.0

    @property
    def n_rebuilds(self) -> int:
        """Neighbour-list builds so far."""
        return int(self._run.book[A.BOOK_NREBUILD])

    def _due_ops(self, final=False):
        eps = 0.5 * self.dt
        for op in self._ops:
            if op.every is None and op.steps is None:
                op.fn(self)
                continue
            due = False
            if op.every is not None and self.t >= op.next_t - eps:
                due = True
                while op.next_t <= self.t + eps:
                    op.next_t += op.every
            if op.steps is not None and self.step_count >= op.next_step:
                due = True
                while op.next_step <= self.step_count:
                    op.next_step += op.steps
            if due:
                op.fn(self)

    def _next_event(self, t_end):
        t_next = t_end
        s_next = self.step_count + self.max_chunk_steps
        for op in self._ops:
            if op.every is not None:
                t_next = min(t_next, op.next_t)
            if op.steps is not None:
                s_next = min(s_next, op.next_step)
        return t_next, s_next

    # --- running ------------------------------------------------------------------------
    def _structures(self):
        """The named structures of the kernels (``_arrays.py``), views of the state, the
        walls and the buffers, matched by field name."""
        st = self.state
        wa = st.walls
        bodies = A.Bodies(*(getattr(st, f) for f in A.Bodies._fields))
        spheres = A.Spheres(*(getattr(st, f) for f in A.Spheres._fields))
        walls = A.Walls(*(getattr(wa, f) for f in A.Walls._fields[:-1]), self._group_extent())
        lists = A.Lists(self._pairs, self._old_pairs, self._wlist, self._old_walls, self._wgap,
                        self._old_of_new, self._chunk, self._bchunk)
        return bodies, spheres, walls, lists

    def _group_extent(self):
        """Distance bound [m] from each group's pivot to any wall point near a sphere."""
        wa = self.state.walls
        ng = wa.n_groups
        if ng == 0:
            return np.zeros(0)
        st = self.state
        if st.n_spheres:
            lo = st.sphere_pos.min(axis=0) - 0.1
            hi = st.sphere_pos.max(axis=0) + 0.1
        else:
            lo = hi = np.zeros(3)
        if self.model.domain is not None:
            lo = np.minimum(lo, self.model.domain[0])
            hi = np.maximum(hi, self.model.domain[1])
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        d = np.linalg.norm(corners[None, :, :] - wa.group_pivot[:, None, :], axis=2)
        return np.ascontiguousarray(d.max(axis=1))

    def _check_rotation(self):
        """A NaN or infinite orientation or angular momentum stops the run: a body's
        spheres then have no position, touch nothing and fall through every wall while
        its centre stays finite (the domain check sees only centres)."""
        st = self.state
        for name, what in (("body_principal_to_world", "orientation (quaternion)"),
                           ("body_angmom", "angular momentum"), ("body_omega",
                                                                 "angular velocity")):
            bad = ~np.all(np.isfinite(getattr(st, name)), axis=1)
            if bad.any():
                b = int(np.flatnonzero(bad)[0])
                self.stop_reason = (f"body {b} (id {int(st.body_id[b])}): its {what} is not "
                                    f"finite at t = {self.t:.6g} s "
                                    f"({np.array2string(getattr(st, name)[b], precision=4)})")
                raise SimulationError(self.stop_reason)

    def _refresh_kinematics(self):
        st = self.state
        if st.n_bodies == 0:
            return
        from demcal.dem._integrate import kinematics_kernel

        bodies = A.Bodies(*(getattr(st, f) for f in A.Bodies._fields))
        spheres = A.Spheres(*(getattr(st, f) for f in A.Spheres._fields))
        # no look-ahead: the chunk adds it
        kinematics_kernel(bodies, spheres, 0.0, np.zeros(st.n_bodies), self._nchunk)

    def _run_chunk(self, n_steps, t_stop, batched=True):
        from demcal.dem._chunk import run_chunk_kernel
        from demcal.dem.batch.context import current_gateway

        st = self.state
        while True:
            if st.n_spheres == 0:
                # nothing to integrate: only the clock and the walls advance
                n = max(0, min(n_steps, int(round((t_stop - self.t) / self.dt))))
                wa = st.walls
                for _ in range(n):
                    if wa.n_groups:
                        wa.advance(self.t, self.dt)
                    st.time[0] += self.dt
                    st.steps[0] += 1
                return n, A.STATUS_OK if n == n_steps else A.STATUS_STOP_TIME, 0
            gateway = current_gateway() if batched else None
            if gateway is not None:
                # a batch of replicas (demcal.dem.batch): this chunk runs with the others'
                return gateway.run_chunk(self, n_steps, t_stop)
            done, status, info = run_chunk_kernel(
                n_steps, t_stop, self._normal, self._rolling, self._params, self._run,
                self._tables, *self._structures(), self._work)
            if status == A.STATUS_OVERFLOW:
                self._alloc_slots(int(1.5 * info) + 64, len(self._wlist.nbr), keep=True)
            elif status == A.STATUS_WALL_OVERFLOW:
                self._alloc_slots(len(self._pairs.nbr), int(1.5 * info) + 64, keep=True)
            else:
                return done, status, info
            n_steps -= done

    def run(self, t_end, stop_when=None, progress=None) -> RunResult:
        """Advance to simulated time ``t_end`` [s].

        ``stop_when(sim) -> bool`` is checked between chunks; ``progress(sim)`` is called
        after each chunk. Raises :class:`SimulationError` (with a clear reason) when an
        overlap exceeds ``max_overlap_ratio`` or a body leaves the domain.
        """
        t_end = check_range("t_end", t_end, 0.0)
        configure_threading(self.threads)
        t0 = time.perf_counter()
        s0 = self.step_count
        reason = "t_end"
        self._due_ops()
        while self.t < t_end - 0.5 * self.dt:
            t_next, s_next = self._next_event(t_end)
            n = max(1, s_next - self.step_count)
            if t_next <= self.t + 0.5 * self.dt:
                t_next = self.t + self.dt
            self._maybe_sort()
            done, status, info = self._run_chunk(n, t_next)
            self._refresh_kinematics()
            self._check_rotation()
            if status == A.STATUS_OVERLAP:
                ov = float(self._work.stats[:, 0].max())
                self.stop_reason = (
                    f"overlap/radius {ov:.3g} exceeds max_overlap_ratio "
                    f"{self.model.max_overlap_ratio:g} at t = {self.t:.6g} s: the time step "
                    f"(dt = {self.dt:.3g} s) is too large or the contact too soft")
                raise SimulationError(self.stop_reason)
            if status == A.STATUS_LEFT and self.model.on_leave == "remove":
                lo, hi = self.model.domain if self.model.domain else (None, None)
                p = self.state.body_pos
                out = ~np.all(np.isfinite(p), axis=1)
                if out.any():  # a blown-up body did not leave: it stops the run
                    b = int(np.flatnonzero(out)[0])
                    self.stop_reason = (f"body {b} (id {int(self.state.body_id[b])}): its "
                                        f"position is not finite at t = {self.t:.6g} s "
                                        f"({np.array2string(p[b], precision=4)})")
                    raise SimulationError(self.stop_reason)
                if lo is not None:
                    out |= np.any(p < lo, axis=1) | np.any(p > hi, axis=1)
                self.remove_bodies(np.nonzero(out)[0])
                self.n_removed += int(out.sum())
                status = A.STATUS_OK
            if status == A.STATUS_LEFT:
                p = self.state.body_pos[info]
                self.stop_reason = (f"body {info} left the domain at t = {self.t:.6g} s "
                                    f"(position {np.array2string(p, precision=4)} m)")
                raise SimulationError(self.stop_reason)
            self._due_ops()
            if progress is not None:
                progress(self)
            if stop_when is not None and stop_when(self):
                reason = "stop_when"
                break
        self.stop_reason = reason
        return RunResult(self.t, self.step_count - s0, reason, time.perf_counter() - t0)

    # --- diagnostics --------------------------------------------------------------------
    def diagnostics(self) -> dict:
        """Kinetic energies [J], largest overlap/radius, coordination, bodies, time [s].

        ``coordination`` = 2 x (sphere-sphere contacts between bodies) / bodies;
        ``wall_contacts`` the number of sphere-wall contacts; ``rebuilds`` the number of
        neighbour-list builds so far; values from the last computed step.
        """
        st = self.state
        et, er = st.kinetic_energy()
        nb = st.n_bodies
        stats = self._work.stats
        npair = float(stats[:, 1].sum())
        return {
            "t": self.t,
            "kinetic_translational": et,
            "kinetic_rotational": er,
            "max_overlap_ratio": float(stats[:, 0].max()) if nb else 0.0,
            "coordination": 2.0 * npair / nb if nb else 0.0,
            "wall_contacts": int(stats[:, 2].sum()),
            "n_bodies": nb,
            "n_spheres": st.n_spheres,
            "steps": self.step_count,
            "rebuilds": self.n_rebuilds,
        }

    def record_diagnostics(self, every_steps):
        """Append :meth:`diagnostics` to ``self.history`` every ``every_steps`` steps."""
        return self.attach(lambda sim: sim.history.append(sim.diagnostics()), steps=every_steps)
