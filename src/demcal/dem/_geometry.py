"""Closest points between a sphere centre and the wall primitives, in a wall-local frame.

Every function here is a pure ``@njit(inline="always")`` law of geometry: scalars in,
a tuple out, no allocation. The contact kernels transform the sphere centre into the
wall's local frame (:func:`to_local`), call ``closest_point_<kind>``, and transform the
contact point and normal back (:func:`to_world`, :func:`rotate_to_world`).

Return value of every ``closest_point_<kind>(geom_row, px, py, pz)``::

    (cx, cy, cz, nx, ny, nz, dist, feature)

``c`` is the closest point on the wall surface [m], ``n`` the unit normal pointing from
the wall toward the sphere centre, ``dist`` the centre-to-surface distance [m] (the
overlap of a sphere of radius R is ``R - dist``), ``feature`` an int: 0 face, 1 edge or
rim, 2 vertex. For a one-sided surface ``dist`` is *signed*: a centre that has passed
through the surface gets a negative ``dist`` and the normal still points to the
allowed side, so the contact pushes the sphere back instead of through.

``side`` flags (in the geometry rows below): ``0`` both sides (thin shell; ``dist`` is
unsigned), ``+1`` only the front/outer side, ``-1`` only the back/inner side.

Layouts of ``geom_row`` (float64, shape (12,); unused slots are 0):

=====  ===========  ==========================================================
kind   name         geom_row
=====  ===========  ==========================================================
0      plane        unused. Surface local z = 0, normal +z, one-sided: dist = pz.
1      rect plate   [hx, hy, side]: the rectangle |x| <= hx, |y| <= hy at z = 0;
                    front = +z.
2      disc         [radius, side]: the disc x^2 + y^2 <= radius^2 at z = 0; front +z.
3      cylinder     [radius, half_length, side]: the open tube x^2 + y^2 = radius^2,
                    |z| <= half_length; outer = away from the axis.
4      cone         [radius_bottom, radius_top, half_length, side]: the open frustum
                    whose radius goes linearly from radius_bottom at z = -half_length
                    to radius_top at z = +half_length; outer = away from the axis
                    (a funnel's grains touch its inner side, -1, or use 0).
5      triangle     [ax, ay, az, bx, by, bz, cx, cy, cz, side]: vertices in the
                    group's local frame; front = direction of (b - a) x (c - a).
=====  ===========  ==========================================================

Poses are ``origin (3,)`` [m] and a unit quaternion ``quat (4,)`` = (w, x, y, z) that
rotates local vectors into the world frame: ``x_world = origin + R(quat) x_local``.

The triangle test follows the Voronoi-region classification described in C. Ericson,
*Real-Time Collision Detection* (2005), section 5.1.5 (written here from the method).
"""

import math

from numba import njit

from demcal.dem._rotation import quat_rotate, quat_rotate_inv

KIND_PLANE = 0
KIND_RECT = 1
KIND_DISC = 2
KIND_CYLINDER = 3
KIND_CONE = 4
KIND_TRIANGLE = 5
KIND_NAMES = ("plane", "rect", "disc", "cylinder", "cone", "triangle")

FEATURE_FACE = 0
FEATURE_EDGE = 1
FEATURE_VERTEX = 2

_TINY = 1e-300


# --- poses ---------------------------------------------------------------------------


@njit(inline="always", cache=True)
def to_local(origin, quat, px, py, pz):
    """World point -> wall-local point: R(quat)^T (p - origin)."""
    return quat_rotate_inv(quat, px - origin[0], py - origin[1], pz - origin[2])


@njit(inline="always", cache=True)
def to_world(origin, quat, px, py, pz):
    """Wall-local point -> world point: origin + R(quat) p."""
    wx, wy, wz = quat_rotate(quat, px, py, pz)
    return wx + origin[0], wy + origin[1], wz + origin[2]


@njit(inline="always", cache=True)
def rotate_to_world(quat, vx, vy, vz):
    """Wall-local direction -> world direction (normals, tangents)."""
    return quat_rotate(quat, vx, vy, vz)


# --- helpers -------------------------------------------------------------------------


@njit(inline="always", cache=True)
def _unsigned(px, py, pz, cx, cy, cz, fnx, fny, fnz, feature):
    """Closest point c is known: distance |p - c|, normal (p - c)/|p - c|.

    When p lies on the surface the normal is undefined; the face normal ``fn`` is used.
    """
    dx = px - cx
    dy = py - cy
    dz = pz - cz
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d > 1e-14:
        inv = 1.0 / d
        return cx, cy, cz, dx * inv, dy * inv, dz * inv, d, feature
    return cx, cy, cz, fnx, fny, fnz, d, feature


@njit(inline="always", cache=True)
def _planar_face(px, py, pz, cx, cy, cz, fnx, fny, fnz, side, feature):
    """Closest point on a flat face (with unit normal fn) inside its boundary.

    side 0: unsigned, normal flips to the sphere's side. side +1/-1: signed distance
    measured along side*fn, which is then always the normal.
    """
    s = (px - cx) * fnx + (py - cy) * fny + (pz - cz) * fnz
    if side == 0.0:
        if s >= 0.0:
            return cx, cy, cz, fnx, fny, fnz, s, feature
        return cx, cy, cz, -fnx, -fny, -fnz, -s, feature
    if side > 0.0:
        return cx, cy, cz, fnx, fny, fnz, s, feature
    return cx, cy, cz, -fnx, -fny, -fnz, -s, feature


@njit(inline="always", cache=True)
def _fallback_up(pz, side):
    """z of the normal used when the centre lies exactly on a plate's rim."""
    if side > 0.0:
        return 1.0
    if side < 0.0:
        return -1.0
    return 1.0 if pz >= 0.0 else -1.0


# --- primitives ----------------------------------------------------------------------


@njit(inline="always", cache=True)
def closest_point_plane(geom_row, px, py, pz):
    """Infinite one-sided plane z = 0 with normal +z: dist = pz (signed)."""
    return px, py, 0.0, 0.0, 0.0, 1.0, pz, 0


@njit(inline="always", cache=True)
def closest_point_rect(geom_row, px, py, pz):
    """Rectangle |x| <= hx, |y| <= hy at z = 0 (geom_row = [hx, hy, side])."""
    hx = geom_row[0]
    hy = geom_row[1]
    side = geom_row[2]
    cx = min(max(px, -hx), hx)
    cy = min(max(py, -hy), hy)
    nclamp = 0
    if cx != px:
        nclamp += 1
    if cy != py:
        nclamp += 1
    if nclamp == 0:
        return _planar_face(px, py, pz, cx, cy, 0.0, 0.0, 0.0, 1.0, side, 0)
    return _unsigned(px, py, pz, cx, cy, 0.0, 0.0, 0.0, _fallback_up(pz, side), nclamp)


@njit(inline="always", cache=True)
def closest_point_disc(geom_row, px, py, pz):
    """Disc x^2 + y^2 <= R^2 at z = 0 (geom_row = [R, side])."""
    radius = geom_row[0]
    side = geom_row[1]
    rho = math.sqrt(px * px + py * py)
    if rho <= radius:
        return _planar_face(px, py, pz, px, py, 0.0, 0.0, 0.0, 1.0, side, 0)
    f = radius / rho
    return _unsigned(px, py, pz, px * f, py * f, 0.0, 0.0, 0.0, _fallback_up(pz, side), 1)


@njit(inline="always", cache=True)
def _surface_of_revolution(r0, r1, h, side, px, py, pz):
    """Closest point on the open frustum from (r0, z=-h) to (r1, z=+h).

    The closest point of a surface of revolution lies in the meridional half-plane
    through p, so the problem is the 2-D point-segment distance in (rho, z).
    """
    rho = math.sqrt(px * px + py * py)
    if rho > 1e-14:
        ex = px / rho
        ey = py / rho
    else:
        ex = 1.0
        ey = 0.0
    # segment A=(r0,-h) -> B=(r1,h) in the (rho, z) half-plane
    tr = r1 - r0
    tz = 2.0 * h
    seg2 = tr * tr + tz * tz
    t = ((rho - r0) * tr + (pz + h) * tz) / seg2
    seg = math.sqrt(seg2)
    # outward unit normal in (rho, z): rotate the tangent by -90 degrees
    n_r = tz / seg
    n_z = -tr / seg
    if 0.0 <= t <= 1.0:
        c_r = r0 + t * tr
        c_z = -h + t * tz
        cx = c_r * ex
        cy = c_r * ey
        fnx = n_r * ex
        fny = n_r * ey
        return _planar_face(px, py, pz, cx, cy, c_z, fnx, fny, n_z, side, 0)
    if t < 0.0:
        c_r = r0
        c_z = -h
    else:
        c_r = r1
        c_z = h
    sgn = -1.0 if side < 0.0 else 1.0
    return _unsigned(
        px, py, pz, c_r * ex, c_r * ey, c_z, sgn * n_r * ex, sgn * n_r * ey, sgn * n_z, 1
    )


@njit(inline="always", cache=True)
def closest_point_cylinder(geom_row, px, py, pz):
    """Open tube of radius R, |z| <= half_length (geom_row = [R, half_length, side])."""
    r = geom_row[0]
    return _surface_of_revolution(r, r, geom_row[1], geom_row[2], px, py, pz)


@njit(inline="always", cache=True)
def closest_point_cone(geom_row, px, py, pz):
    """Open cone frustum (geom_row = [radius_bottom, radius_top, half_length, side])."""
    return _surface_of_revolution(geom_row[0], geom_row[1], geom_row[2], geom_row[3], px, py, pz)


@njit(inline="always", cache=True)
def closest_point_triangle(geom_row, px, py, pz):
    """Triangle (a, b, c) = geom_row[0:9], side = geom_row[9].

    Region tests on barycentric coordinates: vertex regions (feature 2), edge regions
    (feature 1), else the face (feature 0).
    """
    ax = geom_row[0]
    ay = geom_row[1]
    az = geom_row[2]
    bx = geom_row[3]
    by = geom_row[4]
    bz = geom_row[5]
    cx = geom_row[6]
    cy = geom_row[7]
    cz = geom_row[8]
    side = geom_row[9]
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    # unit face normal (front)
    fnx = aby * acz - abz * acy
    fny = abz * acx - abx * acz
    fnz = abx * acy - aby * acx
    fl = math.sqrt(fnx * fnx + fny * fny + fnz * fnz) + _TINY
    fnx /= fl
    fny /= fl
    fnz /= fl
    # side of p relative to the face decides the fallback normal at edges/vertices
    s_face = (px - ax) * fnx + (py - ay) * fny + (pz - az) * fnz
    sg = 1.0 if s_face >= 0.0 else -1.0
    if side > 0.0:
        sg = 1.0
    elif side < 0.0:
        sg = -1.0

    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return _unsigned(px, py, pz, ax, ay, az, sg * fnx, sg * fny, sg * fnz, 2)

    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return _unsigned(px, py, pz, bx, by, bz, sg * fnx, sg * fny, sg * fnz, 2)

    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return _unsigned(
            px, py, pz, ax + v * abx, ay + v * aby, az + v * abz, sg * fnx, sg * fny, sg * fnz, 1
        )

    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return _unsigned(px, py, pz, cx, cy, cz, sg * fnx, sg * fny, sg * fnz, 2)

    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return _unsigned(
            px, py, pz, ax + w * acx, ay + w * acy, az + w * acz, sg * fnx, sg * fny, sg * fnz, 1
        )

    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return _unsigned(
            px,
            py,
            pz,
            bx + w * (cx - bx),
            by + w * (cy - by),
            bz + w * (cz - bz),
            sg * fnx,
            sg * fny,
            sg * fnz,
            1,
        )

    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    qx = ax + abx * v + acx * w
    qy = ay + aby * v + acy * w
    qz = az + abz * v + acz * w
    return _planar_face(px, py, pz, qx, qy, qz, fnx, fny, fnz, side, 0)


@njit(inline="always", cache=True)
def closest_point_of_kind(kind, geom_row, px, py, pz):
    """Dispatch on the wall kind (0 plane, 1 rect, 2 disc, 3 cylinder, 4 cone, 5 triangle),
    inlined into the caller: the contact loops call this (a call to a non-inline function
    passes the geometry row as an array view, reference counted, and costs about twice
    the geometry itself). An unknown kind returns ``dist = inf`` (no contact).
    """
    if kind == KIND_PLANE:
        cx, cy, cz, nx, ny, nz, dist, feat = closest_point_plane(geom_row, px, py, pz)
    elif kind == KIND_RECT:
        cx, cy, cz, nx, ny, nz, dist, feat = closest_point_rect(geom_row, px, py, pz)
    elif kind == KIND_DISC:
        cx, cy, cz, nx, ny, nz, dist, feat = closest_point_disc(geom_row, px, py, pz)
    elif kind == KIND_CYLINDER:
        cx, cy, cz, nx, ny, nz, dist, feat = closest_point_cylinder(geom_row, px, py, pz)
    elif kind == KIND_CONE:
        cx, cy, cz, nx, ny, nz, dist, feat = closest_point_cone(geom_row, px, py, pz)
    elif kind == KIND_TRIANGLE:
        cx, cy, cz, nx, ny, nz, dist, feat = closest_point_triangle(geom_row, px, py, pz)
    else:
        cx, cy, cz, nx, ny, nz, dist, feat = px, py, pz, 0.0, 0.0, 1.0, math.inf, 0
    return cx, cy, cz, nx, ny, nz, dist, feat


@njit(cache=True)
def closest_point(kind, geom_row, px, py, pz):
    """:func:`closest_point_of_kind` as a callable kernel (Python, the factory, tests)."""
    return closest_point_of_kind(kind, geom_row, px, py, pz)
