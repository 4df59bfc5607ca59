"""Walls: user-level geometry, its prescribed motion, and its compiled flat arrays.

A wall is a primitive in its own local frame (see :mod:`demcal.dem._geometry` for the
local shapes and the ``geom_row`` layouts) placed by a pose ``origin (3,)`` [m] and a
unit quaternion ``quat (4,)`` = (w, x, y, z). Each user-level wall is one *group*: one
pose and one motion. A :class:`Mesh` is one group of many triangles.

>>> from demcal.dem import walls
>>> floor = walls.Plane(point=(0, 0, 0), normal=(0, 0, 1))
>>> funnel = walls.Cone(centre=(0, 0, 0.1), axis=(0, 0, 1), radius_bottom=0.01,
...                     radius_top=0.04, length=0.1)
>>> tilted = walls.RectPlate((0, 0, 0), (0, 0, 1), (1, 0, 0), (0.1, 0.05),
...                          motion=walls.Motion.tilt(axis=(0, 1, 0), rate=0.05,
...                                                   max_angle=0.7))
>>> wa = walls.compile_walls([floor, funnel, tilted], [1, 1, 1])
>>> wa.wall_kind.tolist()
[0, 4, 1]

Motion is prescribed, not computed from forces: a constant linear velocity ``v`` [m/s]
and an angular velocity ``omega`` [rad/s] about an axis through a pivot point (which
moves with ``v``), active for ``start <= t < stop``, the rotation ending once the
accumulated angle reaches ``max_angle`` [rad]. The velocity of a wall point x is
``v + omega x (x - pivot)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from demcal.dem import _geometry as geo
from demcal.dem._walls import advance_wall_poses, wall_point_velocity
from demcal.dem.rotation import quat_from_matrix, quat_to_matrix
from demcal.errors import InputError, check_range

__all__ = [
    "Motion",
    "Wall",
    "Plane",
    "RectPlate",
    "Disc",
    "Cylinder",
    "Cone",
    "Mesh",
    "WallArrays",
    "compile_walls",
    "advance_wall_poses",
    "wall_point_velocity",
    "wall_aabb",
    "SIDES",
]

#: accepted ``side`` names -> geometry flag (see :mod:`demcal.dem._geometry`)
SIDES = {"both": 0.0, "front": 1.0, "outside": 1.0, "back": -1.0, "inside": -1.0}

MOTION_COLUMNS = 10  # vx vy vz wx wy wz start stop max_angle spare


# --- small vector helpers (numpy, Python side) ----------------------------------------


def _vec3(field_name, value):
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(field_name, f"expected 3 numbers, got {value!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(field_name, f"expected 3 finite numbers, got {value!r}")
    return a


def _unit(field_name, value):
    a = _vec3(field_name, value)
    n = float(np.linalg.norm(a))
    if n < 1e-12:
        raise InputError(field_name, "must be a non-zero vector (length > 0)")
    return a / n


def _side(field_name, value):
    if isinstance(value, str):
        if value not in SIDES:
            raise InputError(field_name, f"expected one of {sorted(SIDES)}, got {value!r}")
        return SIDES[value]
    v = float(value)
    if v not in (-1.0, 0.0, 1.0):
        raise InputError(field_name, f"expected -1, 0 or +1, got {value!r}")
    return v


def _frame_from_z(z, x_hint=None):
    """Right-handed frame (columns x, y, z) with the given unit z; x from x_hint if given."""
    if x_hint is None:
        a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    else:
        a = x_hint
    x = a - np.dot(a, z) * z
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise InputError("u_axis", "must not be parallel to the normal")
    x /= nx
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


# --- motion --------------------------------------------------------------------------


@dataclass(frozen=True)
class Motion:
    """Prescribed rigid motion of one wall.

    Parameters
    ----------
    velocity : (3,) [m/s]
        Constant linear velocity of the wall (and of its pivot).
    omega : (3,) [rad/s]
        Constant angular velocity about an axis through ``pivot``.
    pivot : (3,) [m] or None
        World point on the rotation axis at t = 0; None = the wall's own origin
        (plane point, plate/disc/cylinder/cone centre, mesh vertex centroid).
    start, stop : float [s]
        The motion acts for ``start <= t < stop``.
    max_angle : float [rad]
        The rotation stops once the accumulated angle reaches this (translation
        goes on until ``stop``).
    """

    velocity: tuple = (0.0, 0.0, 0.0)
    omega: tuple = (0.0, 0.0, 0.0)
    pivot: tuple | None = None
    start: float = 0.0
    stop: float = math.inf
    max_angle: float = math.inf

    def __post_init__(self):
        object.__setattr__(self, "velocity", tuple(_vec3("motion.velocity", self.velocity)))
        object.__setattr__(self, "omega", tuple(_vec3("motion.omega", self.omega)))
        if self.pivot is not None:
            object.__setattr__(self, "pivot", tuple(_vec3("motion.pivot", self.pivot)))
        check_range("motion.start", self.start, 0.0)
        if not float(self.stop) > float(self.start):
            raise InputError("motion.stop", f"must be > start ({self.start:g}), got {self.stop}")
        check_range("motion.max_angle", self.max_angle, 0.0, lo_open=True)

    @classmethod
    def translation(cls, velocity, start=0.0, stop=math.inf):
        """Constant linear velocity [m/s] between ``start`` and ``stop`` [s]."""
        return cls(velocity=velocity, start=start, stop=stop)

    @classmethod
    def rotation(cls, axis, rate, pivot=None, start=0.0, stop=math.inf):
        """Rotation at ``rate`` [rad/s] about ``axis`` through ``pivot``."""
        a = _unit("motion.axis", axis)
        return cls(omega=tuple(a * float(rate)), pivot=pivot, start=start, stop=stop)

    @classmethod
    def tilt(cls, axis, rate, max_angle, pivot=None, start=0.0):
        """Tilt ramp of the slip test: rotate at ``rate`` [rad/s] up to ``max_angle`` [rad].

        The plate then stays at ``max_angle``; the time to reach it is max_angle/rate.
        """
        check_range("motion.rate", rate, 0.0, lo_open=True)
        a = _unit("motion.axis", axis)
        return cls(omega=tuple(a * float(rate)), pivot=pivot, start=start, max_angle=max_angle)

    def row(self):
        """The (10,) float64 row of ``group_motion``."""
        return np.array(
            [*self.velocity, *self.omega, self.start, self.stop, self.max_angle, 0.0],
            dtype=np.float64,
        )


# --- user-level walls ----------------------------------------------------------------


class Wall:
    """Base class: a pose (``origin``, ``quat``), an optional motion and material."""

    kind: int = -1

    def __init__(self, origin, rotation, motion=None, material=None):
        self.origin = np.asarray(origin, dtype=np.float64)
        self.rotation = np.asarray(rotation, dtype=np.float64)  # columns: local axes
        self.quat = quat_from_matrix(self.rotation)
        if motion is not None and not isinstance(motion, Motion):
            raise InputError("motion", f"expected a walls.Motion, got {type(motion).__name__}")
        self.motion = motion
        self.material = material

    # subclasses: geom_rows() -> (kinds (k,), geom (k, 12)); local_triangles()
    def geom_rows(self):
        raise NotImplementedError

    def local_triangles(self, resolution=48):
        """Surface triangulation in the local frame: (vertices (n, 3), faces (m, 3))."""
        raise NotImplementedError

    def to_triangles(self, resolution=48, origin=None, quat=None):
        """World-frame triangulation for visualisation: (vertices (n, 3), faces (m, 3)).

        ``origin``/``quat`` default to the wall's initial pose; pass a current group pose
        (e.g. ``WallArrays.group_origin[g]``) to draw a moved wall.
        """
        v, f = self.local_triangles(resolution)
        o = self.origin if origin is None else np.asarray(origin, dtype=np.float64)
        r = self.rotation if quat is None else quat_to_matrix(quat)
        return v @ r.T + o, f

    def bounds(self):
        """World axis-aligned bounding box ((3,), (3,)) at the initial pose [m]."""
        v, _ = self.to_triangles(resolution=64)
        return v.min(axis=0), v.max(axis=0)

    def __repr__(self):
        return f"{type(self).__name__}(origin={self.origin.tolist()})"


def _row(*values):
    r = np.zeros(12)
    r[: len(values)] = values
    return r


def _grid_square(hx, hy):
    v = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
    return v, np.array([[0, 1, 2], [0, 2, 3]])


class Plane(Wall):
    """Infinite one-sided plane through ``point`` with unit ``normal`` toward the grains.

    A sphere whose centre passes behind the plane is still pushed back to the front.
    ``display_size`` [m] is the half width of the square drawn by :meth:`to_triangles`.
    """

    kind = geo.KIND_PLANE

    def __init__(self, point, normal, motion=None, material=None, display_size=0.5):
        p = _vec3("point", point)
        n = _unit("normal", normal)
        self.normal = n
        self.display_size = check_range("display_size", display_size, 0.0, lo_open=True)
        super().__init__(p, _frame_from_z(n), motion, material)

    def geom_rows(self):
        return np.array([self.kind], np.int32), _row()[None, :]

    def local_triangles(self, resolution=48):
        return _grid_square(self.display_size, self.display_size)

    def bounds(self):
        """An infinite plane has infinite bounds (its drawing does not)."""
        return np.full(3, -np.inf), np.full(3, np.inf)


class RectPlate(Wall):
    """Bounded rectangle: ``centre``, ``normal``, in-plane ``u_axis``, ``half_extents``.

    ``half_extents = (hu, hv)`` [m] along u_axis and normal x u_axis. ``side`` "both"
    (default, a thin plate touched from either side) or "front" (only the normal side).
    """

    kind = geo.KIND_RECT

    def __init__(
        self, centre, normal, u_axis, half_extents, motion=None, material=None, side="both"
    ):
        c = _vec3("centre", centre)
        n = _unit("normal", normal)
        u = _unit("u_axis", u_axis)
        he = np.asarray(half_extents, dtype=np.float64).reshape(-1)
        if he.shape != (2,):
            raise InputError("half_extents", f"expected 2 numbers, got {half_extents!r}")
        self.half_extents = np.array(
            [check_range("half_extents", h, 0.0, lo_open=True) for h in he]
        )
        self.normal = n
        self.side = _side("side", side)
        super().__init__(c, _frame_from_z(n, u), motion, material)

    def geom_rows(self):
        hx, hy = self.half_extents
        return np.array([self.kind], np.int32), _row(hx, hy, self.side)[None, :]

    def local_triangles(self, resolution=48):
        return _grid_square(*self.half_extents)


def _disc_mesh(radius, n, z=0.0):
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    v = np.zeros((n + 1, 3))
    v[1:, 0] = radius * np.cos(a)
    v[1:, 1] = radius * np.sin(a)
    v[:, 2] = z
    i = np.arange(n)
    f = np.column_stack([np.zeros(n, int), 1 + i, 1 + (i + 1) % n])
    return v, f


def _frustum_mesh(r0, r1, h, n):
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ca, sa = np.cos(a), np.sin(a)
    bottom = np.column_stack([r0 * ca, r0 * sa, np.full(n, -h)])
    top = np.column_stack([r1 * ca, r1 * sa, np.full(n, h)])
    v = np.vstack([bottom, top])
    i = np.arange(n)
    j = (i + 1) % n
    f = np.vstack([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
    return v, f


class Disc(Wall):
    """Circular plate: ``centre``, ``normal``, ``radius`` [m]; ``side`` as RectPlate."""

    kind = geo.KIND_DISC

    def __init__(self, centre, normal, radius, motion=None, material=None, side="both"):
        c = _vec3("centre", centre)
        n = _unit("normal", normal)
        self.radius = check_range("radius", radius, 0.0, lo_open=True)
        self.normal = n
        self.side = _side("side", side)
        super().__init__(c, _frame_from_z(n), motion, material)

    def geom_rows(self):
        return np.array([self.kind], np.int32), _row(self.radius, self.side)[None, :]

    def local_triangles(self, resolution=48):
        return _disc_mesh(self.radius, resolution)


class Cylinder(Wall):
    """Open tube (no end caps) of ``radius`` and ``length`` [m] around ``axis``.

    ``centre`` is the midpoint of the axis segment. ``inside=True`` (default): grains
    are inside the tube (a centre that crosses the wall is pushed back in);
    ``inside=False``: outside; ``side="both"`` overrides with a thin two-sided shell.
    """

    kind = geo.KIND_CYLINDER

    def __init__(
        self, centre, axis, radius, length, inside=True, motion=None, material=None, side=None
    ):
        c = _vec3("centre", centre)
        a = _unit("axis", axis)
        self.radius = check_range("radius", radius, 0.0, lo_open=True)
        self.length = check_range("length", length, 0.0, lo_open=True)
        self.axis = a
        self.side = _side("side", side) if side is not None else (-1.0 if inside else 1.0)
        super().__init__(c, _frame_from_z(a), motion, material)

    def geom_rows(self):
        g = _row(self.radius, 0.5 * self.length, self.side)
        return np.array([self.kind], np.int32), g[None, :]

    def local_triangles(self, resolution=48):
        return _frustum_mesh(self.radius, self.radius, 0.5 * self.length, resolution)


class Cone(Wall):
    """Open cone frustum around ``axis``: radius ``radius_bottom`` at the axis start
    (``centre - axis*length/2``) to ``radius_top`` at its end (``centre + axis*length/2``).

    ``centre`` is the midpoint of the axis segment. ``side``: "both" (default, a thin
    shell), "inside" (the funnel's inner surface only) or "outside".
    A funnel with a 20 mm outlet 50 mm above the floor and an 80 mm top at 150 mm:
    ``Cone((0, 0, 0.1), (0, 0, 1), 0.01, 0.04, 0.1)``.
    """

    kind = geo.KIND_CONE

    def __init__(
        self,
        centre,
        axis,
        radius_bottom,
        radius_top,
        length,
        motion=None,
        material=None,
        side="both",
    ):
        c = _vec3("centre", centre)
        a = _unit("axis", axis)
        self.radius_bottom = check_range("radius_bottom", radius_bottom, 0.0)
        self.radius_top = check_range("radius_top", radius_top, 0.0)
        if self.radius_bottom == 0.0 and self.radius_top == 0.0:
            raise InputError("radius_top", "radius_bottom and radius_top cannot both be 0")
        self.length = check_range("length", length, 0.0, lo_open=True)
        self.axis = a
        self.side = _side("side", side)
        super().__init__(c, _frame_from_z(a), motion, material)

    def geom_rows(self):
        g = _row(self.radius_bottom, self.radius_top, 0.5 * self.length, self.side)
        return np.array([self.kind], np.int32), g[None, :]

    def local_triangles(self, resolution=48):
        return _frustum_mesh(self.radius_bottom, self.radius_top, 0.5 * self.length, resolution)


class Mesh(Wall):
    """Triangle mesh: ``vertices (n, 3)`` [m] in the world frame, ``faces (m, 3)`` int.

    Stored in a local frame centred at the vertex centroid (the default rotation
    pivot). Degenerate (zero-area) faces are dropped. ``side``: "both" (default) or
    "front" (the side of (b - a) x (c - a)) / "back".
    """

    kind = geo.KIND_TRIANGLE

    def __init__(self, vertices, faces, motion=None, material=None, side="both"):
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise InputError("vertices", f"expected finite (n >= 3, 3) array, got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or not np.issubdtype(f.dtype, np.integer):
            raise InputError("faces", f"expected (m >= 1, 3) integer array, got {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise InputError("faces", f"indices must be in [0, {len(v) - 1}]")
        tri = v[f]
        area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        scale = max(float(np.ptp(v, axis=0).max()), 1e-300)
        keep = area2 > 1e-12 * scale * scale
        if not keep.any():
            raise InputError("faces", "all faces are degenerate (zero area)")
        self.n_dropped = int((~keep).sum())
        self.faces = f[keep].astype(np.int64)
        centroid = v.mean(axis=0)
        self.local_vertices = v - centroid
        self.side = _side("side", side)
        super().__init__(centroid, np.eye(3), motion, material)

    @classmethod
    def from_stl(cls, path, scale=1.0, **kwargs):
        """Read an STL (any format trimesh reads) and multiply coordinates by ``scale``.

        STL files carry no unit: a file in millimetres needs ``scale=1e-3``.
        """
        import trimesh

        s = check_range("scale", scale, 0.0, lo_open=True)
        try:
            m = trimesh.load(str(path), force="mesh")
        except (OSError, ValueError) as exc:
            raise InputError("path", f"cannot read mesh {path!s}: {exc}") from None
        return cls(np.asarray(m.vertices) * s, np.asarray(m.faces), **kwargs)

    @property
    def vertices(self):
        """World vertices at the initial pose (n, 3) [m]."""
        return self.local_vertices + self.origin

    def geom_rows(self):
        tri = self.local_vertices[self.faces]  # (m, 3, 3)
        g = np.zeros((len(tri), 12))
        g[:, :9] = tri.reshape(len(tri), 9)
        g[:, 9] = self.side
        return np.full(len(tri), self.kind, np.int32), g

    def local_triangles(self, resolution=48):
        return self.local_vertices.copy(), self.faces.copy()

    def save_stl(self, path):
        """Write the world-frame mesh as a binary STL (for LIGGGHTS' mesh/surface)."""
        import trimesh

        trimesh.Trimesh(self.vertices, self.faces, process=False).export(str(path))


def to_mesh(wall, resolution=96):
    """A :class:`Mesh` that approximates any wall (e.g. a Cone for LIGGGHTS' STL input)."""
    v, f = wall.to_triangles(resolution)
    return Mesh(v, f, motion=wall.motion, material=wall.material)


# --- compiled arrays -----------------------------------------------------------------


@dataclass
class WallArrays:
    """Flat arrays of all walls, as the contact kernels read them.

    Per wall primitive (nw): ``wall_kind`` int32 (0 plane, 1 rect, 2 disc, 3 cylinder,
    4 cone, 5 triangle), ``wall_geom`` float64 (nw, 12) local-frame parameters
    (layouts in :mod:`demcal.dem._geometry`), ``wall_material`` int32, ``wall_group``
    int32 -> the pose of the user-level wall it belongs to.

    Per group (ng, one per user-level wall): static ``group_motion`` float64 (ng, 10)
    = [vx, vy, vz, wx, wy, wz, start, stop, max_angle, 0]; changing ``group_origin``
    (ng, 3) [m], ``group_quat`` (ng, 4) (w, x, y, z), ``group_pivot`` (ng, 3) [m] (world
    point of the rotation axis), ``group_vel`` (ng, 3) [m/s] and ``group_omega`` (ng, 3)
    [rad/s] (velocities in effect now, zero when the motion is inactive),
    ``group_angle`` (ng,) [rad] (rotation so far). ``walls`` keeps the user objects
    (for drawing); ``group_wall_start`` (ng + 1,) the first wall index of each group.
    """

    wall_kind: np.ndarray
    wall_geom: np.ndarray
    wall_material: np.ndarray
    wall_group: np.ndarray
    group_origin: np.ndarray
    group_quat: np.ndarray
    group_pivot: np.ndarray
    group_vel: np.ndarray
    group_omega: np.ndarray
    group_motion: np.ndarray
    group_angle: np.ndarray
    group_wall_start: np.ndarray
    walls: list = field(default_factory=list)

    @property
    def n_walls(self):
        return len(self.wall_kind)

    @property
    def n_groups(self):
        return len(self.group_origin)

    def advance(self, t, dt):
        """Move every group from t to t + dt (see :func:`advance_wall_poses`)."""
        advance_wall_poses(
            float(t),
            float(dt),
            self.group_motion,
            self.group_origin,
            self.group_quat,
            self.group_pivot,
            self.group_vel,
            self.group_omega,
            self.group_angle,
        )

    def group_triangles(self, g, resolution=48):
        """World triangulation (vertices, faces) of group ``g`` at its current pose."""
        return self.walls[g].to_triangles(resolution, self.group_origin[g], self.group_quat[g])

    def copy(self):
        return WallArrays(*(getattr(self, n).copy() for n in _ARRAY_FIELDS), walls=list(self.walls))


_ARRAY_FIELDS = (
    "wall_kind",
    "wall_geom",
    "wall_material",
    "wall_group",
    "group_origin",
    "group_quat",
    "group_pivot",
    "group_vel",
    "group_omega",
    "group_motion",
    "group_angle",
    "group_wall_start",
)


def compile_walls(walls, material_index=None):
    """Compile user-level walls into :class:`WallArrays`; user-level wall k is group k.

    Parameters
    ----------
    walls : sequence of Wall, or of ``(wall, material_index)`` pairs (then leave
        ``material_index`` None)
    material_index : sequence of int (one per wall), an int for all, or a mapping
        material name -> int used with each wall's ``material`` attribute; None = 0.
    """
    walls = list(walls)
    if material_index is None and walls and all(isinstance(e, tuple) for e in walls):
        material_index = [int(m) for _, m in walls]
        walls = [w for w, _ in walls]
    for i, w in enumerate(walls):
        if not isinstance(w, Wall):
            raise InputError(f"walls[{i}]", f"expected a demcal.dem.walls object, got {w!r}")
    ng = len(walls)
    if material_index is None:
        mats = [0] * ng
    elif isinstance(material_index, int | np.integer):
        mats = [int(material_index)] * ng
    elif hasattr(material_index, "keys"):
        mats = []
        for i, w in enumerate(walls):
            if w.material not in material_index:
                raise InputError(
                    f"walls[{i}].material",
                    f"unknown material {w.material!r}; known: {sorted(material_index)}",
                )
            mats.append(int(material_index[w.material]))
    else:
        mats = [int(m) for m in material_index]
        if len(mats) != ng:
            raise InputError("material_index", f"expected {ng} entries, got {len(mats)}")
    kinds, geoms, wmat, wgrp, start = [], [], [], [], [0]
    g_origin = np.zeros((ng, 3))
    g_quat = np.zeros((ng, 4))
    g_pivot = np.zeros((ng, 3))
    g_motion = np.zeros((ng, MOTION_COLUMNS))
    for g, w in enumerate(walls):
        k, geom = w.geom_rows()
        kinds.append(k)
        geoms.append(geom)
        wmat.append(np.full(len(k), mats[g], np.int32))
        wgrp.append(np.full(len(k), g, np.int32))
        start.append(start[-1] + len(k))
        g_origin[g] = w.origin
        g_quat[g] = w.quat
        m = w.motion
        if m is None:
            g_motion[g] = [0, 0, 0, 0, 0, 0, 0.0, math.inf, math.inf, 0.0]
            g_pivot[g] = w.origin
        else:
            g_motion[g] = m.row()
            g_pivot[g] = w.origin if m.pivot is None else m.pivot
    cat = lambda parts, dt, shape: (
        np.concatenate(parts).astype(dt) if parts else np.zeros(shape, dt)
    )
    return WallArrays(
        wall_kind=cat(kinds, np.int32, (0,)),
        wall_geom=np.ascontiguousarray(cat(geoms, np.float64, (0, 12))),
        wall_material=cat(wmat, np.int32, (0,)),
        wall_group=cat(wgrp, np.int32, (0,)),
        group_origin=g_origin,
        group_quat=g_quat,
        group_pivot=g_pivot,
        group_vel=np.zeros((ng, 3)),
        group_omega=np.zeros((ng, 3)),
        group_motion=g_motion,
        group_angle=np.zeros(ng),
        group_wall_start=np.asarray(start, np.int64),
        walls=walls,
    )


def wall_aabb(wa, resolution=32):
    """World bounding boxes (nw, 2, 3) [m] of every primitive at its current pose.

    Planes get infinite bounds. Triangles are exact; other primitives are bounded by
    their tessellation, padded by the chord error.
    """
    out = np.empty((wa.n_walls, 2, 3))
    for g, w in enumerate(wa.walls):
        a, b = wa.group_wall_start[g], wa.group_wall_start[g + 1]
        r = quat_to_matrix(wa.group_quat[g])
        o = wa.group_origin[g]
        if isinstance(w, Plane):
            out[a:b, 0] = -np.inf
            out[a:b, 1] = np.inf
        elif isinstance(w, Mesh):
            tri = w.local_vertices[w.faces] @ r.T + o  # (m, 3, 3)
            out[a:b, 0] = tri.min(axis=1)
            out[a:b, 1] = tri.max(axis=1)
        else:
            v, _ = w.local_triangles(resolution)
            pad = np.abs(v).max() * (1.0 - math.cos(math.pi / resolution))
            vw = v @ r.T + o
            out[a:b, 0] = vw.min(axis=0) - pad
            out[a:b, 1] = vw.max(axis=0) + pad
    return out
