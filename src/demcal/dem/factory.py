"""Particle factory: insert bodies into a region at a rate, never overlapping anything.

>>> from demcal.dem.factory import Factory, CylinderRegion
>>> f = Factory(CylinderRegion((0, 0, 0.14), (0, 0, 1), radius=0.035, length=0.01),
...             rate=1000, total=600, templates=[0], velocity=(0, 0, -1), seed=0)
>>> f.due(0.1)
100

The factory is independent of the engine's internals: :meth:`Factory.propose` takes
plain arrays (existing sphere centres and radii, compiled walls, body-frame templates)
and returns new bodies; :meth:`Factory.insert` is the glue the engine calls between
compiled chunks (see ``docs/engine.md``).

A proposal draws a position uniformly in the region (shrunk by the body's bounding
radius, so the whole body is inside), an orientation uniform on SO(3) (K. Shoemake's
quaternion from three uniforms, Graphics Gems III, 1992) and a template id from the
list or the sampler (a size distribution: register one template per size class with
the builder, and let the sampler draw their ids with the class weights); it is
rejected when one of its spheres overlaps an existing sphere (looked up in a cell hash
of the spheres near the region), a body accepted earlier in the same batch, or a wall
(closest-point laws of :mod:`demcal.dem._geometry`). Each body gets at most
``max_tries`` proposals per call; when the region is full the factory falls behind
schedule (and catches up in later calls) instead of inserting overlaps.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from demcal.dem import _geometry as geo
from demcal.dem.rotation import quat_to_matrix
from demcal.errors import InputError, check_range

__all__ = ["Factory", "BoxRegion", "CylinderRegion", "DiscRegion", "random_quaternions"]


def _vec3(name, v):
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(name, f"expected 3 finite numbers, got {v!r}")
    return a


def _unit(name, v):
    a = _vec3(name, v)
    n = np.linalg.norm(a)
    if n < 1e-12:
        raise InputError(name, "must be a non-zero vector (length > 0)")
    return a / n


def _basis(z):
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = a - (a @ z) * z
    x /= np.linalg.norm(x)
    return x, np.cross(z, x)


# --- regions -------------------------------------------------------------------------


class BoxRegion:
    """Axis-aligned box ``lo`` .. ``hi`` [m]."""

    def __init__(self, lo, hi):
        self.lo = _vec3("region.lo", lo)
        self.hi = _vec3("region.hi", hi)
        if np.any(self.hi <= self.lo):
            raise InputError("region.hi", f"must exceed lo in every axis: {lo} .. {hi}")

    def sample(self, rng, n, margin):
        """n points whose ball of radius ``margin`` fits inside (per axis, where possible)."""
        half = 0.5 * (self.hi - self.lo)
        m = np.minimum(margin, half)
        return rng.uniform(self.lo + m, self.hi - m, (n, 3))

    def bounds(self):
        return self.lo.copy(), self.hi.copy()


class CylinderRegion:
    """Solid cylinder: ``centre`` (midpoint of the axis), ``axis``, ``radius``, ``length`` [m]."""

    def __init__(self, centre, axis, radius, length):
        self.centre = _vec3("region.centre", centre)
        self.axis = _unit("region.axis", axis)
        self.radius = check_range("region.radius", radius, 0.0, lo_open=True)
        self.length = check_range("region.length", length, 0.0, lo_open=True)
        self._ex, self._ey = _basis(self.axis)

    def sample(self, rng, n, margin):
        r_max = max(self.radius - margin, 0.0)
        h = max(0.5 * self.length - margin, 0.0)
        rr = r_max * np.sqrt(rng.uniform(0.0, 1.0, n))  # uniform in area
        ph = rng.uniform(0.0, 2 * np.pi, n)
        z = rng.uniform(-h, h, n)
        return (
            self.centre
            + np.outer(rr * np.cos(ph), self._ex)
            + np.outer(rr * np.sin(ph), self._ey)
            + np.outer(z, self.axis)
        )

    def bounds(self):
        ends = np.array(
            [
                self.centre - 0.5 * self.length * self.axis,
                self.centre + 0.5 * self.length * self.axis,
            ]
        )
        ext = self.radius * np.sqrt(np.clip(1.0 - self.axis**2, 0.0, 1.0))
        return ends.min(0) - ext, ends.max(0) + ext


class DiscRegion(CylinderRegion):
    """Flat disc of ``radius`` [m] through ``centre`` with ``normal``: centres lie in it."""

    def __init__(self, centre, normal, radius):
        super().__init__(centre, normal, radius, length=1e-300)
        self.length = 0.0


# --- helpers -------------------------------------------------------------------------


def random_quaternions(rng, n):
    """n unit quaternions (w, x, y, z) uniform on SO(3), from three uniforms each."""
    u1, u2, u3 = rng.uniform(0.0, 1.0, (3, n))
    a = np.sqrt(1.0 - u1)
    b = np.sqrt(u1)
    return np.column_stack(
        [
            a * np.sin(2 * np.pi * u2),
            a * np.cos(2 * np.pi * u2),
            b * np.sin(2 * np.pi * u3),
            b * np.cos(2 * np.pi * u3),
        ]
    )


@njit(cache=True)
def _build_cells(pos, lo, cell, dims):
    """Counting sort of sphere indices into a regular grid (cells outside are clamped)."""
    n = pos.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    key = np.empty(n, np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        c = np.empty(3, np.int64)
        for k in range(3):
            c[k] = min(max(int((pos[i, k] - lo[k]) / cell), 0), dims[k] - 1)
        key[i] = (c[0] * dims[1] + c[1]) * dims[2] + c[2]
        count[key[i] + 1] += 1
    for k in range(ncell):
        count[k + 1] += count[k]
    order = np.empty(n, np.int64)
    fill = count[:-1].copy()
    for i in range(n):
        order[fill[key[i]]] = i
        fill[key[i]] += 1
    return count, order


@njit(cache=True)
def _clear_of_spheres(cand, cand_r, pos, rad, start, order, lo, cell, dims, gap):
    """True when no candidate sphere overlaps a hashed sphere (within ``gap`` [m])."""
    for a in range(cand.shape[0]):
        ci = np.empty(3, np.int64)
        for k in range(3):
            ci[k] = min(max(int((cand[a, k] - lo[k]) / cell), 0), dims[k] - 1)
        for i in range(max(ci[0] - 1, 0), min(ci[0] + 2, dims[0])):
            for j in range(max(ci[1] - 1, 0), min(ci[1] + 2, dims[1])):
                for k in range(max(ci[2] - 1, 0), min(ci[2] + 2, dims[2])):
                    key = (i * dims[1] + j) * dims[2] + k
                    for s in range(start[key], start[key + 1]):
                        b = order[s]
                        dx = cand[a, 0] - pos[b, 0]
                        dy = cand[a, 1] - pos[b, 1]
                        dz = cand[a, 2] - pos[b, 2]
                        rr = cand_r[a] + rad[b] + gap
                        if dx * dx + dy * dy + dz * dz < rr * rr:
                            return False
    return True


@njit(cache=True)
def _clear_of_walls(cand, cand_r, kind, geom, group, origin, quat, gap):
    """True when every candidate sphere is at least its radius (+ gap) from every wall."""
    for w in range(kind.shape[0]):
        g = group[w]
        o = origin[g]
        q = quat[g]
        for a in range(cand.shape[0]):
            lx, ly, lz = geo.to_local(o, q, cand[a, 0], cand[a, 1], cand[a, 2])
            dist = geo.closest_point(kind[w], geom[w], lx, ly, lz)[6]
            if dist < cand_r[a] + gap:
                return False
    return True


# --- the factory ---------------------------------------------------------------------


class Factory:
    """Insert ``total`` bodies into ``region`` at ``rate`` [bodies/s] from time ``start`` [s].

    Parameters
    ----------
    region : BoxRegion | CylinderRegion | DiscRegion
    rate : float [bodies/s] (> 0)
    total : int (>= 0)
    templates : sequence of int, optional
        Template ids drawn uniformly (the builder's ``add_template`` ids).
    sampler : callable(rng) -> int, optional
        Draws the template id of one body (e.g. ``rng.choice(ids, p=weights)``).
    velocity : (3,) [m/s]
        Initial velocity of every inserted body.
    random_orientation : bool
        Uniform random orientation on SO(3); else the identity quaternion.
    seed : int
        Seed of the factory's own generator (used when ``propose`` gets no rng).
    start : float [s]
    interval : float [s]
        How often the engine calls :meth:`insert` (simulated time).
    max_tries : int
        Proposals per body and call before the factory falls behind.
    gap : float [m]
        Extra clearance required between a new sphere and anything else.
    """

    def __init__(
        self,
        region,
        rate,
        total,
        templates=None,
        sampler=None,
        velocity=(0, 0, 0),
        random_orientation=True,
        seed=0,
        start=0.0,
        interval=0.01,
        max_tries=50,
        gap=0.0,
    ):
        if not hasattr(region, "sample"):
            raise InputError("region", "expected a BoxRegion, CylinderRegion or DiscRegion")
        self.region = region
        self.rate = check_range("rate", rate, 0.0, lo_open=True)
        total_f = check_range("total", total, 0.0)
        if total_f != int(total_f):
            raise InputError("total", f"expected a whole number >= 0, got {total!r}")
        self.total = int(total_f)
        if (templates is None) == (sampler is None):
            raise InputError("templates", "give exactly one of templates or sampler")
        if templates is not None:
            templates = [int(t) for t in templates]
            if not templates or min(templates) < 0:
                raise InputError("templates", "expected a non-empty list of template ids >= 0")
        if sampler is not None and not callable(sampler):
            raise InputError("sampler", "expected a callable(rng) -> template id")
        self.templates = templates
        self.sampler = sampler
        self.velocity = _vec3("velocity", velocity)
        self.random_orientation = bool(random_orientation)
        self.seed = int(seed)
        self.start = check_range("start", start, 0.0)
        self.interval = check_range("interval", interval, 0.0, lo_open=True)
        self.max_tries = int(check_range("max_tries", max_tries, 1.0))
        self.gap = check_range("gap", gap, 0.0)
        self.rng = np.random.default_rng(self.seed)
        self.n_inserted = 0
        self.n_rejected = 0

    # --- schedule
    def due(self, t):
        """How many bodies should exist by time t [s]: min(total, floor((t - start) rate))."""
        if t < self.start:
            return 0
        return min(self.total, int(math.floor((t - self.start) * self.rate + 1e-9)))

    @property
    def done(self):
        return self.n_inserted >= self.total

    def _draw(self, rng):
        if self.templates is not None:
            return self.templates[int(rng.integers(len(self.templates)))]
        tid = self.sampler(rng)
        if not isinstance(tid, int | np.integer) or int(tid) < 0:
            raise InputError("sampler", f"must return a template id (int >= 0), got {tid!r}")
        return int(tid)

    # --- proposals
    def propose(
        self,
        n,
        rng_state=None,
        existing_sphere_pos=None,
        existing_sphere_radius=None,
        wall_arrays=None,
        templates=None,
    ):
        """Up to ``n`` new bodies that overlap nothing.

        Parameters
        ----------
        n : int
        rng_state : numpy.random.Generator or None (the factory's own generator)
        existing_sphere_pos : (ns, 3) [m]; existing_sphere_radius : (ns,) [m]
        wall_arrays : walls.WallArrays or None
        templates : sequence of (centres (k, 3), radii (k,)) body-frame templates about
            their centres of mass, indexed by template id.

        Returns
        -------
        list of (template id, position (3,), quat (4,) w,x,y,z, velocity (3,)); position
        is the body's centre of mass [m].
        """
        rng = self.rng if rng_state is None else rng_state
        n = int(n)
        if n <= 0:
            return []
        templates = [] if templates is None else templates
        pos = (
            np.zeros((0, 3))
            if existing_sphere_pos is None
            else np.asarray(existing_sphere_pos, dtype=np.float64).reshape(-1, 3)
        )
        rad = (
            np.zeros(0)
            if existing_sphere_radius is None
            else np.asarray(existing_sphere_radius, dtype=np.float64).reshape(-1)
        )
        # spheres near the region only, in a cell hash of cell = 2 * largest radius
        tids = [self._draw(rng) for _ in range(n)]
        shapes = [self._shape(t, templates) for t in tids]
        body_r = max(float((np.linalg.norm(c, axis=1) + r).max()) for c, r in shapes)
        r_max = max([float(r.max()) for _, r in shapes] + [float(rad.max()) if len(rad) else 0])
        lo, hi = self.region.bounds()
        lo = lo - body_r - r_max - self.gap
        hi = hi + body_r + r_max + self.gap
        near = np.all((pos >= lo) & (pos <= hi), axis=1) if len(pos) else np.zeros(0, bool)
        hpos = np.ascontiguousarray(pos[near])
        hrad = np.ascontiguousarray(rad[near])
        # cells of at least the largest contact distance, and at most ~1e6 of them
        cell = max(2.0 * r_max + self.gap, float(np.prod(hi - lo) / 1e6) ** (1 / 3), 1e-12)
        dims = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
        start, order = _build_cells(hpos, lo, cell, dims)
        if wall_arrays is not None and wall_arrays.n_walls:
            wk, wg = wall_arrays.wall_kind, wall_arrays.wall_geom
            wgrp, wo, wq = wall_arrays.wall_group, wall_arrays.group_origin, wall_arrays.group_quat
        else:
            wk = np.zeros(0, np.int32)
            wg = np.zeros((0, 12))
            wgrp = np.zeros(0, np.int32)
            wo = np.zeros((1, 3))
            wq = np.array([[1.0, 0, 0, 0]])
        out = []
        batch_pos = [np.zeros((0, 3))]
        batch_rad = [np.zeros(0)]
        for tid, (c_body, r_body) in zip(tids, shapes, strict=True):
            margin = float((np.linalg.norm(c_body, axis=1) + r_body).max())
            for _ in range(self.max_tries):
                p = self.region.sample(rng, 1, margin)[0]
                if self.random_orientation:
                    q = random_quaternions(rng, 1)[0]
                else:
                    q = np.array([1.0, 0.0, 0.0, 0.0])
                world = p + c_body @ quat_to_matrix(q).T
                ok = _clear_of_spheres(
                    world, r_body, hpos, hrad, start, order, lo, cell, dims, self.gap
                )
                if ok and len(out):
                    bp = np.concatenate(batch_pos)
                    br = np.concatenate(batch_rad)
                    d2 = ((world[:, None, :] - bp[None, :, :]) ** 2).sum(-1)
                    ok = bool(np.all(d2 >= (r_body[:, None] + br[None, :] + self.gap) ** 2))
                if ok:
                    ok = _clear_of_walls(world, r_body, wk, wg, wgrp, wo, wq, self.gap)
                if ok:
                    out.append((tid, p, q, self.velocity.copy()))
                    batch_pos.append(world)
                    batch_rad.append(r_body)
                    break
                self.n_rejected += 1
        return out

    @staticmethod
    def _shape(tid, templates):
        if tid >= len(templates):
            raise InputError("templates", f"template id {tid} unknown ({len(templates)} given)")
        c, r = templates[tid]
        return np.asarray(c, dtype=np.float64).reshape(-1, 3), np.asarray(r, np.float64)

    # --- engine glue
    def insert(self, sim):
        """Insert the bodies due by ``sim.t``; returns how many were inserted.

        Reads ``sim.model.template_centres/template_radii`` (body frame about the centre
        of mass), the walls (``sim.state.walls``, else ``sim.model.walls``),
        ``sim.state.sphere_pos``, ``sim.state.sphere_radius``
        and calls ``sim.add_bodies(template_ids, positions, quats, velocities, omegas)``.
        """
        want = self.due(sim.t) - self.n_inserted
        if want <= 0:
            return 0
        model = sim.model
        templates = list(zip(model.template_centres, model.template_radii, strict=True))
        state = sim.state
        radius = getattr(state, "sphere_radius", None)
        if radius is None:
            radius = model.sphere_radius
        wa = getattr(state, "walls", None)  # live poses (moving walls)
        if wa is None:
            wa = getattr(model, "walls", None)
        bodies = self.propose(want, None, state.sphere_pos, radius, wa, templates)
        if not bodies:
            return 0
        ids = [tid for tid, *_ in bodies]
        k = len(bodies)
        sim.add_bodies(
            np.asarray(ids, np.int64),
            np.array([b[1] for b in bodies]),
            np.array([b[2] for b in bodies]),
            np.array([b[3] for b in bodies]),
            np.zeros((k, 3)),
        )
        self.n_inserted += k
        return k
