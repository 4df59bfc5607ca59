"""Compiled loops of the engine (private). Outputs are the last arguments.

Tiers: the laws of ``_laws.py`` are inlined into one generic loop per contact geometry
(sphere-sphere, sphere-wall primitive); ``run_chunk_kernel`` runs many time steps in
one compiled call so that Python costs nothing per step. Nothing here raises for
capacity: a full neighbour buffer makes the chunk stop *before* the step it could not
prepare, with status ``STATUS_OVERFLOW`` and the size it needs in ``info``; Python
grows the buffers and calls again (the state is consistent at every step boundary).

Data layout (struct of arrays, float64 SI units, bodies contiguous in sphere order):

- bodies (nb): ``pos, vel (nb, 3)``, ``quat (nb, 4)`` (w, x, y, z), body -> world;
  ``angmom (nb, 3)`` world-frame angular momentum about the centre of mass;
  ``omega (nb, 3)``; ``mass (nb)``; ``inertia (nb, 3)`` principal moments; ``first,
  count (nb)`` sphere ranges; ``fixed (nb)`` int8 (1 = not integrated).
- spheres (ns): ``body, material``; ``local (ns, 3)`` centre in the principal body frame;
  ``radius``; derived ``pos, vel, arm = pos - body pos (ns, 3)``; ``ref (ns, 3)`` centre
  at the last neighbour build.
- neighbour list (half list, each pair once, in the row of the sphere that found it
  with the half stencil): ``row (ns + 1)``,
  ``nbr (cap)`` int32, ``hist (cap, 6)`` tangential spring [m] and rolling angle [rad]
  per slot; ``touch (cap)`` uint8, 1 while the slot is in contact. Wall list likewise
  (``wrow, wnbr, whist, wtouch``) with wall primitive indices and ``wgap`` the surface
  gap at the build (a slot whose gap exceeds the distance moved since is skipped).
- history is carried to the new list at every rebuild, through ``old_of_new`` when
  bodies were inserted or deleted (pairs found in the other order get the negated
  history).

Parallelism (Numba prange, two parallel regions per step): the force kernel splits the
sphere rows into chunks of equal slot counts; chunk c adds into its own force buffer,
so no atomics; the integrator gathers the buffers per body, zeroes them, advances the
body and computes the sphere kinematics of the next step.

Time integration (per step, leapfrog/velocity-Verlet equivalent):
forces from x_n, v_{n-1/2}; v_{n+1/2} = v_{n-1/2} + dt F/m; x_{n+1} = x_n + dt v_{n+1/2}.
The normal contact force is the law's mean over the kick (``hertz_mindlin_law``: Hertz
powers averaged over the step, damping on the implicit mid-step velocity), so contacts
closer than dt |v_n| / 2 already act (``near`` in ``force_kernel``; the lists reach them);
world angular momentum L += dt T, then the free rotation of the rigid body over dt by the
symplectic splitting of Dullweber, Leimkuhler & McLachlan (J. Chem. Phys. 107 (1997)
5840): body-frame rotations about the principal axes x(dt/2) y(dt/2) z(dt) y(dt/2)
x(dt/2), each exact; spherical tops (I1 = I2 = I3) rotate exactly about omega.
"""

import math

import numpy as np
from numba import njit, prange

from demcal.dem import _geometry as geo
from demcal.dem._laws import (
    epsd_rolling_law,
    hertz_mindlin_law,
    rvd_rolling_law,
    standard_rolling_law,
)
from demcal.dem._rotation import mat_t_vec as _mat_t_vec
from demcal.dem._rotation import mat_vec as _mat_vec
from demcal.dem._rotation import quat_mul as _quat_mul
from demcal.dem._rotation import rotation_matrix as _rotation_matrix
from demcal.dem._walls import advance_wall_poses, wall_point_velocity

ROLL_NONE = 0
ROLL_STANDARD = 1
ROLL_RVD = 2
ROLL_EPSD = 3

STATUS_OK = 0
STATUS_OVERFLOW = 1  # info = slots needed (pairs)
STATUS_WALL_OVERFLOW = 2  # info = slots needed (walls)
STATUS_OVERLAP = 3  # info = -1; fp_out[0] = ratio
STATUS_LEFT = 4  # info = body index
STATUS_STOP_TIME = 5

# float params (pf)
PF_DT, PF_SKIN, PF_GX, PF_GY, PF_GZ, PF_ETA_R, PF_MAX_OVERLAP = 0, 1, 2, 3, 4, 5, 6
PF_LO = 7  # 7, 8, 9
PF_HI = 10  # 10, 11, 12
PF_T = 13
PF_WALL_DISP = 14  # accumulated wall displacement bound since the last build [m]
PF_RMAX = 15
# adaptive skin: bounds [m] and the ratio K [m] of a list build's cost to the cost per
# step of one metre of skin (PF_SKIN_MIN == PF_SKIN_MAX: a fixed skin)
PF_SKIN_MIN, PF_SKIN_MAX, PF_SKIN_K = 16, 17, 18
N_PF = 19
# int params (pi)
PI_ROLL, PI_CLIP, PI_FORCE_REBUILD, PI_NOLD, PI_NCHUNK, PI_NREBUILD = 0, 1, 2, 3, 4, 5
PI_NSTEP = 6
PI_CAND_CAP = 7  # candidates per sphere the last builds needed (0 = not yet known)
PI_WALL_CAP = 8  # wall candidates per sphere likewise
PI_BUILD_STEP = 9  # step count at the last list build
N_PI = 10

#: the adaptive skin may shrink after this many steps without a build
SKIN_SHRINK_AFTER = 1000
# columns of the per-body force accumulators acc (nchunk, nbodies, N_ACC)
ACC_F, ACC_T, ACC_ROLL, ACC_STICK = 0, 3, 6, 9
N_ACC = 10
#: work of one sphere outside its list slots (integration, loop overhead), in slots
SPHERE_WORK = 4
# chunk statistics (nchunk, 4): max overlap ratio, pair contacts, wall contacts, spare
N_STAT = 4


# --- neighbour lists -----------------------------------------------------------------


@njit(inline="always", cache=True)
def _cell_hash(ix, iy, iz, mask):
    return ((ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)) & mask


@njit(cache=True)
def cell_sort_kernel(s_pos, cell_size):
    """Spatial hashing of spheres into cubic cells of edge h = cell_size [m].

    Cells are integer coordinates over the spheres' bounding box, hashed into M buckets
    (a power of two >= 2 ns); a counting sort groups the spheres by bucket. Memory and
    time do not depend on the extent of the domain, so the cells stay as small as the
    contact range allows. Returns (bucket_start (M + 1), bucket_sphere (ns), sphere_cell
    (ns, 3) int64, sphere_key (ns) int64 packed cell coordinates, mask = M - 1).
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
    return start, order, cell, key, mask


@njit(cache=True)
def sorted_copies_kernel(order, s_pos, s_radius, s_body, s_key):
    """Sphere data in bucket order (x, y, z, r; body; key): the search reads memory
    contiguously instead of gathering from four arrays."""
    ns = order.shape[0]
    p4 = np.empty((ns, 4))
    body = np.empty(ns, np.int64)
    key = np.empty(ns, np.int64)
    for m in range(ns):
        j = order[m]
        p4[m, 0] = s_pos[j, 0]
        p4[m, 1] = s_pos[j, 1]
        p4[m, 2] = s_pos[j, 2]
        p4[m, 3] = s_radius[j]
        body[m] = s_body[j]
        key[m] = s_key[j]
    return p4, body, key


#: the 13 "forward" neighbour cells of the half stencil (each cell pair visited once)
_HALF_STENCIL = np.array(
    [(dx, dy, dz) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)
     if dz > 0 or (dz == 0 and dy > 0) or (dz == 0 and dy == 0 and dx > 0)], dtype=np.int64)


@njit(parallel=True, cache=True)
def pair_candidates_kernel(s_pos, s_radius, s_body, skin, bucket_start, bucket_sphere,
                           s_cell, s_key, mask, stencil, p4, sbody, skey, cand, counts):
    """Half-stencil search: each pair of spheres of different bodies closer than
    r_i + r_j + skin is found exactly once, by the sphere i whose cell comes first in
    the stencil order (or the lower index within one cell); cand[i, :counts[i]] are its
    partners. counts[i] may exceed cap = cand.shape[1] - 1 (the caller retries with more
    room); the last column is scratch for the branch-free writes."""
    ns = s_pos.shape[0]
    cap = cand.shape[1] - 1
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
def pair_fill_kernel(cand, counts, row, old_row, old_nbr, old_hist, old_touch, n_old,
                     old_of_new, nbr, hist, touch):
    """Copy the candidates into the list rows and carry each pair's contact history."""
    ns = counts.shape[0]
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


@njit(inline="always", cache=True)
def _wall_distance(w, w_kind, w_geom, w_group, g_origin, g_quat, x, y, z):
    """Closest point, normal (world) and centre distance of sphere centre x to wall w."""
    g = w_group[w]
    o = g_origin[g]
    q = g_quat[g]
    lx, ly, lz = geo.to_local(o, q, x, y, z)
    cx, cy, cz, nx, ny, nz, dist, feat = geo.closest_point_of_kind(w_kind[w], w_geom[w], lx, ly,
                                                                   lz)
    cx, cy, cz = geo.to_world(o, q, cx, cy, cz)
    nx, ny, nz = geo.rotate_to_world(q, nx, ny, nz)
    return cx, cy, cz, nx, ny, nz, dist, feat


@njit(parallel=True, cache=True)
def wall_candidates_kernel(s_pos, s_radius, skin, w_kind, w_geom, w_group, g_origin, g_quat,
                           cand, gap, counts):
    """cand[i, :counts[i]] = wall primitives within r_i + skin of sphere i; gap = the
    surface gap dist - r_i [m] at the build."""
    ns = s_pos.shape[0]
    nw = w_kind.shape[0]
    cap = cand.shape[1]
    for i in prange(ns):
        n = 0
        lim = s_radius[i] + skin
        for w in range(nw):
            dist = _wall_distance(w, w_kind, w_geom, w_group, g_origin, g_quat,
                                  s_pos[i, 0], s_pos[i, 1], s_pos[i, 2])[6]
            if dist < lim:
                if n < cap:
                    cand[i, n] = w
                    gap[i, n] = dist - s_radius[i]
                n += 1
        counts[i] = n


@njit(parallel=True, cache=True)
def wall_fill_kernel(cand, gap, counts, wrow, old_row, old_nbr, old_hist, old_touch, n_old,
                     old_of_new, wnbr, whist, wtouch, wgap):
    """Fill the sphere-wall list and carry the history (wall indices never change)."""
    ns = counts.shape[0]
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
def _balance_chunks(row, s_body, b_first, nchunk, chunk, bchunk):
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


# --- forces --------------------------------------------------------------------------


@njit(inline="always", cache=True)
def _relative_rolling(roll, fn, s_n, mr, r_eff, nx, ny, nz, wx, wy, wz, i_eff, eta_r, dt,
                      hist, k):
    """The rolling resistance on the relative rotation w = w_i - w_j of one contact, for
    the "rvd" and "epsd" models (``i_eff`` [kg m^2] about the contact point).

    Returns (tau (3), slip (3), stick): "epsd" gives a torque tau on i [N m] applied now
    (and keeps its spring angle in hist[k, 3:6]); "rvd" gives its slipping pair torque
    and sticking capacity [N m] for the integrator's limiter (tau = 0)."""
    if roll == ROLL_RVD:
        px, py, pz, um = rvd_rolling_law(fn, mr, r_eff, nx, ny, nz, wx, wy, wz, i_eff, dt)
        return 0.0, 0.0, 0.0, px, py, pz, um
    ux, uy, uz, ax, ay, az = epsd_rolling_law(fn, s_n, mr, r_eff, nx, ny, nz, wx, wy, wz,
                                              hist[k, 3], hist[k, 4], hist[k, 5], i_eff,
                                              eta_r, dt)
    hist[k, 3] = ax
    hist[k, 4] = ay
    hist[k, 5] = az
    return ux, uy, uz, 0.0, 0.0, 0.0, 0.0


@njit(parallel=True, cache=True)
def force_kernel(chunk, row, nbr, hist, touch, wrow, wnbr, whist, wtouch, wgap, wall_disp,
                 near, b_disp2, s_pos, b_vel, s_arm,
                 s_radius, s_material, s_body, b_mass, b_omega, b_imin, w_kind, w_geom,
                 w_material, w_group, g_origin, g_quat, g_vel, g_pivot, g_omega,
                 e_star, g_star, damp, mu_s, mu_r, dt, roll, clip, eta_r,
                 acc, stats):
    """All contacts of the spheres of each chunk; chunk c adds into buffer c.

    Sphere-sphere contacts of the half list (R* = R_i R_j/(R_i + R_j), m* from the body
    masses) and sphere-wall contacts (R* = R_i, m* = body mass, the wall's prescribed
    velocity at the contact point).

    Forces on i: F = F_n n + F_t; on j: -F, with the contact point in the middle of the
    overlap. Everything is summed per *body* (``acc[c, b, :]``, ``ACC_*`` columns): the
    force [N], the torque about the body's centre of mass [N m] (arm = sphere arm +
    contact arm), and the rolling torques of the constant-torque models ("standard",
    "rvd"), which the integrator applies and limits: ``ACC_ROLL`` the slipping "rvd"
    pair torques [N m], ``ACC_STICK`` the sticking capacity M [N m] (all "standard"
    contacts, the sticking "rvd" ones), delivered also at omega = 0. Per-body sums keep
    the integrator's gather to one row per body and chunk (7x less than per sphere for
    the wheat grain, and 7x less memory shared between the threads).
    The buffers are zero on entry (the integrator zeroes what it reads).

    A wall slot not in contact is skipped while its build-time gap exceeds the distance
    the sphere's body moved since the build (sqrt ``b_disp2``) plus the walls' motion
    bound ``wall_disp`` [m], both half a step ahead (< 0: the lists were built this
    step, nothing moved): most spheres of a resting heap then never compute a closest
    point.

    ``near`` [m] bounds the gap at which a contact can start within the next half step
    (dt x the largest approach speed): the law integrates the normal force over the
    step (``hertz_mindlin_law``), so a pair whose gap is below dt |v_n| / 2 already
    receives the share of the step it will spend in contact (normal force only; it is
    not counted as touching and has no tangential spring yet).
    """
    nchunk = chunk.shape[0] - 1
    for c in prange(nchunk):
        lo = chunk[c]
        ovmax = 0.0
        ncontact = 0
        nwall = 0
        for i in range(lo, chunk[c + 1]):
            nhit = 0  # laws applied to sphere i this step (pre-contacts included)
            xi, yi, zi = s_pos[i, 0], s_pos[i, 1], s_pos[i, 2]
            ri = s_radius[i]
            mi = s_material[i]
            bi = s_body[i]
            wix, wiy, wiz = b_omega[bi, 0], b_omega[bi, 1], b_omega[bi, 2]
            vix, viy, viz = b_vel[bi, 0], b_vel[bi, 1], b_vel[bi, 2]
            eix, eiy, eiz = s_arm[i, 0], s_arm[i, 1], s_arm[i, 2]
            fix = 0.0
            fiy = 0.0
            fiz = 0.0
            tix = 0.0
            tiy = 0.0
            tiz = 0.0
            rix = 0.0
            riy = 0.0
            riz = 0.0
            ric = 0.0
            for k in range(row[i], row[i + 1]):
                j = nbr[k]
                dx = xi - s_pos[j, 0]
                dy = yi - s_pos[j, 1]
                dz = zi - s_pos[j, 2]
                rj = s_radius[j]
                rsum = ri + rj
                d2 = dx * dx + dy * dy + dz * dz
                reach = rsum + near
                if d2 >= reach * reach:
                    if touch[k]:
                        touch[k] = 0
                        for q in range(6):
                            hist[k, q] = 0.0
                    continue
                if d2 >= rsum * rsum:
                    if touch[k]:
                        touch[k] = 0
                        for q in range(6):
                            hist[k, q] = 0.0
                else:
                    touch[k] = 1
                    ncontact += 1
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
                bj = s_body[j]
                wjx, wjy, wjz = b_omega[bj, 0], b_omega[bj, 1], b_omega[bj, 2]
                # arms from each body's centre of mass to the contact point; the contact
                # point velocities V + omega x arm (sphere velocities are not stored)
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
                    continue  # no contact within this step
                nhit += 1
                rr = min(ri, rj)
                if d_hi > ovmax * rr:
                    ovmax = d_hi / rr
                mj = s_material[j]
                m_i = b_mass[bi]
                m_j = b_mass[bj]
                m_eff = m_i * m_j / (m_i + m_j)
                r_eff = ri * rj / rsum
                fn, ftx, fty, ftz, sx, sy, sz, s_n = hertz_mindlin_law(
                    d, nx, ny, nz, vx, vy, vz, hist[k, 0], hist[k, 1], hist[k, 2],
                    r_eff, m_eff, e_star[mi, mj], g_star[mi, mj], damp[mi, mj], mu_s[mi, mj],
                    dt, clip,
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
                acc[c, bj, ACC_F] -= fx
                acc[c, bj, ACC_F + 1] -= fy
                acc[c, bj, ACC_F + 2] -= fz
                tjx = -(ey * fz - ez * fy)
                tjy = -(ez * fx - ex * fz)
                tjz = -(ex * fy - ey * fx)
                if roll != ROLL_NONE:
                    mr = mu_r[mi, mj]
                    if roll == ROLL_STANDARD:
                        arm_j = math.sqrt(ex * ex + ey * ey + ez * ez)
                        arm_i = math.sqrt(cix * cix + ciy * ciy + ciz * ciz)
                        # capacities; the integrator acts against each body's trial omega
                        ric += standard_rolling_law(fn, mr, arm_i)
                        acc[c, bj, ACC_STICK] += standard_rolling_law(fn, mr, arm_j)
                    else:
                        ii = b_imin[bi] + m_i * li * li
                        ij = b_imin[bj] + m_j * lj * lj
                        ux, uy, uz, px, py, pz, um = _relative_rolling(
                            roll, fn, s_n, mr, r_eff, nx, ny, nz, wix - wjx, wiy - wjy,
                            wiz - wjz, ii * ij / (ii + ij), eta_r, dt, hist, k)
                        if roll == ROLL_RVD:
                            rix += px
                            riy += py
                            riz += pz
                            ric += um
                            acc[c, bj, ACC_ROLL] -= px
                            acc[c, bj, ACC_ROLL + 1] -= py
                            acc[c, bj, ACC_ROLL + 2] -= pz
                            acc[c, bj, ACC_STICK] += um
                        tix += ux
                        tiy += uy
                        tiz += uz
                        tjx -= ux
                        tjy -= uy
                        tjz -= uz
                acc[c, bj, ACC_T] += tjx
                acc[c, bj, ACC_T + 1] += tjy
                acc[c, bj, ACC_T + 2] += tjz
            slack = near  # lists built this step: only the gaps below near can close
            if wall_disp >= 0.0 and wrow[i + 1] > wrow[i]:
                slack = math.sqrt(b_disp2[bi]) + wall_disp
            for k in range(wrow[i], wrow[i + 1]):
                if wgap[k] > slack and not wtouch[k]:
                    continue  # it cannot have closed its build-time gap yet
                w = wnbr[k]
                cx, cy, cz, nx, ny, nz, dist, feat = _wall_distance(
                    w, w_kind, w_geom, w_group, g_origin, g_quat, xi, yi, zi)
                d = ri - dist
                if d <= 0.0:
                    if wtouch[k]:
                        wtouch[k] = 0
                        for q in range(6):
                            whist[k, q] = 0.0
                    if d + near <= 0.0:
                        continue
                else:
                    wtouch[k] = 1
                    nwall += 1
                li = ri - 0.5 * d
                aix = -nx * li
                aiy = -ny * li
                aiz = -nz * li
                g = w_group[w]
                pvx, pvy, pvz = wall_point_velocity(g, xi + aix, yi + aiy, zi + aiz, g_vel,
                                                    g_pivot, g_omega)
                cix = eix + aix
                ciy = eiy + aiy
                ciz = eiz + aiz
                vx = vix + wiy * ciz - wiz * ciy - pvx
                vy = viy + wiz * cix - wix * ciz - pvy
                vz = viz + wix * ciy - wiy * cix - pvz
                d_hi = d + 0.5 * dt * abs(vx * nx + vy * ny + vz * nz)
                if d_hi <= 0.0:
                    continue
                nhit += 1
                if d_hi > ovmax * ri:
                    ovmax = d_hi / ri
                mj = w_material[w]
                m_eff = b_mass[bi]
                fn, ftx, fty, ftz, sx, sy, sz, s_n = hertz_mindlin_law(
                    d, nx, ny, nz, vx, vy, vz, whist[k, 0], whist[k, 1], whist[k, 2],
                    ri, m_eff, e_star[mi, mj], g_star[mi, mj], damp[mi, mj], mu_s[mi, mj],
                    dt, clip,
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
                tix += aiy * fz - aiz * fy
                tiy += aiz * fx - aix * fz
                tiz += aix * fy - aiy * fx
                if roll != ROLL_NONE:
                    mr = mu_r[mi, mj]
                    if roll == ROLL_STANDARD:
                        arm_i = math.sqrt(cix * cix + ciy * ciy + ciz * ciz)
                        ric += standard_rolling_law(fn, mr, arm_i)
                    else:
                        ux, uy, uz, px, py, pz, um = _relative_rolling(
                            roll, fn, s_n, mr, ri, nx, ny, nz, wix - g_omega[g, 0],
                            wiy - g_omega[g, 1], wiz - g_omega[g, 2],
                            b_imin[bi] + m_eff * li * li, eta_r, dt, whist, k)
                        rix += px
                        riy += py
                        riz += pz
                        ric += um
                        tix += ux
                        tiy += uy
                        tiz += uz
            if nhit == 0:
                continue  # no contact of sphere i: nothing to add (most spheres in flight)
            # sphere i's sums to its body: torque about the centre of mass
            ex, ey, ez = eix, eiy, eiz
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
        stats[c, 0] = ovmax
        stats[c, 1] = ncontact
        stats[c, 2] = nwall


# --- integration ---------------------------------------------------------------------


@njit(inline="always", cache=True)
def _cos_sin(theta):
    """(cos theta, sin theta); Taylor series below 0.02 rad (exact to rounding there:
    the truncation error < theta^8/8! < 1e-18), libm above. DEM rotation steps are tiny."""
    if abs(theta) < 0.02:
        t2 = theta * theta
        c = 1.0 - t2 * (0.5 - t2 * (1.0 / 24.0 - t2 * (1.0 / 720.0)))
        sn = theta * (1.0 - t2 * (1.0 / 6.0 - t2 * (1.0 / 120.0 - t2 * (1.0 / 5040.0))))
        return c, sn
    return math.cos(theta), math.sin(theta)


@njit(inline="always", cache=True)
def _rotate_body_axis(axis, theta, q0, q1, q2, q3, p0, p1, p2):
    """Exact free rotation about principal axis ``axis`` by theta: q <- q (x) r, pi <- R^T pi.

    r = (cos theta/2, sin theta/2 e_axis); the product is written out per axis (a general
    product with zero components costs twice: x * 0.0 is not folded under IEEE rules),
    and cos theta, sin theta come from the half angle (double-angle formulas)."""
    ch, sh = _cos_sin(0.5 * theta)
    c = ch * ch - sh * sh
    s = 2.0 * sh * ch
    if axis == 0:
        q0, q1, q2, q3 = q0 * ch - q1 * sh, q0 * sh + q1 * ch, q2 * ch + q3 * sh, q3 * ch - q2 * sh
        p1, p2 = c * p1 + s * p2, -s * p1 + c * p2
    elif axis == 1:
        q0, q1, q2, q3 = q0 * ch - q2 * sh, q1 * ch - q3 * sh, q0 * sh + q2 * ch, q1 * sh + q3 * ch
        p2, p0 = c * p2 + s * p0, -s * p2 + c * p0
    else:
        q0, q1, q2, q3 = q0 * ch - q3 * sh, q1 * ch + q2 * sh, q2 * ch - q1 * sh, q0 * sh + q3 * ch
        p0, p1 = c * p0 + s * p1, -s * p0 + c * p1
    return q0, q1, q2, q3, p0, p1, p2


@njit(inline="always", cache=True)
def _free_rotation(h0, h1, h2, q0, q1, q2, q3, p0, p1, p2):
    """Free rigid rotation over one step by the DLM splitting x(h0) y(h1) z(h2) y(h1) x(h0),
    angles h_k p_k (h0 = h1 = dt/(2 I), h2 = dt/I per axis); returns (q, p)."""
    q0, q1, q2, q3, p0, p1, p2 = _rotate_body_axis(0, h0 * p0, q0, q1, q2, q3, p0, p1, p2)
    q0, q1, q2, q3, p0, p1, p2 = _rotate_body_axis(1, h1 * p1, q0, q1, q2, q3, p0, p1, p2)
    q0, q1, q2, q3, p0, p1, p2 = _rotate_body_axis(2, h2 * p2, q0, q1, q2, q3, p0, p1, p2)
    q0, q1, q2, q3, p0, p1, p2 = _rotate_body_axis(1, h1 * p1, q0, q1, q2, q3, p0, p1, p2)
    q0, q1, q2, q3, p0, p1, p2 = _rotate_body_axis(0, h0 * p0, q0, q1, q2, q3, p0, p1, p2)
    return q0, q1, q2, q3, p0, p1, p2


@njit(inline="always", cache=True)
def _sphere_kinematics(b, r, wx, wy, wz, b_pos, b_vel, b_first, b_count, s_local, s_ref,
                       s_pos, s_vel, s_arm, b_disp2, ahead2, with_vel):
    """Sphere centres, arms and velocities of body b from its rotation matrix r and world
    omega: x_s = X + R l_s, v_s = V + omega x (x_s - X);
    b_disp2 = (max |x_s - ref_s| + ahead)^2 [m^2], the displacement since the build and
    ``ahead = sqrt(ahead2)`` [m] (half a step of motion: the reach of the contact law's
    window).
    ``with_vel`` False skips v_s: the force kernel uses V + omega x arm of the bodies, and
    the sphere velocities are refreshed for the user between chunks."""
    px, py, pz = b_pos[b, 0], b_pos[b, 1], b_pos[b, 2]
    vx, vy, vz = b_vel[b, 0], b_vel[b, 1], b_vel[b, 2]
    dmax = 0.0
    for s in range(b_first[b], b_first[b] + b_count[b]):
        ax, ay, az = _mat_vec(r, s_local[s, 0], s_local[s, 1], s_local[s, 2])
        s_arm[s, 0] = ax
        s_arm[s, 1] = ay
        s_arm[s, 2] = az
        x = px + ax
        y = py + ay
        z = pz + az
        s_pos[s, 0] = x
        s_pos[s, 1] = y
        s_pos[s, 2] = z
        if with_vel:
            s_vel[s, 0] = vx + wy * az - wz * ay
            s_vel[s, 1] = vy + wz * ax - wx * az
            s_vel[s, 2] = vz + wx * ay - wy * ax
        dx = x - s_ref[s, 0]
        dy = y - s_ref[s, 1]
        dz = z - s_ref[s, 2]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 > dmax:
            dmax = d2
    b_disp2[b] = dmax + ahead2 + 2.0 * math.sqrt(dmax * ahead2)


@njit(inline="always", cache=True)
def _body_kinematics(b, b_pos, b_vel, b_quat, b_angmom, b_inertia, b_first, b_count, s_local,
                     s_ref, s_pos, s_vel, s_arm, b_omega, b_disp2, half_dt, reach):
    """omega = R I^-1 R^T L of body b, then :func:`_sphere_kinematics` (look-ahead
    ``half_dt`` [s] x the body's speed bound with bounding radius ``reach`` [m])."""
    r = _rotation_matrix(b_quat[b, 0], b_quat[b, 1], b_quat[b, 2], b_quat[b, 3])
    lx, ly, lz = _mat_t_vec(r, b_angmom[b, 0], b_angmom[b, 1], b_angmom[b, 2])
    wx, wy, wz = _mat_vec(r, lx / b_inertia[b, 0], ly / b_inertia[b, 1], lz / b_inertia[b, 2])
    b_omega[b, 0] = wx
    b_omega[b, 1] = wy
    b_omega[b, 2] = wz
    ahead2 = half_dt * half_dt * _speed2_bound(b_vel[b, 0], b_vel[b, 1], b_vel[b, 2], wx, wy,
                                               wz, reach)
    _sphere_kinematics(b, r, wx, wy, wz, b_pos, b_vel, b_first, b_count, s_local, s_ref,
                       s_pos, s_vel, s_arm, b_disp2, ahead2, True)


@njit(parallel=True, cache=True)
def kinematics_kernel(b_pos, b_vel, b_quat, b_angmom, b_inertia, b_first, b_count,
                      s_local, s_ref, s_pos, s_vel, s_arm, b_omega, b_disp2, half_dt, b_reach):
    """Sphere centres and velocities of all bodies (see :func:`_body_kinematics`)."""
    for b in prange(b_pos.shape[0]):
        _body_kinematics(b, b_pos, b_vel, b_quat, b_angmom, b_inertia, b_first, b_count,
                         s_local, s_ref, s_pos, s_vel, s_arm, b_omega, b_disp2, half_dt,
                         b_reach[b])


@njit(inline="always", cache=True)
def _speed2_bound(vx, vy, vz, wx, wy, wz, reach):
    """2 (|V|^2 + |omega|^2 reach^2) >= (|V| + |omega| reach)^2 [m^2/s^2]: no point of the
    body moves faster than its square root (no square root taken here)."""
    return 2.0 * (vx * vx + vy * vy + vz * vz + (wx * wx + wy * wy + wz * wz) * reach * reach)


@njit(cache=True)
def body_reach_kernel(b_first, b_count, s_local, s_radius, out):
    """out[b] = max over its spheres of |l_s| + r_s: the bounding radius of body b about
    its centre of mass [m]."""
    for b in range(b_first.shape[0]):
        m = 0.0
        for s in range(b_first[b], b_first[b] + b_count[b]):
            m = max(m, math.sqrt(s_local[s, 0] ** 2 + s_local[s, 1] ** 2 + s_local[s, 2] ** 2)
                    + s_radius[s])
        out[b] = m


@njit(cache=True)
def inverse_mass_kernel(b_mass, b_inertia, out):
    """out[b] = (1/m, 1/I_1, 1/I_2, 1/I_3): the integrator multiplies instead of dividing."""
    for b in range(b_mass.shape[0]):
        out[b, 0] = 1.0 / b_mass[b]
        out[b, 1] = 1.0 / b_inertia[b, 0]
        out[b, 2] = 1.0 / b_inertia[b, 1]
        out[b, 3] = 1.0 / b_inertia[b, 2]


@njit(parallel=True, cache=True)
def integrate_kernel(bchunk, acc, b_first, b_count, b_inv, b_reach, b_fixed, dt, gx, gy, gz,
                     lo, hi, s_local, s_ref, b_pos, b_vel, b_quat, b_angmom, b_omega, b_force,
                     b_torque, b_disp2, s_pos, s_vel, s_arm, vmax):
    """Gather the body sums of the chunks (zeroing them), advance the bodies one step,
    and compute the sphere kinematics of the next step; returns #bodies outside [lo, hi].
    ``vmax[cb]`` receives the largest speed bound of chunk cb's bodies [m/s]
    (:func:`_speed2_bound`; ``b_reach``: bounding radius about the centre of mass [m]).

    ``b_inv`` = (1/m, 1/I_1, 1/I_2, 1/I_3) per body (:func:`inverse_mass_kernel`).
    The constant-torque rolling resistances ("standard", "rvd") act as resistances,
    after the other torques acted (trial angular momentum p, trial omega w = I^-1 p):

    - slipping "rvd" pair torques T_r [N m]: the impulse dt T_r is scaled by lambda in
      [0, 1] so that it brings the component of omega along u = -T_r/|T_r| at most to
      zero, never beyond (the pair's third law holds except in the step where it stops);
    - the stick capacity M = sum mu_r F_n R [N m] (every "standard" contact, the
      sticking "rvd" ones), a Coulomb-like stick against the trial omega: if
      |p| <= dt M the rotation stops (p = 0), else the impulse -dt M w/|w| acts, scaled
      so that it brings w.u (u = w/|w|) at most to zero. It acts also when the pre-step
      omega is 0, so a body whose driving moment is below M stays at rest (no chatter
      or creep). ``b_torque`` reports the slipping pair torques T_r before the limit
      and the stick torque actually applied.
    """
    nchunk = acc.shape[0]
    nout = 0
    for cb in prange(bchunk.shape[0] - 1):
        vm = 0.0
        for b in range(bchunk[cb], bchunk[cb + 1]):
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
            for c in range(nchunk):
                fx += acc[c, b, ACC_F]
                fy += acc[c, b, ACC_F + 1]
                fz += acc[c, b, ACC_F + 2]
                tx += acc[c, b, ACC_T]
                ty += acc[c, b, ACC_T + 1]
                tz += acc[c, b, ACC_T + 2]
                rx += acc[c, b, ACC_ROLL]
                ry += acc[c, b, ACC_ROLL + 1]
                rz += acc[c, b, ACC_ROLL + 2]
                rm += acc[c, b, ACC_STICK]
                for k in range(N_ACC):
                    acc[c, b, k] = 0.0
            b_force[b, 0] = fx
            b_force[b, 1] = fy
            b_force[b, 2] = fz
            b_torque[b, 0] = tx + rx
            b_torque[b, 1] = ty + ry
            b_torque[b, 2] = tz + rz
            if b_fixed[b]:
                vm = max(vm, _speed2_bound(b_vel[b, 0], b_vel[b, 1], b_vel[b, 2], b_omega[b, 0],
                                           b_omega[b, 1], b_omega[b, 2], b_reach[b]))
                continue
            dtm = dt * b_inv[b, 0]
            vx = b_vel[b, 0] + dtm * fx + dt * gx
            vy = b_vel[b, 1] + dtm * fy + dt * gy
            vz = b_vel[b, 2] + dtm * fz + dt * gz
            b_vel[b, 0] = vx
            b_vel[b, 1] = vy
            b_vel[b, 2] = vz
            px = b_pos[b, 0] + dt * vx
            py = b_pos[b, 1] + dt * vy
            pz = b_pos[b, 2] + dt * vz
            b_pos[b, 0] = px
            b_pos[b, 1] = py
            b_pos[b, 2] = pz
            if not (lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1] and lo[2] <= pz <= hi[2]):
                nout += 1  # also catches NaN
            q0, q1, q2, q3 = b_quat[b, 0], b_quat[b, 1], b_quat[b, 2], b_quat[b, 3]
            r = _rotation_matrix(q0, q1, q2, q3)
            k0, k1, k2 = b_inv[b, 1], b_inv[b, 2], b_inv[b, 3]
            # body frame: angular momentum after the other torques
            p0, p1, p2 = _mat_t_vec(r, b_angmom[b, 0] + dt * tx, b_angmom[b, 1] + dt * ty,
                                    b_angmom[b, 2] + dt * tz)
            rn = math.sqrt(rx * rx + ry * ry + rz * rz)
            if rn > 0.0:
                # u: the direction the resistance opposes (-T_r / |T_r|)
                u0, u1, u2 = _mat_t_vec(r, -rx / rn, -ry / rn, -rz / rn)
                j0, j1, j2 = _mat_t_vec(r, dt * rx, dt * ry, dt * rz)
                a = u0 * p0 * k0 + u1 * p1 * k1 + u2 * p2 * k2
                bb = u0 * j0 * k0 + u1 * j1 * k1 + u2 * j2 * k2
                lam = 1.0
                if a <= 0.0:
                    lam = 0.0
                elif bb < 0.0 and a + bb < 0.0:
                    lam = -a / bb
                p0 += lam * j0
                p1 += lam * j1
                p2 += lam * j2
            if rm > 0.0:
                e0, e1, e2 = p0, p1, p2
                # stick capacity M against the trial omega w = I^-1 p (body frame)
                w0 = p0 * k0
                w1 = p1 * k1
                w2 = p2 * k2
                wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
                cap = dt * rm
                if p0 * p0 + p1 * p1 + p2 * p2 <= cap * cap:
                    # stick: |I w| / dt <= M, the rotation stops in this step
                    p0 = 0.0
                    p1 = 0.0
                    p2 = 0.0
                elif wn > 0.0:
                    # slip: the full -M w/|w|, limited so that w.u goes at most to zero
                    u0 = w0 / wn
                    u1 = w1 / wn
                    u2 = w2 / wn
                    bb = cap * (u0 * u0 * k0 + u1 * u1 * k1 + u2 * u2 * k2)
                    lam = 1.0
                    if bb > wn:
                        lam = wn / bb
                    p0 -= lam * cap * u0
                    p1 -= lam * cap * u1
                    p2 -= lam * cap * u2
                # the stick torque actually applied, for the diagnostics
                e0, e1, e2 = _mat_vec(r, (p0 - e0) / dt, (p1 - e1) / dt, (p2 - e2) / dt)
                b_torque[b, 0] += e0
                b_torque[b, 1] += e1
                b_torque[b, 2] += e2
            if k0 == k1 and k1 == k2:
                # spherical top: exact rotation about the constant omega
                wx, wy, wz = _mat_vec(r, p0 * k0, p1 * k0, p2 * k0)
                wn = math.sqrt(wx * wx + wy * wy + wz * wz)
                if wn > 0.0:
                    ch, sh = _cos_sin(0.5 * wn * dt)
                    sh /= wn
                    q0, q1, q2, q3 = _quat_mul(ch, wx * sh, wy * sh, wz * sh, q0, q1, q2, q3)
            else:
                h0 = 0.5 * dt * k0
                h1 = 0.5 * dt * k1
                h2 = dt * k2
                q0, q1, q2, q3, p0, p1, p2 = _free_rotation(h0, h1, h2, q0, q1, q2, q3, p0, p1, p2)
            qn = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
            q0 *= qn
            q1 *= qn
            q2 *= qn
            q3 *= qn
            b_quat[b, 0] = q0
            b_quat[b, 1] = q1
            b_quat[b, 2] = q2
            b_quat[b, 3] = q3
            # the new pose: L = R p, omega = R I^-1 p, then the spheres
            r = _rotation_matrix(q0, q1, q2, q3)
            lx, ly, lz = _mat_vec(r, p0, p1, p2)
            b_angmom[b, 0] = lx
            b_angmom[b, 1] = ly
            b_angmom[b, 2] = lz
            wx, wy, wz = _mat_vec(r, p0 * k0, p1 * k1, p2 * k2)
            b_omega[b, 0] = wx
            b_omega[b, 1] = wy
            b_omega[b, 2] = wz
            sp2 = _speed2_bound(vx, vy, vz, wx, wy, wz, b_reach[b])
            vm = max(vm, sp2)
            _sphere_kinematics(b, r, wx, wy, wz, b_pos, b_vel, b_first, b_count, s_local, s_ref,
                               s_pos, s_vel, s_arm, b_disp2, 0.25 * dt * dt * sp2, False)
        vmax[cb] = math.sqrt(vm)
    return nout


# --- the chunk runner ----------------------------------------------------------------


@njit(cache=True)
def rebuild_kernel(pf, pi, s_pos, s_radius, s_body, s_ref, w_kind, w_geom, w_group, g_origin,
                   g_quat, old_of_new, row, nbr, hist, touch, o_row, o_nbr, o_hist, o_touch,
                   wrow, wnbr, whist, wtouch, ow_row, ow_nbr, ow_hist, ow_touch, chunk,
                   bchunk, b_first, counts, wgap):
    """Rebuild both neighbour lists; returns (status, needed). Lists untouched on overflow."""
    ns = s_pos.shape[0]
    skin = pf[PF_SKIN]
    bucket_start, bucket_sphere, s_cell, s_key, mask = cell_sort_kernel(
        s_pos, 2.0 * pf[PF_RMAX] + skin)
    p4, sbody, skey = sorted_copies_kernel(bucket_sphere, s_pos, s_radius, s_body, s_key)
    # the row width the previous build needed, so that the search normally runs once
    cap = max(16, pi[PI_CAND_CAP])
    while True:
        cand = np.empty((ns, cap + 1), np.int32)
        pair_candidates_kernel(s_pos, s_radius, s_body, skin, bucket_start, bucket_sphere,
                               s_cell, s_key, mask, _HALF_STENCIL, p4, sbody, skey, cand,
                               counts)
        need = 0
        total = 0
        for i in range(ns):
            need = max(need, counts[i])
            total += counts[i]
        if need <= cap:
            break
        cap = need + 8
    pi[PI_CAND_CAP] = max(pi[PI_CAND_CAP], need + 4)
    if total > nbr.shape[0]:
        return STATUS_OVERFLOW, total
    wall_counts = np.empty(ns, np.int64)
    wcap = max(4, pi[PI_WALL_CAP])
    while True:
        wcand = np.empty((ns, wcap), np.int32)
        wgap_c = np.empty((ns, wcap))
        wall_candidates_kernel(s_pos, s_radius, skin, w_kind, w_geom, w_group, g_origin,
                               g_quat, wcand, wgap_c, wall_counts)
        need = 0
        wtotal = 0
        for i in range(ns):
            need = max(need, wall_counts[i])
            wtotal += wall_counts[i]
        if need <= wcap:
            break
        wcap = need + 4
    pi[PI_WALL_CAP] = max(pi[PI_WALL_CAP], need + 2)
    if wtotal > wnbr.shape[0]:
        return STATUS_WALL_OVERFLOW, wtotal
    n_old = pi[PI_NOLD]
    if pi[PI_FORCE_REBUILD] != 2:
        # 2 = Python already put the previous list in the o_* buffers (after a remap)
        n_old = ns
        nslot = row[ns]
        for i in range(ns + 1):
            o_row[i] = row[i]
            ow_row[i] = wrow[i]
        o_nbr[:nslot] = nbr[:nslot]
        o_hist[:nslot] = hist[:nslot]
        o_touch[:nslot] = touch[:nslot]
        nw_slot = wrow[ns]
        ow_nbr[:nw_slot] = wnbr[:nw_slot]
        ow_hist[:nw_slot] = whist[:nw_slot]
        ow_touch[:nw_slot] = wtouch[:nw_slot]
    _prefix(counts, row)
    pair_fill_kernel(cand, counts, row, o_row, o_nbr, o_hist, o_touch, n_old, old_of_new,
                     nbr, hist, touch)
    _prefix(wall_counts, wrow)
    wall_fill_kernel(wcand, wgap_c, wall_counts, wrow, ow_row, ow_nbr, ow_hist, ow_touch, n_old,
                     old_of_new, wnbr, whist, wtouch, wgap)
    for i in range(ns):
        old_of_new[i] = i
        s_ref[i, 0] = s_pos[i, 0]
        s_ref[i, 1] = s_pos[i, 1]
        s_ref[i, 2] = s_pos[i, 2]
    _balance_chunks(row, s_body, b_first, chunk.shape[0] - 1, chunk, bchunk)
    pi[PI_FORCE_REBUILD] = 0
    pi[PI_NOLD] = ns
    pi[PI_NREBUILD] += 1
    pf[PF_WALL_DISP] = 0.0
    return STATUS_OK, 0


@njit(cache=True)
def run_chunk_kernel(n_steps, t_stop, pf, pi, tables, bodies, spheres, walls, lists, work):
    """Advance up to ``n_steps`` steps (or until t >= t_stop); returns (steps, status, info).

    Tuples (see module docstring): tables = (e_star, g_star, damp, mu_s, mu_r);
    bodies = (pos, vel, quat, angmom, omega, mass, inertia, imin, first, count, fixed,
    force, torque, disp2); spheres = (body, material, local, radius, pos, vel, arm, ref,
    old_of_new); walls = (kind, geom, material, group, origin, quat, pivot, vel, omega,
    motion, angle, extent); lists = (row, nbr, hist, touch, o_row, o_nbr, o_hist,
    o_touch, wrow, wnbr, whist, wtouch, ow_row, ow_nbr, ow_hist, ow_touch, chunk, bchunk, wgap);
    work = (acc, stats, counts).
    """
    e_star, g_star, damp, mu_s, mu_r = tables
    (b_pos, b_vel, b_quat, b_angmom, b_omega, b_mass, b_inertia, b_imin, b_first, b_count,
     b_fixed, b_force, b_torque, b_disp2) = bodies
    s_body, s_material, s_local, s_radius, s_pos, s_vel, s_arm, s_ref, old_of_new = spheres
    (w_kind, w_geom, w_material, w_group, g_origin, g_quat, g_pivot, g_vel, g_omega,
     g_motion, g_angle, g_extent) = walls
    (row, nbr, hist, touch, o_row, o_nbr, o_hist, o_touch, wrow, wnbr, whist, wtouch,
     ow_row, ow_nbr, ow_hist, ow_touch, chunk, bchunk, wgap) = lists
    acc, stats, counts = work
    dt = pf[PF_DT]
    skin = pf[PF_SKIN]
    gx, gy, gz = pf[PF_GX], pf[PF_GY], pf[PF_GZ]
    eta_r = pf[PF_ETA_R]
    lo = pf[PF_LO:PF_LO + 3]
    hi = pf[PF_HI:PF_HI + 3]
    roll = pi[PI_ROLL]
    clip = pi[PI_CLIP] != 0
    ng = g_origin.shape[0]
    nb = b_pos.shape[0]
    b_reach = np.empty(nb)
    body_reach_kernel(b_first, b_count, s_local, s_radius, b_reach)
    kinematics_kernel(b_pos, b_vel, b_quat, b_angmom, b_inertia, b_first, b_count,
                      s_local, s_ref, s_pos, s_vel, s_arm, b_omega, b_disp2, 0.5 * dt, b_reach)
    b_inv = np.empty((nb, 4))
    inverse_mass_kernel(b_mass, b_inertia, b_inv)
    vmax = np.zeros(bchunk.shape[0] - 1)
    v_top = 0.0
    for b in range(nb):
        v_top = max(v_top, _speed2_bound(b_vel[b, 0], b_vel[b, 1], b_vel[b, 2], b_omega[b, 0],
                                         b_omega[b, 1], b_omega[b, 2], b_reach[b]))
    v_top = math.sqrt(v_top)
    w_top = 0.0  # the walls' speed bound [m/s]
    for g in range(ng):
        v2 = g_vel[g, 0] ** 2 + g_vel[g, 1] ** 2 + g_vel[g, 2] ** 2
        w2 = g_omega[g, 0] ** 2 + g_omega[g, 1] ** 2 + g_omega[g, 2] ** 2
        w_top = max(w_top, math.sqrt(v2) + math.sqrt(w2) * g_extent[g])
    for step in range(n_steps):
        if pf[PF_T] >= t_stop - 0.5 * dt:
            return step, STATUS_STOP_TIME, 0
        # the two largest body displacements since the build, each half a step ahead
        # (the contact law's window reaches gaps below dt |v_n| / 2): a pair of spheres
        # of different bodies a, b missing from the list needs D_a + D_b >= skin, a
        # sphere-wall pair D_a + the walls' displacement (also half a step ahead) >= skin
        d1 = 0.0
        d2 = 0.0
        for b in range(nb):
            v = b_disp2[b]
            if v > d2:
                if v > d1:
                    d2 = d1
                    d1 = v
                else:
                    d2 = v
        d1 = math.sqrt(d1)
        d2 = math.sqrt(d2)
        w_ahead = 0.5 * dt * w_top
        bound = d1 + max(d2, pf[PF_WALL_DISP] + w_ahead)
        # the largest gap at which a contact can start within half a step
        near = dt * (v_top + w_top)
        rebuild = pi[PI_FORCE_REBUILD] != 0 or bound > skin
        since = pi[PI_NSTEP] - pi[PI_BUILD_STEP]
        adaptive = pf[PF_SKIN_MAX] > pf[PF_SKIN_MIN]
        old_skin = skin
        if adaptive and pi[PI_FORCE_REBUILD] == 0 and since > 0:
            # the skin that balances builds against list length at the present rate of
            # motion (cost ~ a s + R rate / s is least at s = sqrt(R/a rate))
            want = min(max(math.sqrt(pf[PF_SKIN_K] * bound / since), pf[PF_SKIN_MIN]),
                       pf[PF_SKIN_MAX])
            if not rebuild and since >= SKIN_SHRINK_AFTER and want < 0.5 * skin:
                rebuild = True  # a resting heap: a thinner skin pays for one build
            if rebuild:
                pf[PF_SKIN] = want
                skin = want
        if rebuild:
            # the lists must reach every gap at which a contact can start within the step
            skin = max(skin if adaptive else pf[PF_SKIN_MIN], 2.0 * near)
            pf[PF_SKIN] = skin
            status, need = rebuild_kernel(
                pf, pi, s_pos, s_radius, s_body, s_ref, w_kind, w_geom, w_group, g_origin,
                g_quat, old_of_new, row, nbr, hist, touch, o_row, o_nbr, o_hist, o_touch,
                wrow, wnbr, whist, wtouch, ow_row, ow_nbr, ow_hist, ow_touch, chunk, bchunk,
                b_first, counts, wgap)
            if status != STATUS_OK:
                pf[PF_SKIN] = old_skin  # the lists are untouched: they hold the old skin
                return step, status, need
            pi[PI_BUILD_STEP] = pi[PI_NSTEP]
            wall_disp = -1.0
        else:
            wall_disp = pf[PF_WALL_DISP] + w_ahead
        force_kernel(chunk, row, nbr, hist, touch, wrow, wnbr, whist, wtouch, wgap, wall_disp,
                     near, b_disp2, s_pos, b_vel, s_arm, s_radius, s_material, s_body, b_mass,
                     b_omega, b_imin, w_kind, w_geom, w_material, w_group, g_origin, g_quat, g_vel,
                     g_pivot, g_omega,
                     e_star, g_star, damp, mu_s, mu_r, dt, roll, clip, eta_r,
                     acc, stats)
        ov = 0.0
        for c in range(stats.shape[0]):
            ov = max(ov, stats[c, 0])
        if ov > pf[PF_MAX_OVERLAP]:
            # the buffers hold this step's forces: zero them for the next call
            acc[:] = 0.0
            return step, STATUS_OVERLAP, 0
        nout = integrate_kernel(bchunk, acc, b_first, b_count, b_inv, b_reach, b_fixed, dt,
                                gx, gy, gz, lo, hi, s_local, s_ref,
                                b_pos, b_vel, b_quat, b_angmom, b_omega, b_force, b_torque,
                                b_disp2, s_pos, s_vel, s_arm, vmax)
        v_top = 0.0
        for cb in range(vmax.shape[0]):
            v_top = max(v_top, vmax[cb])
        if ng > 0:
            advance_wall_poses(pf[PF_T], dt, g_motion, g_origin, g_quat, g_pivot, g_vel,
                               g_omega, g_angle)
            w_top = 0.0
            for g in range(ng):
                v2 = g_vel[g, 0] ** 2 + g_vel[g, 1] ** 2 + g_vel[g, 2] ** 2
                w2 = g_omega[g, 0] ** 2 + g_omega[g, 1] ** 2 + g_omega[g, 2] ** 2
                w_top = max(w_top, math.sqrt(v2) + math.sqrt(w2) * g_extent[g])
            pf[PF_WALL_DISP] += w_top * dt
        pf[PF_T] += dt
        pi[PI_NSTEP] += 1
        if nout > 0:
            for b in range(nb):
                px, py, pz = b_pos[b, 0], b_pos[b, 1], b_pos[b, 2]
                if not (lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1] and lo[2] <= pz <= hi[2]):
                    return step + 1, STATUS_LEFT, b
    return n_steps, STATUS_OK, 0
