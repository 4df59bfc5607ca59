"""Neighbour search (private): hashed cells, Verlet lists with a skin, history carried.

Two lists, both half lists in the row of the sphere that found the pair: sphere-sphere
pairs of different bodies closer than r_i + r_j + skin (each pair once, by the sphere
whose cell comes first in the half stencil), and sphere-wall pairs within r_i + skin
(with the surface gap at the build, ``Lists.wall_gap``). Every build carries each
pair's contact history into the new list, through ``old_of_new`` when bodies were
inserted, removed or sorted (a pair found in the other order gets the negated history).

Nothing here raises for capacity: :func:`rebuild_kernel` returns ``STATUS_OVERFLOW``
(or ``STATUS_WALL_OVERFLOW``) with the slots it needs and leaves the lists untouched;
Python grows the buffers and the chunk repeats the step.
"""

import numpy as np
from numba import njit, prange

from demcal.dem._arrays import (
    BOOK_CAND_CAP,
    BOOK_FORCE_REBUILD,
    BOOK_NOLD,
    BOOK_NREBUILD,
    BOOK_WALL_CAP,
    STATUS_OK,
    STATUS_OVERFLOW,
    STATUS_WALL_OVERFLOW,
    Cells,
)
from demcal.dem._walls import wall_distance

#: work of one sphere outside its list slots (integration, loop overhead), in slots
SPHERE_WORK = 4


@njit(inline="always", cache=True)
def _cell_hash(ix, iy, iz, mask):
    return ((ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)) & mask


@njit(cache=True)
def cell_sort_kernel(s_pos, s_radius, s_body, cell_size):
    """Spatial hashing of spheres into cubic cells of edge h = cell_size [m]: a
    :class:`~demcal.dem._arrays.Cells`.

    Cells are integer coordinates over the spheres' bounding box, hashed into M buckets
    (a power of two >= 2 ns); a counting sort groups the spheres by bucket. Memory and
    time do not depend on the extent of the domain, so the cells stay as small as the
    contact range allows. The sphere data are then copied in bucket order.
    """
    ns = s_pos.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = np.inf
        hi[k] = -np.inf
    for i in range(ns):
        for k in range(3):
            v = s_pos[i, k]
            if v < lo[k]:
                lo[k] = v
            if v > hi[k]:
                hi[k] = v
    h = cell_size
    for k in range(3):
        while ns > 0 and (hi[k] - lo[k]) / h > 1e6:
            h *= 2.0
    m = 1024
    while m < 2 * ns:
        m *= 2
    mask = m - 1
    inv = 1.0 / h
    cell = np.empty((ns, 3), np.int64)
    key = np.empty(ns, np.int64)
    bucket_of = np.empty(ns, np.int64)
    start = np.zeros(m + 1, np.int64)
    for i in range(ns):
        ix = int((s_pos[i, 0] - lo[0]) * inv)
        iy = int((s_pos[i, 1] - lo[1]) * inv)
        iz = int((s_pos[i, 2] - lo[2]) * inv)
        cell[i, 0] = ix
        cell[i, 1] = iy
        cell[i, 2] = iz
        key[i] = (iz << 42) | (iy << 21) | ix
        bk = _cell_hash(ix, iy, iz, mask)
        bucket_of[i] = bk
        start[bk + 1] += 1
    for c in range(m):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(ns, np.int64)
    for i in range(ns):
        bk = bucket_of[i]
        order[fill[bk]] = i
        fill[bk] += 1
    # sphere data in bucket order (x, y, z, r; body; key)
    p4 = np.empty((ns, 4))
    body = np.empty(ns, np.int64)
    skey = np.empty(ns, np.int64)
    for t in range(ns):
        j = order[t]
        p4[t, 0] = s_pos[j, 0]
        p4[t, 1] = s_pos[j, 1]
        p4[t, 2] = s_pos[j, 2]
        p4[t, 3] = s_radius[j]
        body[t] = s_body[j]
        skey[t] = key[j]
    return Cells(start, order, cell, key, mask, p4, body, skey)


#: the 13 "forward" neighbour cells of the half stencil (each cell pair visited once)
_HALF_STENCIL = np.array(
    [(dx, dy, dz) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)
     if dz > 0 or (dz == 0 and dy > 0) or (dz == 0 and dy == 0 and dx > 0)], dtype=np.int64)


@njit(parallel=True, cache=True)
def pair_candidates_kernel(s_pos, s_radius, s_body, skin, cells, stencil, cand, counts):
    """Half-stencil search: each pair of spheres of different bodies closer than
    r_i + r_j + skin is found exactly once, by the sphere i whose cell comes first in
    the stencil order (or the lower index within one cell); cand[i, :counts[i]] are its
    partners. counts[i] may exceed cap = cand.shape[1] - 1 (the caller retries with more
    room); the last column is scratch for the branch-free writes."""
    ns = s_pos.shape[0]
    cap = cand.shape[1] - 1
    bucket_start, bucket_sphere, s_cell = cells.start, cells.sphere, cells.cell
    mask, p4, sbody, skey = cells.mask, cells.p4, cells.body, cells.sorted_key
    for i in prange(ns):
        cx = s_cell[i, 0]
        cy = s_cell[i, 1]
        cz = s_cell[i, 2]
        xi, yi, zi = s_pos[i, 0], s_pos[i, 1], s_pos[i, 2]
        ri = s_radius[i] + skin
        bi = s_body[i]
        n = 0
        for q in range(14):
            if q == 13:
                x = cx
                y = cy
                z = cz
            else:
                x = cx + stencil[q, 0]
                y = cy + stencil[q, 1]
                z = cz + stencil[q, 2]
                if x < 0 or y < 0 or z < 0:
                    continue
            key = (z << 42) | (y << 21) | x
            bk = _cell_hash(x, y, z, mask)
            own = q == 13
            # branch-free: about half of these tests pass at random, so a branch per test
            # would be mispredicted often; the slot is written always and kept if ok
            for m in range(bucket_start[bk], bucket_start[bk + 1]):
                j = bucket_sphere[m]
                dx = xi - p4[m, 0]
                dy = yi - p4[m, 1]
                dz = zi - p4[m, 2]
                rr = ri + p4[m, 3]
                ok = ((skey[m] == key) & (sbody[m] != bi) & (dx * dx + dy * dy + dz * dz < rr * rr)
                      & ((not own) | (j > i)))
                cand[i, min(n, cap)] = j  # column cap: scratch, never read
                n += 1 if ok else 0
        counts[i] = n


@njit(inline="always", cache=True)
def _find_history(old_row, old_nbr, old_hist, old_touch, n_old, oi, oj, hist, touch, k):
    """Copy the history of old pair (oi, oj) into slot k (negated if stored as (oj, oi))."""
    if oi < 0 or oj < 0:
        return
    if oi < n_old:
        for m in range(old_row[oi], old_row[oi + 1]):
            if old_nbr[m] == oj:
                if old_touch[m]:
                    for q in range(6):
                        hist[k, q] = old_hist[m, q]
                    touch[k] = 1
                return
    if oj < n_old:
        for m in range(old_row[oj], old_row[oj + 1]):
            if old_nbr[m] == oi:
                if old_touch[m]:
                    for q in range(6):
                        hist[k, q] = -old_hist[m, q]
                    touch[k] = 1
                return


@njit(parallel=True, cache=True)
def pair_fill_kernel(cand, counts, new, old, n_old, old_of_new):
    """Copy the candidates into the rows of list ``new`` (its ``row`` already set) and
    carry each pair's contact history from list ``old`` (``ContactList``s)."""
    ns = counts.shape[0]
    row, nbr, hist, touch = new
    old_row, old_nbr, old_hist, old_touch = old
    for i in prange(ns):
        k = row[i]
        oi = old_of_new[i]
        for m in range(counts[i]):
            j = cand[i, m]
            nbr[k] = j
            for q in range(6):
                hist[k, q] = 0.0
            touch[k] = 0
            _find_history(old_row, old_nbr, old_hist, old_touch, n_old, oi, old_of_new[j],
                          hist, touch, k)
            k += 1


@njit(cache=True, _nrt=False)
def _wall_candidates_range(lo, hi, s_pos, s_radius, skin, walls, cand, gap, counts):
    nw = walls.wall_kind.shape[0]
    cap = cand.shape[1]
    for i in range(lo, hi):
        n = 0
        lim = s_radius[i] + skin
        for w in range(nw):
            dist = wall_distance(w, walls, s_pos[i, 0], s_pos[i, 1], s_pos[i, 2])[6]
            if dist < lim:
                if n < cap:
                    cand[i, n] = w
                    gap[i, n] = dist - s_radius[i]
                n += 1
        counts[i] = n


@njit(parallel=True, cache=True)
def wall_candidates_kernel(s_pos, s_radius, skin, walls, cand, gap, counts, nparts):
    """cand[i, :counts[i]] = wall primitives within r_i + skin of sphere i; gap = the
    surface gap dist - r_i [m] at the build (counts[i] may exceed the width of cand);
    ``nparts`` parallel ranges of spheres."""
    ns = s_pos.shape[0]
    for part in prange(nparts):
        _wall_candidates_range(part * ns // nparts, (part + 1) * ns // nparts, s_pos, s_radius,
                               skin, walls, cand, gap, counts)


@njit(parallel=True, cache=True)
def wall_fill_kernel(cand, gap, counts, new, old, n_old, old_of_new, wgap):
    """Fill the sphere-wall list ``new`` and carry the history from ``old`` (wall
    indices never change); ``wgap`` receives each slot's gap at the build."""
    ns = counts.shape[0]
    wrow, wnbr, whist, wtouch = new
    old_row, old_nbr, old_hist, old_touch = old
    for i in prange(ns):
        k = wrow[i]
        oi = old_of_new[i]
        for m in range(counts[i]):
            w = cand[i, m]
            wnbr[k] = w
            wgap[k] = gap[i, m]
            for q in range(6):
                whist[k, q] = 0.0
            wtouch[k] = 0
            if 0 <= oi < n_old:
                for mm in range(old_row[oi], old_row[oi + 1]):
                    if old_nbr[mm] == w:
                        if old_touch[mm]:
                            for q in range(6):
                                whist[k, q] = old_hist[mm, q]
                            wtouch[k] = 1
                        break
            k += 1


@njit(cache=True)
def _prefix(counts, row):
    n = counts.shape[0]
    row[0] = 0
    for i in range(n):
        row[i + 1] = row[i] + counts[i]
    return row[n]


@njit(cache=True)
def balance_chunks(row, s_body, b_first, nchunk, chunk, bchunk):
    """Split the spheres into ``nchunk`` ranges of about equal work, cut at body starts.

    chunk[c] = first sphere and bchunk[c] = first body of chunk c. Work of sphere i:
    its list slots plus a constant (SPHERE_WORK slots) for its share of the integration;
    the force kernel and the integrator use the same split, so that a thread integrates
    the bodies whose contacts it computed (with the bodies sorted in space, little
    memory then moves between the cores).
    """
    ns = row.shape[0] - 1
    nb = b_first.shape[0]
    total = row[ns] + SPHERE_WORK * ns
    chunk[0] = 0
    bchunk[0] = 0
    i = 0
    for c in range(1, nchunk):
        target = (total * c) // nchunk
        while i < ns and row[i] + SPHERE_WORK * i < target:
            i += 1
        chunk[c] = ns
        bchunk[c] = nb
        if i < ns:
            bchunk[c] = s_body[i]
            chunk[c] = b_first[s_body[i]]
    chunk[nchunk] = ns
    bchunk[nchunk] = nb
    for c in range(1, nchunk + 1):
        if chunk[c] < chunk[c - 1]:
            chunk[c] = chunk[c - 1]
        if bchunk[c] < bchunk[c - 1]:
            bchunk[c] = bchunk[c - 1]


@njit(cache=True)
def _pair_candidates(spheres, skin, r_max, book, counts):
    """The candidate partners of every sphere (``pair_candidates_kernel``), in a buffer
    as wide as the last builds needed (so that the search normally runs once); returns
    (cand, total slots)."""
    s_pos = spheres.sphere_pos
    ns = s_pos.shape[0]
    cells = cell_sort_kernel(s_pos, spheres.sphere_radius, spheres.sphere_body,
                             2.0 * r_max + skin)
    cap = max(16, book[BOOK_CAND_CAP])
    while True:
        cand = np.empty((ns, cap + 1), np.int32)
        pair_candidates_kernel(s_pos, spheres.sphere_radius, spheres.sphere_body, skin, cells,
                               _HALF_STENCIL, cand, counts)
        need = 0
        total = 0
        for i in range(ns):
            need = max(need, counts[i])
            total += counts[i]
        if need <= cap:
            break
        cap = need + 8
    book[BOOK_CAND_CAP] = max(book[BOOK_CAND_CAP], need + 4)
    return cand, total


@njit(cache=True)
def _wall_candidates(spheres, walls, skin, book, wall_counts, nparts):
    """The wall primitives near every sphere (``wall_candidates_kernel``); returns
    (cand, gap, total slots)."""
    s_pos = spheres.sphere_pos
    ns = s_pos.shape[0]
    wcap = max(4, book[BOOK_WALL_CAP])
    while True:
        wcand = np.empty((ns, wcap), np.int32)
        wgap_c = np.empty((ns, wcap))
        wall_candidates_kernel(s_pos, spheres.sphere_radius, skin, walls, wcand, wgap_c,
                               wall_counts, nparts)
        need = 0
        wtotal = 0
        for i in range(ns):
            need = max(need, wall_counts[i])
            wtotal += wall_counts[i]
        if need <= wcap:
            break
        wcap = need + 4
    book[BOOK_WALL_CAP] = max(book[BOOK_WALL_CAP], need + 2)
    return wcand, wgap_c, wtotal


@njit(cache=True)
def _keep_old_lists(lists, ns):
    """Copy the current lists into the old buffers, whose history the build carries."""
    pairs, old_pairs, walls, old_walls = lists.pairs, lists.old_pairs, lists.walls, lists.old_walls
    nslot = pairs.row[ns]
    for i in range(ns + 1):
        old_pairs.row[i] = pairs.row[i]
        old_walls.row[i] = walls.row[i]
    old_pairs.nbr[:nslot] = pairs.nbr[:nslot]
    old_pairs.hist[:nslot] = pairs.hist[:nslot]
    old_pairs.touch[:nslot] = pairs.touch[:nslot]
    nw_slot = walls.row[ns]
    old_walls.nbr[:nw_slot] = walls.nbr[:nw_slot]
    old_walls.hist[:nw_slot] = walls.hist[:nw_slot]
    old_walls.touch[:nw_slot] = walls.touch[:nw_slot]


@njit(cache=True)
def rebuild_kernel(run, params, spheres, walls, lists, b_first, counts):
    """Rebuild both neighbour lists at skin ``run.skin[0]``; returns (status, needed).

    The lists are untouched on overflow (the slots needed are returned). Afterwards
    ``sphere_ref`` holds the centres of the build, ``old_of_new`` is the identity and
    the work split (``chunk``, ``bchunk``) follows the new list lengths.
    """
    s_pos = spheres.sphere_pos
    ns = s_pos.shape[0]
    skin = run.skin[0]
    book = run.book
    cand, total = _pair_candidates(spheres, skin, params.r_max, book, counts)
    if total > lists.pairs.nbr.shape[0]:
        return STATUS_OVERFLOW, total
    wall_counts = np.empty(ns, np.int64)
    wcand, wgap_c, wtotal = _wall_candidates(spheres, walls, skin, book, wall_counts,
                                             lists.chunk.shape[0] - 1)
    if wtotal > lists.walls.nbr.shape[0]:
        return STATUS_WALL_OVERFLOW, wtotal
    n_old = book[BOOK_NOLD]
    if book[BOOK_FORCE_REBUILD] != 2:
        # 2 = Python already put the previous list in the old buffers (after a remap)
        n_old = ns
        _keep_old_lists(lists, ns)
    _prefix(counts, lists.pairs.row)
    pair_fill_kernel(cand, counts, lists.pairs, lists.old_pairs, n_old, lists.old_of_new)
    _prefix(wall_counts, lists.walls.row)
    wall_fill_kernel(wcand, wgap_c, wall_counts, lists.walls, lists.old_walls, n_old,
                     lists.old_of_new, lists.wall_gap)
    old_of_new = lists.old_of_new
    s_ref = spheres.sphere_ref
    for i in range(ns):
        old_of_new[i] = i
        s_ref[i, 0] = s_pos[i, 0]
        s_ref[i, 1] = s_pos[i, 1]
        s_ref[i, 2] = s_pos[i, 2]
    balance_chunks(lists.pairs.row, spheres.sphere_body, b_first, lists.chunk.shape[0] - 1,
                   lists.chunk, lists.bchunk)
    book[BOOK_FORCE_REBUILD] = 0
    book[BOOK_NOLD] = ns
    book[BOOK_NREBUILD] += 1
    run.wall_disp[0] = 0.0
    return STATUS_OK, 0
