"""Contact forces (private): one helper per contact geometry, one loop over the lists.

:func:`pair_contact` (sphere-sphere) and :func:`wall_contact` (sphere-wall primitive)
evaluate one list slot: geometry, contact point velocity, the laws of ``_laws.py``
(through ``normal_law`` / ``rolling_law``, which pick the law of the parameter tuple's
class when the kernel is compiled), the history update and the partner's share.
:func:`force_chunk` runs them over the spheres of one chunk; :func:`force_kernel`
runs the chunks in parallel, chunk c adding into its own buffer ``acc[c]`` (no
atomics). The reaction of each sphere-wall force goes, the same way, to the chunk's
row ``wall_force[c, group]``: the force on a wall group (a blade's draft) is summed in
the same pass, from the same numbers, and the spheres' own sums do not change.

Forces on i: F = F_n n + F_t; on j: -F, with the contact point in the middle of the
overlap (a wall: at the sphere's surface point below the wall). Everything is summed per
*body* (``acc[c, b, :]``, ``ACC_*`` columns): the force [N], the torque about the body's
centre of mass [N m] (arm = sphere arm + contact arm), and the rolling resistances of
the constant-torque models, which the integrator applies and limits: ``ACC_ROLL`` the
slipping pair torques [N m], ``ACC_STICK`` the sticking capacities [N m], delivered
also at omega = 0. Per-body sums keep the integrator's gather to one row per body and
chunk (7x less than per sphere for the wheat grain, and 7x less memory shared between
the threads). The buffers are zero on entry (the integrator zeroes what it reads).

Each sphere's sums are carried through its contacts as a tuple (force, torque, slipping
rolling torque, capacity) in the order of its list slots, pairs first: a change to
that order changes the rounding of the sums, and the stored regression states notice.
"""

import math

import numpy as np
from numba import njit, prange

from demcal.dem._arrays import ACC_F, ACC_ROLL, ACC_STICK, ACC_T
from demcal.dem._laws import normal_law, rolling_law
from demcal.dem._walls import wall_distance, wall_point_velocity


@njit(inline="always", cache=True)
def _forget(hist, touch, k):
    """A contact that opened: no history, not touching."""
    touch[k] = 0
    for q in range(6):
        hist[k, q] = 0.0


@njit(inline="always", cache=True)
def partner_share(acc, c, bj, fx, fy, fz, tjx, tjy, tjz, px, py, pz, stick_j):
    """Body j's share of a pair contact into its chunk's row ``acc[c, bj]``: the force
    -F [N], its torque [N m], the slipping rolling torque -p [N m] and its sticking
    capacity [N m]. (The batched backend, whose full lists visit each pair from both
    sides, compiles :func:`pair_contact` with a share that does nothing.)"""
    acc[c, bj, ACC_F] -= fx
    acc[c, bj, ACC_F + 1] -= fy
    acc[c, bj, ACC_F + 2] -= fz
    acc[c, bj, ACC_ROLL] -= px
    acc[c, bj, ACC_ROLL + 1] -= py
    acc[c, bj, ACC_ROLL + 2] -= pz
    acc[c, bj, ACC_STICK] += stick_j
    acc[c, bj, ACC_T] += tjx
    acc[c, bj, ACC_T + 1] += tjy
    acc[c, bj, ACC_T + 2] += tjz


@njit(inline="always", cache=True)
def wall_share(wforce, c, g, fx, fy, fz):
    """The reaction -F [N] of a sphere-wall contact on wall group g, into row c."""
    wforce[c, g, 0] -= fx
    wforce[c, g, 1] -= fy
    wforce[c, g, 2] -= fz


@njit(inline="always", cache=True)
def pair_contact(normal, rolling, own, sums, ovmax, k, c, spheres, bodies, tables, pairs, acc,
                 near, dt):
    """Slot k of the pair list: sphere i (``own`` = its x, y, z, r, material, body, the
    body's omega and velocity, the sphere's arm) against sphere j = nbr[k].

    Returns (sums, ovmax, hit, touching): sphere i's running sums with this contact's
    share, the largest overlap ratio so far, 1 if a law was applied (a contact, or one
    that starts within half a step: ``near`` [m] bounds that gap; normal force only, no
    tangential spring yet) and 1 if the spheres overlap now. Body j's share goes to
    ``acc[c, body j]``.
    """
    xi, yi, zi, ri, mi, bi, wix, wiy, wiz, vix, viy, viz, eix, eiy, eiz = own
    fix, fiy, fiz, tix, tiy, tiz, rix, riy, riz, ric = sums
    s_pos = spheres.sphere_pos
    s_arm = spheres.sphere_arm
    b_vel = bodies.body_vel
    b_omega = bodies.body_omega
    hist = pairs.hist
    touch = pairs.touch
    j = pairs.nbr[k]
    dx = xi - s_pos[j, 0]
    dy = yi - s_pos[j, 1]
    dz = zi - s_pos[j, 2]
    rj = spheres.sphere_radius[j]
    rsum = ri + rj
    d2 = dx * dx + dy * dy + dz * dz
    reach = rsum + near
    if d2 >= reach * reach:
        if touch[k]:
            _forget(hist, touch, k)
        return sums, ovmax, 0, 0
    touching = 0
    if d2 >= rsum * rsum:
        if touch[k]:
            _forget(hist, touch, k)
    else:
        touch[k] = 1
        touching = 1
    dist = math.sqrt(d2)
    inv = 1.0 / dist
    nx = dx * inv
    ny = dy * inv
    nz = dz * inv
    d = rsum - dist
    # arms from the sphere centres to the contact point
    li = ri - 0.5 * d
    lj = rj - 0.5 * d
    aix = -nx * li
    aiy = -ny * li
    aiz = -nz * li
    ajx = nx * lj
    ajy = ny * lj
    ajz = nz * lj
    bj = spheres.sphere_body[j]
    wjx, wjy, wjz = b_omega[bj, 0], b_omega[bj, 1], b_omega[bj, 2]
    # arms from each body's centre of mass to the contact point; the contact point
    # velocities V + omega x arm (sphere velocities are not stored)
    cix = eix + aix
    ciy = eiy + aiy
    ciz = eiz + aiz
    ex = s_arm[j, 0] + ajx
    ey = s_arm[j, 1] + ajy
    ez = s_arm[j, 2] + ajz
    vx = (vix + wiy * ciz - wiz * ciy) - (b_vel[bj, 0] + wjy * ez - wjz * ey)
    vy = (viy + wiz * cix - wix * ciz) - (b_vel[bj, 1] + wjz * ex - wjx * ez)
    vz = (viz + wix * ciy - wiy * cix) - (b_vel[bj, 2] + wjx * ey - wjy * ex)
    # the deepest overlap within the step (the law's window)
    d_hi = d + 0.5 * dt * abs(vx * nx + vy * ny + vz * nz)
    if d_hi <= 0.0:
        return sums, ovmax, 0, touching  # no contact within this step
    rr = min(ri, rj)
    if d_hi > ovmax * rr:
        ovmax = d_hi / rr
    mj = spheres.sphere_material[j]
    m_i = bodies.body_mass[bi]
    m_j = bodies.body_mass[bj]
    m_eff = m_i * m_j / (m_i + m_j)
    r_eff = ri * rj / rsum
    fn, ftx, fty, ftz, sx, sy, sz, s_n = normal_law(
        normal, d, nx, ny, nz, vx, vy, vz, hist[k, 0], hist[k, 1], hist[k, 2],
        r_eff, m_eff, tables.e_star[mi, mj], tables.g_star[mi, mj], tables.damp[mi, mj],
        tables.mu_s[mi, mj], dt,
    )
    hist[k, 0] = sx
    hist[k, 1] = sy
    hist[k, 2] = sz
    fx = fn * nx + ftx
    fy = fn * ny + fty
    fz = fn * nz + ftz
    fix += fx
    fiy += fy
    fiz += fz
    tix += aiy * fz - aiz * fy
    tiy += aiz * fx - aix * fz
    tiz += aix * fy - aiy * fx
    tjx = -(ey * fz - ez * fy)
    tjy = -(ez * fx - ex * fz)
    tjz = -(ex * fy - ey * fx)
    ii = bodies.body_imin[bi] + m_i * li * li
    ij = bodies.body_imin[bj] + m_j * lj * lj
    ux, uy, uz, px, py, pz, stick_i, stick_j, ax, ay, az = rolling_law(
        rolling, fn, s_n, tables.mu_r[mi, mj], r_eff, nx, ny, nz, wix - wjx, wiy - wjy,
        wiz - wjz, ii * ij / (ii + ij), math.sqrt(cix * cix + ciy * ciy + ciz * ciz),
        math.sqrt(ex * ex + ey * ey + ez * ez), hist[k, 3], hist[k, 4], hist[k, 5], dt)
    if touching:
        # a contact that starts within the step (no overlap yet) keeps no rolling
        # spring: nothing would clear it if the gap opened again (the slot is not
        # touching), and a later contact would inherit it only until the next build
        hist[k, 3] = ax
        hist[k, 4] = ay
        hist[k, 5] = az
    rix += px
    riy += py
    riz += pz
    ric += stick_i
    tix += ux
    tiy += uy
    tiz += uz
    partner_share(acc, c, bj, fx, fy, fz, tjx - ux, tjy - uy, tjz - uz, px, py, pz, stick_j)
    return (fix, fiy, fiz, tix, tiy, tiz, rix, riy, riz, ric), ovmax, 1, touching


@njit(inline="always", cache=True)
def wall_contact(normal, rolling, own, sums, ovmax, k, c, bodies, walls, tables, wlist, wforce,
                 near, dt):
    """Slot k of the wall list: sphere i (``own``, as :func:`pair_contact`) against wall
    primitive w = nbr[k] (R* = R_i, m* = the body's mass, the wall's prescribed velocity
    at the contact point; a wall is not pushed back, but the force on it, -F, is added
    to ``wforce[c, its group]`` [N]). Returns (sums, ovmax, hit, touching) as
    :func:`pair_contact`."""
    xi, yi, zi, ri, mi, bi, wix, wiy, wiz, vix, viy, viz, eix, eiy, eiz = own
    fix, fiy, fiz, tix, tiy, tiz, rix, riy, riz, ric = sums
    whist = wlist.hist
    wtouch = wlist.touch
    w = wlist.nbr[k]
    cx, cy, cz, nx, ny, nz, dist, feat = wall_distance(w, walls, xi, yi, zi)
    d = ri - dist
    touching = 0
    if d <= 0.0:
        if wtouch[k]:
            _forget(whist, wtouch, k)
        if d + near <= 0.0:
            return sums, ovmax, 0, 0
    else:
        wtouch[k] = 1
        touching = 1
    li = ri - 0.5 * d
    aix = -nx * li
    aiy = -ny * li
    aiz = -nz * li
    g = walls.wall_group[w]
    pvx, pvy, pvz = wall_point_velocity(g, xi + aix, yi + aiy, zi + aiz, walls.group_vel,
                                        walls.group_pivot, walls.group_omega)
    cix = eix + aix
    ciy = eiy + aiy
    ciz = eiz + aiz
    vx = vix + wiy * ciz - wiz * ciy - pvx
    vy = viy + wiz * cix - wix * ciz - pvy
    vz = viz + wix * ciy - wiy * cix - pvz
    d_hi = d + 0.5 * dt * abs(vx * nx + vy * ny + vz * nz)
    if d_hi <= 0.0:
        return sums, ovmax, 0, touching
    if d_hi > ovmax * ri:
        ovmax = d_hi / ri
    mj = walls.wall_material[w]
    m_eff = bodies.body_mass[bi]
    fn, ftx, fty, ftz, sx, sy, sz, s_n = normal_law(
        normal, d, nx, ny, nz, vx, vy, vz, whist[k, 0], whist[k, 1], whist[k, 2],
        ri, m_eff, tables.e_star[mi, mj], tables.g_star[mi, mj], tables.damp[mi, mj],
        tables.mu_s[mi, mj], dt,
    )
    whist[k, 0] = sx
    whist[k, 1] = sy
    whist[k, 2] = sz
    fx = fn * nx + ftx
    fy = fn * ny + fty
    fz = fn * nz + ftz
    fix += fx
    fiy += fy
    fiz += fz
    wall_share(wforce, c, g, fx, fy, fz)
    tix += aiy * fz - aiz * fy
    tiy += aiz * fx - aix * fz
    tiz += aix * fy - aiy * fx
    g_omega = walls.group_omega
    ux, uy, uz, px, py, pz, stick_i, stick_j, ax, ay, az = rolling_law(
        rolling, fn, s_n, tables.mu_r[mi, mj], ri, nx, ny, nz, wix - g_omega[g, 0],
        wiy - g_omega[g, 1], wiz - g_omega[g, 2], bodies.body_imin[bi] + m_eff * li * li,
        math.sqrt(cix * cix + ciy * ciy + ciz * ciz), 0.0, whist[k, 3], whist[k, 4],
        whist[k, 5], dt)
    if touching:  # as in pair_contact: no rolling spring before the overlap
        whist[k, 3] = ax
        whist[k, 4] = ay
        whist[k, 5] = az
    rix += px
    riy += py
    riz += pz
    ric += stick_i
    tix += ux
    tiy += uy
    tiz += uz
    return (fix, fiy, fiz, tix, tiy, tiz, rix, riy, riz, ric), ovmax, 1, touching


@njit(cache=True, _nrt=False)
def force_chunk(c, normal, rolling, spheres, bodies, walls, tables, pairs, wlist, wall_gap,
                chunk, work, near, wall_disp, dt):
    """All contacts of the spheres chunk[c]:chunk[c + 1]; their sums go to work.acc[c].

    A wall slot not in contact is skipped while its build-time gap exceeds the distance
    the sphere's body moved since the build (sqrt ``body_disp2``) plus the walls' motion
    bound ``wall_disp`` [m], both half a step ahead (< 0: the lists were built this
    step, nothing moved): most spheres of a resting heap then never compute a closest
    point. ``work.wall_force[c]`` receives the force on each wall group [N] (zero on
    entry). ``stats[c]`` receives the largest overlap ratio (the deepest overlap within
    the step over the smaller radius) and the pair and wall contacts.
    """
    acc = work.acc
    wforce = work.wall_force
    s_pos = spheres.sphere_pos
    s_arm = spheres.sphere_arm
    b_vel = bodies.body_vel
    b_omega = bodies.body_omega
    row = pairs.row
    wrow = wlist.row
    wtouch = wlist.touch
    ovmax = 0.0
    ncontact = 0
    nwall = 0
    for i in range(chunk[c], chunk[c + 1]):
        bi = spheres.sphere_body[i]
        own = (s_pos[i, 0], s_pos[i, 1], s_pos[i, 2], spheres.sphere_radius[i],
               spheres.sphere_material[i], bi, b_omega[bi, 0], b_omega[bi, 1], b_omega[bi, 2],
               b_vel[bi, 0], b_vel[bi, 1], b_vel[bi, 2], s_arm[i, 0], s_arm[i, 1], s_arm[i, 2])
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        nhit = 0  # laws applied to sphere i this step (pre-contacts included)
        for k in range(row[i], row[i + 1]):
            sums, ovmax, hit, touching = pair_contact(normal, rolling, own, sums, ovmax, k, c,
                                                      spheres, bodies, tables, pairs, acc,
                                                      near, dt)
            nhit += hit
            ncontact += touching
        slack = near  # lists built this step: only the gaps below near can close
        if wall_disp >= 0.0 and wrow[i + 1] > wrow[i]:
            slack = math.sqrt(bodies.body_disp2[bi]) + wall_disp
        for k in range(wrow[i], wrow[i + 1]):
            if wall_gap[k] > slack and not wtouch[k]:
                continue  # it cannot have closed its build-time gap yet
            sums, ovmax, hit, touching = wall_contact(normal, rolling, own, sums, ovmax, k, c,
                                                      bodies, walls, tables, wlist, wforce,
                                                      near, dt)
            nhit += hit
            nwall += touching
        if nhit == 0:
            continue  # no contact of sphere i: nothing to add (most spheres in flight)
        # sphere i's sums to its body: torque about the centre of mass
        fix, fiy, fiz, tix, tiy, tiz, rix, riy, riz, ric = sums
        ex, ey, ez = s_arm[i, 0], s_arm[i, 1], s_arm[i, 2]
        acc[c, bi, ACC_F] += fix
        acc[c, bi, ACC_F + 1] += fiy
        acc[c, bi, ACC_F + 2] += fiz
        acc[c, bi, ACC_T] += tix + ey * fiz - ez * fiy
        acc[c, bi, ACC_T + 1] += tiy + ez * fix - ex * fiz
        acc[c, bi, ACC_T + 2] += tiz + ex * fiy - ey * fix
        acc[c, bi, ACC_ROLL] += rix
        acc[c, bi, ACC_ROLL + 1] += riy
        acc[c, bi, ACC_ROLL + 2] += riz
        acc[c, bi, ACC_STICK] += ric
    work.stats[c, 0] = ovmax
    work.stats[c, 1] = ncontact
    work.stats[c, 2] = nwall


@njit(parallel=True, cache=True)
def force_kernel(normal, rolling, spheres, bodies, walls, tables, pairs, wlist, wall_gap, chunk,
                 work, near, wall_disp, dt):
    """All contacts of all spheres, one parallel task per chunk (:func:`force_chunk`).

    ``normal``, ``rolling``: the laws' parameter tuples (their classes pick the laws);
    ``pairs``, ``wlist``: the pair and wall lists (``ContactList``; arguments of their
    own: Numba's parallel loops take a ``NamedTuple`` only as an argument of the
    function); ``near`` [m] bounds the gap at which a contact can start within the next
    half step (dt x the largest approach speed): the law integrates the normal force
    over the step (``hertz_mindlin_law``), so a pair whose gap is below dt |v_n| / 2
    already receives the share of the step it will spend in contact.
    """
    for c in prange(chunk.shape[0] - 1):
        # np.int64: Numba types the loop index int64 in its first pass and uint64 in the
        # parallel one; one type compiles force_chunk once per law, not twice
        force_chunk(np.int64(c), normal, rolling, spheres, bodies, walls, tables, pairs, wlist,
                    wall_gap, chunk, work, near, wall_disp, dt)
