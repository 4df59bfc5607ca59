"""Compiled wall helpers (private): prescribed motion, contact point velocity, distance.

The user-level walls and their flat arrays (``WallArrays``) are in
:mod:`demcal.dem.walls`; the closest-point laws per primitive in
:mod:`demcal.dem._geometry`. Arrays per group g (ng): ``group_motion`` (ng, 10) =
[vx, vy, vz, wx, wy, wz, start, stop, max_angle, 0], ``group_origin`` (ng, 3) [m],
``group_quat`` (ng, 4) local -> world, ``group_pivot`` (ng, 3) [m], ``group_vel``
(ng, 3) [m/s], ``group_omega`` (ng, 3) [rad/s], ``group_angle`` (ng,) [rad].
"""

import math

from numba import njit

from demcal.dem import _geometry as geo
from demcal.dem._rotation import quat_mul, quat_rotate


@njit(cache=True)
def advance_wall_poses(
    t, dt, group_motion, group_origin, group_quat, group_pivot, group_vel, group_omega, group_angle
):
    """Integrate the prescribed motion of every group from t to t + dt (in place).

    Sets ``group_vel``/``group_omega`` to the velocities in effect during [t, t + dt)
    (zero outside [start, stop) and, for the rotation, once ``max_angle`` is reached;
    the last rotation step is shortened to land on ``max_angle`` exactly, and
    ``group_omega`` is scaled to match). A point x of the wall moves to
    ``pivot' + R(omega dt) (x - pivot)`` with ``pivot' = pivot + v dt``; the rotation is
    exact for a constant omega. Call once per time step.
    """
    ng = group_origin.shape[0]
    for g in range(ng):
        m = group_motion[g]
        active = m[6] <= t < m[7]
        if not active:
            for k in range(3):
                group_vel[g, k] = 0.0
                group_omega[g, k] = 0.0
            continue
        vx, vy, vz = m[0], m[1], m[2]
        wx, wy, wz = m[3], m[4], m[5]
        wn = math.sqrt(wx * wx + wy * wy + wz * wz)
        ang = wn * dt
        if wn > 0.0:
            left = m[8] - group_angle[g]
            if left <= 0.0:
                ang = 0.0
            elif ang > left:
                ang = left
            scale = ang / (wn * dt)
            wx *= scale
            wy *= scale
            wz *= scale
        group_vel[g, 0] = vx
        group_vel[g, 1] = vy
        group_vel[g, 2] = vz
        group_omega[g, 0] = wx
        group_omega[g, 1] = wy
        group_omega[g, 2] = wz
        px, py, pz = group_pivot[g, 0], group_pivot[g, 1], group_pivot[g, 2]
        ox = group_origin[g, 0] - px
        oy = group_origin[g, 1] - py
        oz = group_origin[g, 2] - pz
        if ang > 0.0:
            # unit rotation quaternion dq about omega/|omega| by ang
            s = math.sin(0.5 * ang) / wn
            dq = (math.cos(0.5 * ang), m[3] * s, m[4] * s, m[5] * s)
            ox, oy, oz = quat_rotate(dq, ox, oy, oz)
            q = group_quat[g]
            nw_, nx_, ny_, nz_ = quat_mul(dq[0], dq[1], dq[2], dq[3], q[0], q[1], q[2], q[3])
            nrm = math.sqrt(nw_ * nw_ + nx_ * nx_ + ny_ * ny_ + nz_ * nz_)
            group_quat[g, 0] = nw_ / nrm
            group_quat[g, 1] = nx_ / nrm
            group_quat[g, 2] = ny_ / nrm
            group_quat[g, 3] = nz_ / nrm
            group_angle[g] += ang
        px += vx * dt
        py += vy * dt
        pz += vz * dt
        group_pivot[g, 0] = px
        group_pivot[g, 1] = py
        group_pivot[g, 2] = pz
        group_origin[g, 0] = px + ox
        group_origin[g, 1] = py + oy
        group_origin[g, 2] = pz + oz


@njit(inline="always", cache=True)
def wall_point_velocity(g, x, y, z, group_vel, group_pivot, group_omega):
    """Velocity [m/s] of the world point (x, y, z) moving with group g: v + w x (x - pivot)."""
    rx = x - group_pivot[g, 0]
    ry = y - group_pivot[g, 1]
    rz = z - group_pivot[g, 2]
    wx = group_omega[g, 0]
    wy = group_omega[g, 1]
    wz = group_omega[g, 2]
    return (
        group_vel[g, 0] + wy * rz - wz * ry,
        group_vel[g, 1] + wz * rx - wx * rz,
        group_vel[g, 2] + wx * ry - wy * rx,
    )


@njit(inline="always", cache=True)
def wall_distance(w, walls, x, y, z):
    """Closest point, normal (world) and centre distance of sphere centre x to primitive w
    of ``walls`` (a ``_arrays.Walls``): (cx, cy, cz, nx, ny, nz, dist, feature)."""
    g = walls.wall_group[w]
    o = walls.group_origin[g]
    q = walls.group_quat[g]
    lx, ly, lz = geo.to_local(o, q, x, y, z)
    cx, cy, cz, nx, ny, nz, dist, feat = geo.closest_point_of_kind(
        walls.wall_kind[w], walls.wall_geom[w], lx, ly, lz)
    cx, cy, cz = geo.to_world(o, q, cx, cy, cz)
    nx, ny, nz = geo.rotate_to_world(q, nx, ny, nz)
    return cx, cy, cz, nx, ny, nz, dist, feat


@njit(inline="always", cache=True)
def group_speed_bound(walls, g):
    """Largest speed [m/s] of a point of group g near the spheres: |v| + |omega| x
    ``group_extent[g]`` (the distance bound from the pivot)."""
    v2 = walls.group_vel[g, 0] ** 2 + walls.group_vel[g, 1] ** 2 + walls.group_vel[g, 2] ** 2
    w2 = walls.group_omega[g, 0] ** 2 + walls.group_omega[g, 1] ** 2 + walls.group_omega[g, 2] ** 2
    return math.sqrt(v2) + math.sqrt(w2) * walls.group_extent[g]


@njit(cache=True, _nrt=False)
def walls_speed_bound(walls):
    """Largest speed [m/s] of any wall point near the spheres: the largest
    :func:`group_speed_bound` over the groups."""
    w_top = 0.0
    for g in range(walls.group_origin.shape[0]):
        w_top = max(w_top, group_speed_bound(walls, g))
    return w_top
