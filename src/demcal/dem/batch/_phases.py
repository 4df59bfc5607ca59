"""The phases of one batched time step (private): written once, compiled for two targets.

Many replicas (design points x seeds of one virtual test) live in one flat set of the
engine's own structures (``_arrays.py``): the bodies, spheres and walls of replica r
are the ranges ``Replicas.body_first[r]:body_first[r + 1]`` (and ``sphere_first``,
``wall_first``, ``group_first``); every index in them (``sphere_body``, ``wall_group``,
list partners) is global; each replica's materials are its own rows of one
block-diagonal pair table, so each replica has its own pair values.

Each phase is a loop ``for x in range(t, n, stride)`` over spheres, bodies or
replicas: the CPU driver (``_cpu.py``) calls it with ``t, stride = 0, 1``; the CUDA
driver (``_cuda.py``) calls it from every thread of one cooperative launch with
``t = cuda.grid(1)``, ``stride = cuda.gridsize(1)``, and a grid barrier between
phases. A phase writes only the rows of its own index (a sphere its slots and its
row of the per-sphere sums, a body its pose), except the bucket counts and cursors of
the cell sort, which go through :func:`atomic_add` (a plain add on the CPU, where the
loop is serial; ``cuda.atomic.add`` on the GPU). No floating-point atomics: each
sphere's list holds every partner (a *full* list, each pair visited from both sides),
its slots sorted by partner index, so the sums are the same whatever the order in which
threads ran.

The physics is the CPU engine's own, not a copy: :func:`demcal.dem._forces.pair_contact`
and ``wall_contact`` (the laws of ``_laws.py`` inlined in them), the history carry
:func:`demcal.dem._search._find_history`, the closest points of ``_walls.wall_distance``
and the integrator's :func:`demcal.dem._integrate.advance_body`. Only the partner's
share of a pair contact differs: the full list gives the partner its own visit, so
``pair_contact`` is compiled here with a share that does nothing (``_no_share``), and
a wall's reaction goes to the sphere's own row (``_sphere_wall_share``).
"""

import math
import types

from numba import njit

from demcal.dem import _forces
from demcal.dem._arrays import (
    ACC_F,
    ACC_ROLL,
    ACC_STICK,
    ACC_T,
    N_ACC,
    STATUS_LEFT,
    STATUS_OK,
    STATUS_OVERFLOW,
    STATUS_OVERLAP,
    STATUS_STOP_TIME,
    STATUS_WALL_OVERFLOW,
    Params,
)
from demcal.dem._chunk import _two_largest
from demcal.dem._integrate import advance_body, speed2_bound
from demcal.dem._search import _cell_hash, _find_history
from demcal.dem._walls import advance_wall_poses, group_speed_bound, wall_distance

#: a replica whose contacts could start farther than half its skin within one step
#: (it moves faster than the cells allow); the launcher raises
STATUS_TOO_FAST = 6


def rebind(fn, **names):
    """The Python function of ``fn`` (a Numba dispatcher or a function) with some of its
    global names bound to other objects: the same source, other callees. This is how
    one source is compiled with the batched shares here and with the chosen laws and
    atomics for the GPU (``_cuda.py``)."""
    f = getattr(fn, "py_func", fn)
    g = dict(f.__globals__)
    g.update(names)
    out = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
    out.__doc__ = f.__doc__
    out.__qualname__ = f.__qualname__
    return out


@njit(inline="always", cache=True)
def _no_share(acc, c, bj, fx, fy, fz, tjx, tjy, tjz, px, py, pz, stick_j):
    """The partner's share of a pair contact: nothing (it visits the pair itself)."""
    return


@njit(inline="always", cache=True)
def _sphere_wall_share(wforce, c, g, fx, fy, fz):
    """A wall's reaction -F [N] to sphere c's row of ``wforce`` (ns, ng, 3), at the
    group's index within its replica (every replica of a batch has ng groups)."""
    gl = g % wforce.shape[1]
    wforce[c, gl, 0] -= fx
    wforce[c, gl, 1] -= fy
    wforce[c, gl, 2] -= fz


pair_contact_b = njit(inline="always", cache=True)(
    rebind(_forces.pair_contact, partner_share=_no_share))
wall_contact_b = njit(inline="always", cache=True)(
    rebind(_forces.wall_contact, wall_share=_sphere_wall_share))


@njit(inline="always", cache=True)
def atomic_add(a, i, v):
    """a[i] += v, returning the old value (serial CPU loops; the GPU binds
    ``cuda.atomic.add`` in its place)."""
    old = a[i]
    a[i] = old + v
    return old


@njit(inline="always", cache=True)
def _cell_of(x, h):
    return int(math.floor(x / h))


# --- control, per replica -------------------------------------------------------------


@njit(inline="always", cache=True)
def control_phase(t, stride, rep, params, bodies):
    """Per replica: stop it (steps done, clock at t_stop), or decide whether its lists
    are rebuilt before this step (the CPU engine's criterion: the two largest body
    displacements since the build, half a step ahead, against the skin; the skin grows
    to twice the gap a contact can close within the step). Sets ``rep.building``."""
    for r in range(t, rep.active.shape[0], stride):
        dt = rep.dt[r]
        rep.building[r] = 0
        if rep.active[r] == 0:
            continue
        if rep.done[r] >= rep.n_target[r]:
            rep.active[r] = 0
            rep.status[r] = STATUS_OK
            continue
        if rep.time[r] >= rep.t_stop[r] - 0.5 * dt:
            rep.active[r] = 0
            rep.status[r] = STATUS_STOP_TIME
            continue
        d1, d2 = _two_largest(bodies.body_disp2[rep.body_first[r]:rep.body_first[r + 1]])
        w_ahead = 0.5 * dt * rep.w_top[r]
        bound = d1 + max(d2, rep.wall_disp[r] + w_ahead)
        near = dt * (rep.v_top[r] + rep.w_top[r])
        rep.near[r] = near
        if rep.force_build[r] != 0 or bound > rep.skin[r]:
            skin = max(rep.skin[r], 2.0 * near)
            if skin > rep.skin_cap:
                rep.active[r] = 0
                rep.status[r] = STATUS_TOO_FAST
                rep.info[r] = 0
                continue
            rep.skin[r] = skin
            rep.building[r] = 1


@njit(inline="always", cache=True)
def any_active(rep):
    n = 0
    for r in range(rep.active.shape[0]):
        n += rep.active[r]
    return n > 0


@njit(inline="always", cache=True)
def any_building(rep):
    n = 0
    for r in range(rep.building.shape[0]):
        n += rep.building[r]
    return n > 0


# --- the neighbour lists, for the replicas that rebuild ------------------------------


@njit(inline="always", cache=True)
def zero_buckets_phase(t, stride, rep, cells):
    """Per replica that rebuilds: its M bucket counts to zero."""
    m = cells.n_buckets
    for x in range(t, rep.active.shape[0] * m, stride):
        if rep.building[x // m]:
            cells.count[x] = 0


@njit(inline="always", cache=True)
def bin_phase(t, stride, rep, cells, spheres, lists):
    """Per sphere of a rebuilding replica: its cell and bucket (hashed cells, M buckets
    per replica: the domain's size does not matter), counted; the current list slots
    copied to the old buffers (their history is carried by the build), unless the
    launcher put the previous round's lists there (``rep.first``)."""
    s_pos = spheres.sphere_pos
    h = cells.cell_size
    m = cells.n_buckets
    ns = s_pos.shape[0]
    for i in range(t, ns, stride):
        r = lists.sphere_replica[i]
        if rep.building[r] == 0:
            continue
        ix = _cell_of(s_pos[i, 0], h)
        iy = _cell_of(s_pos[i, 1], h)
        iz = _cell_of(s_pos[i, 2], h)
        cells.cell[i, 0] = ix
        cells.cell[i, 1] = iy
        cells.cell[i, 2] = iz
        b = r * m + _cell_hash(ix, iy, iz, m - 1)
        cells.bucket[i] = b
        atomic_add(cells.count, b, 1)
        if rep.first[r] == 0:
            _copy_to_old(i, r, rep, lists.pairs, lists.old_pairs, rep.slot_first, ns)
            _copy_to_old(i, r, rep, lists.walls, lists.old_walls, rep.wslot_first, ns)


@njit(inline="always", cache=True)
def _copy_to_old(i, r, rep, cur, old, slot_first, ns):
    """Sphere i's row and slots of list ``cur`` into ``old`` (the last sphere of a
    replica copies the unused tail of the replica's slot region too: partner -1)."""
    k0 = cur.row[i]
    k1 = cur.row[i + 1]
    if i + 1 == rep.sphere_first[r + 1]:
        k1 = slot_first[r + 1]
    old.row[i] = k0
    if i + 1 == rep.sphere_first[r + 1]:
        # the end of the replica's last row (the next replica's first row starts there)
        old.row[i + 1] = slot_first[r + 1]
    for k in range(k0, k1):
        old.nbr[k] = cur.nbr[k]
        old.touch[k] = cur.touch[k]
        for q in range(6):
            old.hist[k, q] = cur.hist[k, q]


@njit(inline="always", cache=True)
def prefix_buckets_phase(t, stride, rep, cells):
    """Per rebuilding replica: the first sorted position of each of its buckets (its
    spheres occupy ``sphere_first[r]:sphere_first[r + 1]`` of the sorted order), and the
    scatter cursors."""
    m = cells.n_buckets
    for r in range(t, rep.active.shape[0], stride):
        if rep.building[r] == 0:
            continue
        pos = rep.sphere_first[r]
        for b in range(r * m, (r + 1) * m):
            cells.start[b] = pos
            cells.cursor[b] = pos
            pos += cells.count[b]


@njit(inline="always", cache=True)
def scatter_phase(t, stride, rep, cells, lists):
    """Per sphere of a rebuilding replica: its place in its bucket (any order: the
    lists sort their slots afterwards)."""
    for i in range(t, cells.bucket.shape[0], stride):
        r = lists.sphere_replica[i]
        if rep.building[r] == 0:
            continue
        p = atomic_add(cells.cursor, cells.bucket[i], 1)
        cells.sorted[p] = i


@njit(inline="always", cache=True)
def _bucket_end(cells, rep, r, b):
    m = cells.n_buckets
    if b + 1 == (r + 1) * m:
        return rep.sphere_first[r + 1]
    return cells.start[b + 1]


@njit(inline="always", cache=True)
def _neighbours(i, r, rep, cells, spheres, skin, nbr, k0, fill):
    """Sphere i's partners within r_i + r_j + skin in the 27 cells around its own (the
    same replica, another body): their number, and with ``fill`` their indices in
    ``nbr[k0:]``."""
    s_pos = spheres.sphere_pos
    s_rad = spheres.sphere_radius
    s_body = spheres.sphere_body
    m = cells.n_buckets
    xi, yi, zi, ri = s_pos[i, 0], s_pos[i, 1], s_pos[i, 2], s_rad[i]
    bi = s_body[i]
    cx, cy, cz = cells.cell[i, 0], cells.cell[i, 1], cells.cell[i, 2]
    n = 0
    for ox in range(-1, 2):
        for oy in range(-1, 2):
            for oz in range(-1, 2):
                jx = cx + ox
                jy = cy + oy
                jz = cz + oz
                b = r * m + _cell_hash(jx, jy, jz, m - 1)
                for p in range(cells.start[b], _bucket_end(cells, rep, r, b)):
                    j = cells.sorted[p]
                    if (cells.cell[j, 0] != jx or cells.cell[j, 1] != jy
                            or cells.cell[j, 2] != jz or s_body[j] == bi):
                        continue
                    dx = xi - s_pos[j, 0]
                    dy = yi - s_pos[j, 1]
                    dz = zi - s_pos[j, 2]
                    lim = ri + s_rad[j] + skin
                    if dx * dx + dy * dy + dz * dz < lim * lim:
                        if fill:
                            nbr[k0 + n] = j
                        n += 1
    return n


@njit(inline="always", cache=True)
def count_phase(t, stride, rep, cells, spheres, walls, lists):
    """Per sphere of a rebuilding replica: the number of its pair and wall candidates."""
    s_pos = spheres.sphere_pos
    for i in range(t, s_pos.shape[0], stride):
        r = lists.sphere_replica[i]
        if rep.building[r] == 0:
            continue
        skin = rep.skin[r]
        lists.ncount[i] = _neighbours(i, r, rep, cells, spheres, skin, lists.pairs.nbr, 0, False)
        n = 0
        lim = spheres.sphere_radius[i] + skin
        for w in range(rep.wall_first[r], rep.wall_first[r + 1]):
            if wall_distance(w, walls, s_pos[i, 0], s_pos[i, 1], s_pos[i, 2])[6] < lim:
                n += 1
        lists.nwcount[i] = n


@njit(inline="always", cache=True)
def rows_phase(t, stride, rep, lists):
    """Per rebuilding replica: the rows of its spheres in its slot regions; a region too
    small stops the replica with ``STATUS_OVERFLOW`` / ``STATUS_WALL_OVERFLOW`` and the
    slots it needs in ``info`` (its lists untouched: the launcher grows the regions and
    runs it again from this step); the region's unused tail gets partner -1."""
    for r in range(t, rep.active.shape[0], stride):
        if rep.building[r] == 0:
            continue
        s0, s1 = rep.sphere_first[r], rep.sphere_first[r + 1]
        need = 0
        wneed = 0
        for i in range(s0, s1):
            need += lists.ncount[i]
            wneed += lists.nwcount[i]
        if need > rep.slot_first[r + 1] - rep.slot_first[r]:
            rep.building[r] = 0
            rep.active[r] = 0
            rep.status[r] = STATUS_OVERFLOW
            rep.info[r] = need
            continue
        if wneed > rep.wslot_first[r + 1] - rep.wslot_first[r]:
            rep.building[r] = 0
            rep.active[r] = 0
            rep.status[r] = STATUS_WALL_OVERFLOW
            rep.info[r] = wneed
            continue
        k = rep.slot_first[r]
        kw = rep.wslot_first[r]
        for i in range(s0, s1):
            lists.pairs.row[i] = k
            lists.walls.row[i] = kw
            lists.count[i] = lists.ncount[i]
            lists.wcount[i] = lists.nwcount[i]
            k += lists.count[i]
            kw += lists.wcount[i]
        for q in range(k, rep.slot_first[r + 1]):
            lists.pairs.nbr[q] = -1
            lists.pairs.touch[q] = 0
        for q in range(kw, rep.wslot_first[r + 1]):
            lists.walls.nbr[q] = -1
            lists.walls.touch[q] = 0


@njit(inline="always", cache=True)
def fill_phase(t, stride, rep, cells, spheres, walls, lists):
    """Per sphere of a rebuilding replica: its pair slots (partners in increasing
    index) and wall slots (walls in increasing index), each with the history its pair
    had in the old lists (``_search._find_history``; walls as ``wall_fill_kernel``)."""
    s_pos = spheres.sphere_pos
    pairs = lists.pairs
    old = lists.old_pairs
    wl = lists.walls
    wold = lists.old_walls
    n_old = lists.n_old[0]
    oon = lists.old_of_new
    for i in range(t, s_pos.shape[0], stride):
        r = lists.sphere_replica[i]
        if rep.building[r] == 0:
            continue
        skin = rep.skin[r]
        k0 = pairs.row[i]
        n = _neighbours(i, r, rep, cells, spheres, skin, pairs.nbr, k0, True)
        # insertion sort of the partners: the sums then do not depend on thread order
        for a in range(k0 + 1, k0 + n):
            v = pairs.nbr[a]
            b = a - 1
            while b >= k0 and pairs.nbr[b] > v:
                pairs.nbr[b + 1] = pairs.nbr[b]
                b -= 1
            pairs.nbr[b + 1] = v
        oi = oon[i]
        for k in range(k0, k0 + n):
            for q in range(6):
                pairs.hist[k, q] = 0.0
            pairs.touch[k] = 0
            _find_history(old.row, old.nbr, old.hist, old.touch, n_old, oi, oon[pairs.nbr[k]],
                          pairs.hist, pairs.touch, k)
        kw = wl.row[i]
        lim = spheres.sphere_radius[i] + skin
        for w in range(rep.wall_first[r], rep.wall_first[r + 1]):
            dist = wall_distance(w, walls, s_pos[i, 0], s_pos[i, 1], s_pos[i, 2])[6]
            if dist >= lim:
                continue
            wl.nbr[kw] = w
            wl.touch[kw] = 0
            for q in range(6):
                wl.hist[kw, q] = 0.0
            if 0 <= oi < n_old:
                for mm in range(wold.row[oi], wold.row[oi + 1]):
                    if wold.nbr[mm] == w:
                        if wold.touch[mm]:
                            for q in range(6):
                                wl.hist[kw, q] = wold.hist[mm, q]
                            wl.touch[kw] = 1
                        break
            kw += 1


@njit(inline="always", cache=True)
def built_phase(t, stride, rep, spheres, lists):
    """Per sphere of a rebuilt replica: the build's reference centre, and the identity
    as its old index (after every sphere has read the old indices)."""
    s_pos = spheres.sphere_pos
    s_ref = spheres.sphere_ref
    for i in range(t, s_pos.shape[0], stride):
        r = lists.sphere_replica[i]
        if rep.building[r] == 0:
            continue
        lists.old_of_new[i] = i
        s_ref[i, 0] = s_pos[i, 0]
        s_ref[i, 1] = s_pos[i, 1]
        s_ref[i, 2] = s_pos[i, 2]


@njit(inline="always", cache=True)
def built_replica_phase(t, stride, rep):
    for r in range(t, rep.active.shape[0], stride):
        if rep.building[r] == 0:
            continue
        rep.first[r] = 0
        rep.force_build[r] = 0
        rep.wall_disp[r] = 0.0
        rep.n_builds[r] += 1
        rep.build_step[r] = rep.step[r]


# --- forces, integration, clock -------------------------------------------------------


@njit(inline="always", cache=True)
def force_phase(t, stride, rep, normal, rolling, spheres, bodies, walls, tables, lists, work):
    """Per sphere of an active replica: all its contacts (``pair_contact``,
    ``wall_contact``), its sums about its body's centre of mass to ``work.sphere_acc[i]``,
    its walls' reactions to ``work.sphere_wall[i]``, its deepest overlap ratio and its
    contacts (pairs count twice: each side visits them) to ``work.sphere_stats[i]``."""
    s_pos = spheres.sphere_pos
    s_arm = spheres.sphere_arm
    b_vel = bodies.body_vel
    b_omega = bodies.body_omega
    pairs = lists.pairs
    wl = lists.walls
    sacc = work.sphere_acc
    swall = work.sphere_wall
    for i in range(t, s_pos.shape[0], stride):
        r = lists.sphere_replica[i]
        if rep.active[r] == 0:
            continue
        near = rep.near[r]
        dt = rep.dt[r]
        for g in range(swall.shape[1]):
            for q in range(3):
                swall[i, g, q] = 0.0
        bi = spheres.sphere_body[i]
        own = (s_pos[i, 0], s_pos[i, 1], s_pos[i, 2], spheres.sphere_radius[i],
               spheres.sphere_material[i], bi, b_omega[bi, 0], b_omega[bi, 1], b_omega[bi, 2],
               b_vel[bi, 0], b_vel[bi, 1], b_vel[bi, 2], s_arm[i, 0], s_arm[i, 1], s_arm[i, 2])
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        ovmax = 0.0
        npair = 0
        nwall = 0
        for k in range(pairs.row[i], pairs.row[i] + lists.count[i]):
            sums, ovmax, hit, touching = pair_contact_b(normal, rolling, own, sums, ovmax, k, 0,
                                                        spheres, bodies, tables, pairs,
                                                        work.sink, near, dt)
            npair += touching
        for k in range(wl.row[i], wl.row[i] + lists.wcount[i]):
            sums, ovmax, hit, touching = wall_contact_b(normal, rolling, own, sums, ovmax, k, i,
                                                        bodies, walls, tables, wl, swall, near,
                                                        dt)
            nwall += touching
        fix, fiy, fiz, tix, tiy, tiz, rix, riy, riz, ric = sums
        ex, ey, ez = s_arm[i, 0], s_arm[i, 1], s_arm[i, 2]
        sacc[i, ACC_F] = fix
        sacc[i, ACC_F + 1] = fiy
        sacc[i, ACC_F + 2] = fiz
        sacc[i, ACC_T] = tix + ey * fiz - ez * fiy
        sacc[i, ACC_T + 1] = tiy + ez * fix - ex * fiz
        sacc[i, ACC_T + 2] = tiz + ex * fiy - ey * fix
        sacc[i, ACC_ROLL] = rix
        sacc[i, ACC_ROLL + 1] = riy
        sacc[i, ACC_ROLL + 2] = riz
        sacc[i, ACC_STICK] = ric
        work.sphere_stats[i, 0] = ovmax
        work.sphere_stats[i, 1] = npair
        work.sphere_stats[i, 2] = nwall


#: spheres per tile of the two-level sums over a replica's spheres
TILE = 64


@njit(inline="always", cache=True)
def tile_phase(t, stride, rep, work):
    """Per tile (``TILE`` consecutive spheres of one active replica): the largest overlap
    ratio, the contacts and the walls' reactions of its spheres, summed in sphere order
    (the first level of the replica's sums: a thread per replica summing thousands of
    spheres would hold every step up on a GPU)."""
    sst = work.sphere_stats
    swall = work.sphere_wall
    ng = swall.shape[1]
    for x in range(t, work.tile_replica.shape[0], stride):
        r = work.tile_replica[x]
        if rep.active[r] == 0:
            continue
        s0 = rep.sphere_first[r] + (x - rep.tile_first[r]) * TILE
        s1 = min(s0 + TILE, rep.sphere_first[r + 1])
        ov = 0.0
        npair = 0.0
        nwall = 0.0
        for i in range(s0, s1):
            ov = max(ov, sst[i, 0])
            npair += sst[i, 1]
            nwall += sst[i, 2]
        work.tile_stats[x, 0] = ov
        work.tile_stats[x, 1] = npair
        work.tile_stats[x, 2] = nwall
        for g in range(ng):
            for q in range(3):
                f = 0.0
                for i in range(s0, s1):
                    f += swall[i, g, q]
                work.tile_wall[x, g, q] = f


@njit(inline="always", cache=True)
def overlap_phase(t, stride, rep, params, work):
    """Per active replica, over its tiles: an overlap ratio above ``max_overlap`` stops
    it before its bodies move (``STATUS_OVERLAP``, this step's forces discarded);
    otherwise this step's force on each of its wall groups, times dt, is added to its
    impulse, and its contact counts are kept for the diagnostics (pairs halved: each
    side counted its own)."""
    ng = work.tile_wall.shape[1]
    for r in range(t, rep.active.shape[0], stride):
        if rep.active[r] == 0:
            continue
        x0, x1 = rep.tile_first[r], rep.tile_first[r + 1]
        ov = 0.0
        npair = 0.0
        nwall = 0.0
        for x in range(x0, x1):
            ov = max(ov, work.tile_stats[x, 0])
            npair += work.tile_stats[x, 1]
            nwall += work.tile_stats[x, 2]
        rep.stats[r, 0] = ov
        rep.stats[r, 1] = 0.5 * npair
        rep.stats[r, 2] = nwall
        if ov > params.max_overlap:
            rep.active[r] = 0
            rep.status[r] = STATUS_OVERLAP
            continue
        for g in range(ng):
            for q in range(3):
                f = 0.0
                for x in range(x0, x1):
                    f += work.tile_wall[x, g, q]
                rep.wall_impulse[r, g, q] += f * rep.dt[r]


@njit(inline="always", cache=True)
def integrate_phase(t, stride, rep, bodies, spheres, lists, work, params):
    """Per body of an active replica: its spheres' sums (in sphere order), then the CPU
    engine's step of the body (``_integrate.advance_body``); ``work.body_speed2`` its
    speed bound squared, ``work.body_out`` 1 if it left the domain (or is not finite)."""
    b_force = bodies.body_force
    b_torque = bodies.body_torque
    b_vel = bodies.body_vel
    b_omega = bodies.body_omega
    sacc = work.sphere_acc
    for b in range(t, bodies.body_pos.shape[0], stride):
        r = lists.body_replica[b]
        if rep.active[r] == 0:
            continue
        s0 = bodies.body_first[b]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        rx = 0.0
        ry = 0.0
        rz = 0.0
        rm = 0.0
        for s in range(s0, s0 + bodies.body_count[b]):
            fx += sacc[s, ACC_F]
            fy += sacc[s, ACC_F + 1]
            fz += sacc[s, ACC_F + 2]
            tx += sacc[s, ACC_T]
            ty += sacc[s, ACC_T + 1]
            tz += sacc[s, ACC_T + 2]
            rx += sacc[s, ACC_ROLL]
            ry += sacc[s, ACC_ROLL + 1]
            rz += sacc[s, ACC_ROLL + 2]
            rm += sacc[s, ACC_STICK]
        b_force[b, 0] = fx
        b_force[b, 1] = fy
        b_force[b, 2] = fz
        b_torque[b, 0] = tx + rx
        b_torque[b, 1] = ty + ry
        b_torque[b, 2] = tz + rz
        work.body_out[b] = 0
        if bodies.body_fixed[b]:
            work.body_speed2[b] = speed2_bound(b_vel[b, 0], b_vel[b, 1], b_vel[b, 2],
                                               b_omega[b, 0], b_omega[b, 1], b_omega[b, 2],
                                               work.body_reach[b])
            continue
        # the replica's own time step (the drawn grain sizes set each one's Rayleigh step)
        p = Params(rep.dt[r], params.gx, params.gy, params.gz, params.domain_lo,
                   params.domain_hi, params.max_overlap, params.r_max, params.skin_min,
                   params.skin_max, params.skin_k)
        out, sp2 = advance_body(b, bodies, spheres, (fx, fy, fz, tx, ty, tz, rx, ry, rz, rm),
                                work.body_inv, work.body_reach[b], p)
        work.body_out[b] = 1 if out else 0
        work.body_speed2[b] = sp2


@njit(inline="always", cache=True)
def clock_phase(t, stride, rep, bodies, walls, work):
    """Per active replica: its bodies' speed bound, its walls' prescribed motion and
    speed bound, its clock; a body outside the domain stops it (``STATUS_LEFT``, the
    first such body's index within the replica in ``info``)."""
    for r in range(t, rep.active.shape[0], stride):
        if rep.active[r] == 0:
            continue
        dt = rep.dt[r]
        b0, b1 = rep.body_first[r], rep.body_first[r + 1]
        vm = 0.0
        left = -1
        for b in range(b0, b1):
            vm = max(vm, work.body_speed2[b])
            if left < 0 and work.body_out[b]:
                left = b - b0
        rep.v_top[r] = math.sqrt(vm)
        g0, g1 = rep.group_first[r], rep.group_first[r + 1]
        if g1 > g0:
            advance_wall_poses(rep.time[r], dt, walls.group_motion[g0:g1],
                               walls.group_origin[g0:g1], walls.group_quat[g0:g1],
                               walls.group_pivot[g0:g1], walls.group_vel[g0:g1],
                               walls.group_omega[g0:g1], walls.group_angle[g0:g1])
            w_top = 0.0
            for g in range(g0, g1):
                w_top = max(w_top, group_speed_bound(walls, g))
            rep.w_top[r] = w_top
            rep.wall_disp[r] += w_top * dt
        rep.time[r] += dt
        rep.step[r] += 1
        rep.done[r] += 1
        if left >= 0:
            rep.active[r] = 0
            rep.status[r] = STATUS_LEFT
            rep.info[r] = left


#: the number of sums per sphere (``N_ACC``), re-exported for the launcher
SPHERE_ACC = N_ACC
