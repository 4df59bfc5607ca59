"""Many :class:`~demcal.dem.simulation.Simulation` s in one flat set of arrays, and back.

:func:`pack` lays the replicas' bodies, spheres, walls and pair tables end to end
(indices made global, each replica's materials its own block of one block-diagonal
pair table) and carries each one's contact history in the form its own neighbour lists
hold it (the current list, or the previous one with the remap of a pending insertion,
removal or sort), so that the batch's first list build finds it as the CPU engine's
would. :func:`unpack` writes the batch back into each Simulation: its state, its wall
poses and impulse, its clock and its lists (the batch's *full* lists, which the CPU
engine reads as history only: the next CPU chunk rebuilds them first). Between two
batched chunks every Simulation is therefore a complete CPU simulation again, and its
Python operations (insertion, removal, sorting, writers, wall motions) run unchanged.

The named structures here extend those of ``_arrays.py`` (no Numba here).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from demcal.dem import _arrays as A
from demcal.dem.batch._phases import TILE
from demcal.errors import InputError

#: hashed cell buckets per replica (a power of two)
N_BUCKETS = 4096
#: pair slots per sphere a replica's first region holds (it grows on overflow)
SLOTS_PER_SPHERE = 16
WALL_SLOTS_PER_SPHERE = 4
#: the smallest regions
MIN_SLOTS = 64
MIN_WALL_SLOTS = 16


class Replicas(NamedTuple):
    """Per replica r (R): ``body_first``, ``sphere_first``, ``wall_first``,
    ``group_first`` (R + 1,) int64 its ranges; ``slot_first``, ``wslot_first`` (R + 1,)
    its pair and wall slot regions; ``n_target`` int64 the steps asked, ``t_stop`` [s];
    ``dt`` [s] its time step; ``done`` int64 steps done; ``status``, ``info`` int64 why it stopped
    (``_arrays.STATUS_*``, ``_phases.STATUS_TOO_FAST``); ``active``, ``building``,
    ``force_build``, ``first`` uint8; ``time`` [s], ``step`` int64 its clock; ``skin``
    [m]; ``wall_disp`` [m] the walls' displacement bound since its build; ``near`` [m];
    ``v_top``, ``w_top`` [m/s] the bodies' and walls' speed bounds; ``n_builds``,
    ``build_step`` int64; ``stats`` (R, 3) the largest overlap ratio, pair and wall
    contacts of its last step; ``wall_impulse`` (R, ng, 3) [N s] since the pack;
    ``skin_cap`` [m] the largest skin the cells allow; ``tile_first`` (R + 1,) its tiles
    (``_phases.TILE`` spheres each) of the two-level sums over its spheres."""

    body_first: np.ndarray
    sphere_first: np.ndarray
    wall_first: np.ndarray
    group_first: np.ndarray
    slot_first: np.ndarray
    wslot_first: np.ndarray
    n_target: np.ndarray
    t_stop: np.ndarray
    dt: np.ndarray
    done: np.ndarray
    status: np.ndarray
    info: np.ndarray
    active: np.ndarray
    building: np.ndarray
    force_build: np.ndarray
    first: np.ndarray
    time: np.ndarray
    step: np.ndarray
    skin: np.ndarray
    wall_disp: np.ndarray
    near: np.ndarray
    v_top: np.ndarray
    w_top: np.ndarray
    n_builds: np.ndarray
    build_step: np.ndarray
    stats: np.ndarray
    wall_impulse: np.ndarray
    skin_cap: float
    tile_first: np.ndarray


class BatchCells(NamedTuple):
    """The cell sort: ``count``, ``start``, ``cursor`` (R M,) int64 per bucket of each
    replica; ``sorted`` (ns,) int64 the spheres in bucket order; ``cell`` (ns, 3) int64
    and ``bucket`` (ns,) int64 each sphere's; ``n_buckets`` M; ``cell_size`` [m]."""

    count: np.ndarray
    start: np.ndarray
    cursor: np.ndarray
    sorted: np.ndarray
    cell: np.ndarray
    bucket: np.ndarray
    n_buckets: int
    cell_size: float


class BatchLists(NamedTuple):
    """The full neighbour lists (``_arrays.ContactList``: each pair in both spheres'
    rows, partners sorted; a replica's slots in its region) and the old ones whose
    history a build carries (``n_old`` (1,) their rows, ``old_of_new`` (ns,) each
    sphere's index in them, -1 = new); ``count``, ``wcount`` (ns,) int64 slots used;
    ``ncount``, ``nwcount`` (ns,) the next build's, before it is committed;
    ``sphere_replica`` (ns,), ``body_replica`` (nb,) int64."""

    pairs: A.ContactList
    old_pairs: A.ContactList
    walls: A.ContactList
    old_walls: A.ContactList
    count: np.ndarray
    wcount: np.ndarray
    ncount: np.ndarray
    nwcount: np.ndarray
    n_old: np.ndarray
    old_of_new: np.ndarray
    sphere_replica: np.ndarray
    body_replica: np.ndarray


class BatchWork(NamedTuple):
    """Scratch: ``sphere_acc`` (ns, N_ACC) each sphere's sums about its body's centre of
    mass; ``sphere_wall`` (ns, ng, 3) [N] its walls' reactions per group;
    ``sphere_stats`` (ns, 3) its overlap ratio, pair and wall contacts; ``sink`` an
    unused partner buffer; ``body_speed2`` (nb,) [m^2/s^2]; ``body_out`` (nb,) uint8;
    ``body_inv`` (nb, 4); ``body_reach`` (nb,) [m]; per tile (nt): ``tile_replica``
    int64, ``tile_stats`` (nt, 3) and ``tile_wall`` (nt, ng, 3), the first level of the
    replicas' sums."""

    sphere_acc: np.ndarray
    sphere_wall: np.ndarray
    sphere_stats: np.ndarray
    sink: np.ndarray
    body_speed2: np.ndarray
    body_out: np.ndarray
    body_inv: np.ndarray
    body_reach: np.ndarray
    tile_replica: np.ndarray
    tile_stats: np.ndarray
    tile_wall: np.ndarray


class Batch(NamedTuple):
    """Everything one launch receives, and the Simulations it came from."""

    sims: list
    normal: tuple
    rolling: tuple
    params: A.Params
    rep: Replicas
    cells: BatchCells
    tables: A.Tables
    bodies: A.Bodies
    spheres: A.Spheres
    walls: A.Walls
    lists: BatchLists
    work: BatchWork


def batch_key(sim) -> tuple:
    """What replicas of one launch must share: the laws, gravity, the domain, the
    overlap limit, and the number of wall groups and materials. Each replica's own time
    step and skin (its grains' drawn sizes set both), pair values, walls and wall
    motions may differ: the replicas advance step by step together, each by its own dt,
    each to its own stop."""
    p = sim._params
    return (type(sim._normal).__name__, tuple(sim._normal), type(sim._rolling).__name__,
            tuple(sim._rolling), p.gx, p.gy, p.gz, tuple(p.domain_lo), tuple(p.domain_hi),
            p.max_overlap, sim.state.walls.n_groups,
            sim._tables.e_star.shape[0])


def _current_history(sim):
    """(ns_old, pairs, walls, old_of_new): the list whose history the next build carries,
    in its own indexing, and each sphere's index in it (the CPU rebuild's view)."""
    book = sim._run.book
    ns = sim.state.n_spheres
    if book[A.BOOK_FORCE_REBUILD] == 2:
        ns_old = int(book[A.BOOK_NOLD])
        return ns_old, sim._old_pairs, sim._old_walls, sim._old_of_new[:ns].copy()
    return ns, sim._pairs, sim._wlist, np.arange(ns, dtype=np.int64)


def _cat(arrays, dtype=None, shape=()):
    arrays = [np.asarray(a) for a in arrays]
    if not arrays or sum(len(a) for a in arrays) == 0:
        return np.zeros((0, *shape), dtype or np.float64)
    return np.ascontiguousarray(np.concatenate(arrays), dtype=dtype)


def pack(sims, requests) -> Batch:
    """One :class:`Batch` of ``sims`` (Simulations of one :func:`batch_key`), each to run
    ``requests[r] = (n_steps, t_stop)``.

    Each Simulation gets what its own chunk runner computes first: the sphere
    kinematics half a step ahead, its bodies' and walls' speed bounds.
    """
    from demcal.dem._chunk import _bodies_speed_bound
    from demcal.dem._integrate import body_reach_kernel, inverse_mass_kernel, kinematics_kernel
    from demcal.dem._walls import walls_speed_bound

    keys = {batch_key(s) for s in sims}
    if len(keys) != 1:
        raise InputError("sims", "the replicas of one launch must share laws, gravity, "
                         "domain, overlap limit, wall groups and materials")
    R = len(sims)
    s0 = sims[0]
    params = s0._params
    nm = s0._tables.e_star.shape[0]
    ng = s0.state.walls.n_groups
    structs, reach, inv, v_top, w_top = [], [], [], [], []
    for sim in sims:
        st = sim.state
        bodies, spheres, walls, _ = sim._structures()
        b_reach = np.empty(st.n_bodies)
        body_reach_kernel(bodies.body_first, bodies.body_count, spheres.sphere_local,
                          spheres.sphere_radius, b_reach)
        kinematics_kernel(bodies, spheres, 0.5 * sim._params.dt, b_reach, 1)
        b_inv = np.empty((st.n_bodies, 4))
        inverse_mass_kernel(bodies.body_mass, bodies.body_inertia, b_inv)
        structs.append((bodies, spheres, walls))
        reach.append(b_reach)
        inv.append(b_inv)
        v_top.append(_bodies_speed_bound(bodies, b_reach) if st.n_bodies else 0.0)
        w_top.append(walls_speed_bound(walls) if ng else 0.0)

    nb = np.array([s.state.n_bodies for s in sims], np.int64)
    ns = np.array([s.state.n_spheres for s in sims], np.int64)
    nw = np.array([s.state.walls.n_walls for s in sims], np.int64)
    body_first = np.concatenate([[0], np.cumsum(nb)])
    sphere_first = np.concatenate([[0], np.cumsum(ns)])
    wall_first = np.concatenate([[0], np.cumsum(nw)])
    group_first = np.arange(R + 1, dtype=np.int64) * ng

    def field(kind, name, shift=None, dtype=None):
        parts = []
        for r, st in enumerate(structs):
            a = getattr(st[kind], name)
            if shift is not None:
                a = a + shift[r]
            parts.append(a)
        ref = getattr(structs[0][kind], name)
        return _cat(parts, dtype or ref.dtype, ref.shape[1:])

    mat_shift = np.arange(R, dtype=np.int64) * nm
    bodies = A.Bodies(*(field(0, f, sphere_first if f == "body_first" else None)
                        for f in A.Bodies._fields))
    spheres = A.Spheres(*(field(1, f, body_first if f == "sphere_body" else
                                mat_shift if f == "sphere_material" else None)
                          for f in A.Spheres._fields))
    walls = A.Walls(*(field(2, f, group_first if f == "wall_group" else
                            mat_shift if f == "wall_material" else None)
                      for f in A.Walls._fields))
    tables = A.Tables(*(np.ascontiguousarray(_block_diag([getattr(s._tables, f) for s in sims]))
                        for f in A.Tables._fields))

    # slot regions and the history each replica's next build carries
    hist = [_current_history(s) for s in sims]
    cap = np.array([max(getattr(s, "_batch_cap", 0), SLOTS_PER_SPHERE * n, MIN_SLOTS)
                    for s, n in zip(sims, ns, strict=True)], np.int64)
    wcap = np.array([max(getattr(s, "_batch_wcap", 0), WALL_SLOTS_PER_SPHERE * n, MIN_WALL_SLOTS)
                     for s, n in zip(sims, ns, strict=True)], np.int64)
    slot_first = np.concatenate([[0], np.cumsum(cap)])
    wslot_first = np.concatenate([[0], np.cumsum(wcap)])
    ns_old = np.array([h[0] for h in hist], np.int64)
    old_first = np.concatenate([[0], np.cumsum(ns_old)])
    ntot, ntot_old = int(sphere_first[-1]), int(old_first[-1])
    n_old = max(ntot, ntot_old)
    old_pairs = _old_list([h[1] for h in hist], ns_old, old_first, old_first, n_old,
                          max(int(slot_first[-1]), 1))
    old_walls = _old_list([h[2] for h in hist], ns_old, old_first, wall_first, n_old,
                          max(int(wslot_first[-1]), 1))
    old_of_new = np.concatenate([np.where(h[3] >= 0, h[3] + old_first[r], -1)
                                 for r, h in enumerate(hist)] or [np.zeros(0, np.int64)])

    def new_list(nslot):
        return A.ContactList(np.zeros(max(ntot, n_old) + 1, np.int64),
                             np.full(nslot, -1, np.int32), np.zeros((nslot, 6)),
                             np.zeros(nslot, np.uint8))

    pairs = new_list(max(int(slot_first[-1]), 1))
    wlist = new_list(max(int(wslot_first[-1]), 1))
    pairs.row[:] = slot_first[-1]
    wlist.row[:] = wslot_first[-1]
    for r in range(R):
        pairs.row[sphere_first[r]:sphere_first[r + 1]] = slot_first[r]
        wlist.row[sphere_first[r]:sphere_first[r + 1]] = wslot_first[r]
    sphere_replica = np.repeat(np.arange(R, dtype=np.int64), ns)
    body_replica = np.repeat(np.arange(R, dtype=np.int64), nb)
    lists = BatchLists(pairs, old_pairs, wlist, old_walls, np.zeros(ntot, np.int64),
                       np.zeros(ntot, np.int64), np.zeros(ntot, np.int64),
                       np.zeros(ntot, np.int64), np.array([n_old], np.int64),
                       np.ascontiguousarray(old_of_new, np.int64), sphere_replica, body_replica)

    skin_cap = 2.0 * max(s._params.skin_max for s in sims)
    r_max = max(s._params.r_max for s in sims)
    ntile = -(-ns // TILE)
    tile_first = np.concatenate([[0], np.cumsum(ntile)]).astype(np.int64)
    tile_replica = np.repeat(np.arange(R, dtype=np.int64), ntile)
    cells = BatchCells(np.zeros(R * N_BUCKETS, np.int64), np.zeros(R * N_BUCKETS, np.int64),
                       np.zeros(R * N_BUCKETS, np.int64), np.zeros(ntot, np.int64),
                       np.zeros((ntot, 3), np.int64), np.zeros(ntot, np.int64), N_BUCKETS,
                       float(2.0 * r_max + skin_cap))
    rep = Replicas(
        body_first=body_first, sphere_first=sphere_first, wall_first=wall_first,
        group_first=group_first, slot_first=slot_first, wslot_first=wslot_first,
        n_target=np.array([q[0] for q in requests], np.int64),
        t_stop=np.array([q[1] for q in requests], np.float64),
        dt=np.array([s._params.dt for s in sims], np.float64),
        done=np.zeros(R, np.int64), status=np.zeros(R, np.int64), info=np.zeros(R, np.int64),
        active=np.ones(R, np.uint8), building=np.zeros(R, np.uint8),
        force_build=np.ones(R, np.uint8), first=np.ones(R, np.uint8),
        time=np.array([s.t for s in sims]), step=np.array([s.step_count for s in sims],
                                                           np.int64),
        skin=np.array([min(float(s._run.skin[0]), skin_cap) for s in sims]),
        wall_disp=np.zeros(R), near=np.zeros(R), v_top=np.array(v_top), w_top=np.array(w_top),
        n_builds=np.zeros(R, np.int64), build_step=np.zeros(R, np.int64),
        stats=np.zeros((R, 3)), wall_impulse=np.zeros((R, ng, 3)), skin_cap=float(skin_cap),
        tile_first=tile_first)
    work = BatchWork(np.zeros((ntot, A.N_ACC)), np.zeros((ntot, ng, 3)), np.zeros((ntot, 3)),
                     np.zeros((1, 1, A.N_ACC)), np.zeros(int(body_first[-1])),
                     np.zeros(int(body_first[-1]), np.uint8),
                     _cat(inv, np.float64, (4,)), _cat(reach, np.float64), tile_replica,
                     np.zeros((len(tile_replica), 3)), np.zeros((len(tile_replica), ng, 3)))
    return Batch(list(sims), s0._normal, s0._rolling, params, rep, cells, tables, bodies,
                 spheres, walls, lists, work)


def _block_diag(mats):
    n = sum(m.shape[0] for m in mats)
    out = np.zeros((n, n))
    k = 0
    for m in mats:
        out[k:k + m.shape[0], k:k + m.shape[0]] = m
        k += m.shape[0]
    return out


def _old_list(lists, ns_old, old_first, nbr_shift, n_old, min_slots):
    """The replicas' old lists end to end, partners shifted to global indices, rows for
    ``n_old`` spheres (empty beyond each replica's own)."""
    rows, nbrs, hists, touches = [], [], [], []
    base = 0
    for r, lst in enumerate(lists):
        n = int(ns_old[r])
        row = lst.row[: n + 1]
        used = int(row[n]) if n else 0
        rows.append(row[:n] + base)
        nbrs.append(lst.nbr[:used].astype(np.int64) + nbr_shift[r])
        hists.append(lst.hist[:used])
        touches.append(lst.touch[:used])
        base += used
    nslot = max(base, min_slots)
    row = np.full(n_old + 1, base, np.int64)
    if rows:
        cat = np.concatenate(rows)
        row[: len(cat)] = cat
    nbr = np.full(nslot, -1, np.int32)
    hist = np.zeros((nslot, 6))
    touch = np.zeros(nslot, np.uint8)
    if base:
        nbr[:base] = np.concatenate(nbrs)
        hist[:base] = np.concatenate(hists)
        touch[:base] = np.concatenate(touches)
    return A.ContactList(row, nbr, hist, touch)


def unpack(batch: Batch) -> list[tuple[int, int, int]]:
    """Write the batch back into its Simulations; returns each one's (steps done,
    status, info) as the CPU chunk runner would."""
    rep, lists = batch.rep, batch.lists
    out = []
    for r, sim in enumerate(batch.sims):
        st = sim.state
        b0, b1 = rep.body_first[r], rep.body_first[r + 1]
        s0, s1 = rep.sphere_first[r], rep.sphere_first[r + 1]
        g0, g1 = rep.group_first[r], rep.group_first[r + 1]
        for f in ("body_pos", "body_vel", "body_principal_to_world", "body_angmom",
                  "body_omega", "body_force", "body_torque", "body_disp2"):
            getattr(st, f)[:] = getattr(batch.bodies, f)[b0:b1]
        for f in ("sphere_pos", "sphere_arm", "sphere_ref"):
            getattr(st, f)[:] = getattr(batch.spheres, f)[s0:s1]
        wa = st.walls
        for f in ("group_origin", "group_quat", "group_pivot", "group_vel", "group_omega",
                  "group_angle"):
            getattr(wa, f)[:] = getattr(batch.walls, f)[g0:g1]
        st.time[0] = rep.time[r]
        st.steps[0] = rep.step[r]
        run = sim._run
        run.skin[0] = rep.skin[r]
        run.wall_disp[0] = rep.wall_disp[r]
        run.wall_impulse[:] += rep.wall_impulse[r]
        book = run.book
        book[A.BOOK_NREBUILD] += rep.n_builds[r]
        if rep.n_builds[r]:
            book[A.BOOK_BUILD_STEP] = rep.build_step[r]
        status = int(rep.status[r])
        if status in (A.STATUS_OVERFLOW, A.STATUS_WALL_OVERFLOW):
            if status == A.STATUS_OVERFLOW:
                sim._batch_cap = int(1.5 * rep.info[r]) + 64
            else:
                sim._batch_wcap = int(1.5 * rep.info[r]) + 16
        if rep.n_builds[r]:
            _lists_back(sim, r, rep, lists, s0, s1)
        sim._work.stats[:] = 0.0
        sim._work.stats[0, :3] = rep.stats[r]
        out.append((int(rep.done[r]), status, int(rep.info[r])))
    return out


def _lists_back(sim, r, rep, lists, s0, s1):
    """Replica r's full lists as the Simulation's current lists (history for its next
    build, which the CPU engine does before its next step)."""
    def local(lst, count, shift):
        cnt = count[s0:s1]
        new_row = np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)
        # the used slots of each row, in order: row start + rank within the row
        idx = (np.repeat(lst.row[s0:s1], cnt)
               + np.arange(int(new_row[-1])) - np.repeat(new_row[:-1], cnt)).astype(np.int64)
        return (new_row, (lst.nbr[idx].astype(np.int64) - shift).astype(np.int32),
                lst.hist[idx], lst.touch[idx])

    pr, pn, ph, pt = local(lists.pairs, lists.count, s0)
    wr, wn, wh, wt = local(lists.walls, lists.wcount, rep.wall_first[r])
    sim._alloc_slots(max(len(sim._pairs.nbr), len(pn)), max(len(sim._wlist.nbr), len(wn)))
    for name, (row, nbr, hist, touch) in (("_pairs", (pr, pn, ph, pt)),
                                          ("_wlist", (wr, wn, wh, wt))):
        lst = getattr(sim, name)
        n = len(nbr)
        lst.nbr[:n], lst.hist[:n], lst.touch[:n] = nbr, hist, touch
        setattr(sim, name, lst._replace(row=row))
    ns = s1 - s0
    sim._old_of_new = np.arange(ns, dtype=np.int64)
    book = sim._run.book
    book[A.BOOK_FORCE_REBUILD] = 1
    book[A.BOOK_NOLD] = ns
