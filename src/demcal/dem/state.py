"""State: the changing data of a simulation as a struct of arrays (SI units)."""

from __future__ import annotations

import numpy as np

from demcal.dem.rotation import quat_conj, quat_mul, quat_to_matrix


class State:
    """Struct of arrays. Bodies (nb) then spheres (ns); spheres of a body are contiguous.

    Clock
    -----
    :attr:`t` [s] simulated time and :attr:`step_count`, held in ``time`` (1,) float64
    and ``steps`` (1,) int64, which the compiled chunk runner advances in place.

    Bodies
    ------
    Orientations are unit quaternions (w, x, y, z); ``a_to_b`` rotates frame-a
    coordinates into frame-b coordinates.
    body_pos (nb, 3) [m] centre of mass; body_vel (nb, 3) [m/s];
    body_principal_to_world (nb, 4) the orientation of the principal frame (what the
    integrator advances); body_principal_to_template (nb, 4) the template's principal
    frame in the template frame (fixed per body, from ``Template.principal_to_template``);
    :attr:`body_quat` (nb, 4) the orientation of the *template* frame (the one given to
    ``add_body``), derived: principal_to_world (x) conj(principal_to_template);
    body_angmom (nb, 3) [kg m^2/s] world-frame angular momentum;
    body_omega (nb, 3) [rad/s] (derived from the angular momentum each step);
    body_mass (nb,) [kg]; body_inertia (nb, 3) [kg m^2] principal moments;
    body_template (nb,) int; body_first, body_count (nb,) sphere range;
    body_fixed (nb,) int8; body_force, body_torque (nb, 3) [N], [N m] of the last step;
    body_id (nb,) int64, a body's stable identity (0, 1, 2... in order of insertion).

    A body's *index* is its row in these arrays. A :class:`Simulation` of many bodies
    sorts them in space now and then (:meth:`permute_bodies`, for memory locality and
    so that each thread owns a region), so keep ``body_id`` (and :meth:`index_of`), not
    an index, to follow a body through a run.

    Spheres
    -------
    sphere_pos, sphere_vel (ns, 3) (sphere_vel is refreshed between compiled chunks: the
    force kernel forms contact velocities from the bodies); sphere_radius (ns,) [m];
    sphere_body (ns,) int;
    sphere_material (ns,) int32; sphere_local (ns, 3) [m] centre in the principal frame.

    Walls
    -----
    walls: the live :class:`demcal.dem.walls.WallArrays` (group poses and velocities).
    """

    def __init__(self):
        z3 = np.zeros((0, 3))
        self.time = np.zeros(1)
        self.steps = np.zeros(1, np.int64)
        self.body_pos = z3.copy()
        self.body_vel = z3.copy()
        self.body_principal_to_world = np.zeros((0, 4))
        self.body_angmom = z3.copy()
        self.body_omega = z3.copy()
        self.body_mass = np.zeros(0)
        self.body_inertia = z3.copy()
        self.body_imin = np.zeros(0)
        self.body_template = np.zeros(0, np.int64)
        self.body_first = np.zeros(0, np.int64)
        self.body_count = np.zeros(0, np.int64)
        self.body_fixed = np.zeros(0, np.int8)
        self.body_force = z3.copy()
        self.body_torque = z3.copy()
        self.body_disp2 = np.zeros(0)
        self.body_id = np.zeros(0, np.int64)
        self._next_id = 0
        self.body_principal_to_template = np.zeros((0, 4))
        self.sphere_body = np.zeros(0, np.int64)
        self.sphere_material = np.zeros(0, np.int32)
        self.sphere_local = z3.copy()
        self.sphere_radius = np.zeros(0)
        self.sphere_pos = z3.copy()
        self.sphere_vel = z3.copy()
        self.sphere_arm = z3.copy()
        self.sphere_ref = z3.copy()
        self.walls = None

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return float(self.time[0])

    @t.setter
    def t(self, value):
        self.time[0] = float(value)

    @property
    def step_count(self) -> int:
        """Time steps taken."""
        return int(self.steps[0])

    @property
    def n_bodies(self) -> int:
        return self.body_pos.shape[0]

    @property
    def n_spheres(self) -> int:
        return self.sphere_pos.shape[0]

    @property
    def body_quat(self) -> np.ndarray:
        """(nb, 4) orientation of each body's template frame (w, x, y, z); a copy."""
        if self.n_bodies == 0:
            return np.zeros((0, 4))
        return quat_mul(self.body_principal_to_world, quat_conj(self.body_principal_to_template))

    def set_body_velocity(self, index, velocity=None, omega=None):
        """Set the velocity [m/s] and/or angular velocity [rad/s] of bodies ``index``."""
        idx = np.atleast_1d(np.asarray(index))
        if velocity is not None:
            self.body_vel[idx] = np.asarray(velocity, dtype=np.float64)
        if omega is not None:
            w = np.broadcast_to(np.asarray(omega, dtype=np.float64), (len(idx), 3))
            for k, b in enumerate(idx):
                r = quat_to_matrix(self.body_principal_to_world[b])
                self.body_angmom[b] = r @ (self.body_inertia[b] * (r.T @ w[k]))
                self.body_omega[b] = w[k]

    def kinetic_energy(self):
        """(translational, rotational) kinetic energy [J]: sum m v^2/2, sum L.omega/2."""
        et = 0.5 * float(np.sum(self.body_mass * np.einsum("ij,ij->i", self.body_vel,
                                                           self.body_vel)))
        er = 0.5 * float(np.sum(np.einsum("ij,ij->i", self.body_angmom, self.body_omega)))
        return et, er

    _BODY_FIELDS = ("body_pos", "body_vel", "body_principal_to_world", "body_principal_to_template",
                    "body_angmom", "body_omega", "body_mass", "body_inertia", "body_imin",
                    "body_template", "body_count", "body_fixed", "body_force", "body_torque",
                    "body_disp2", "body_id")
    _SPHERE_FIELDS = ("sphere_body", "sphere_material", "sphere_local", "sphere_radius",
                      "sphere_pos", "sphere_vel", "sphere_arm", "sphere_ref")

    def remove_bodies(self, index):
        """Delete bodies ``index`` (and their spheres); returns old sphere index per new one."""
        keep = np.ones(self.n_bodies, bool)
        keep[np.asarray(index, dtype=np.int64)] = False
        skeep = keep[self.sphere_body]
        old_sphere = np.nonzero(skeep)[0]
        self._take(keep, old_sphere, np.cumsum(keep) - 1)
        return old_sphere

    def _take(self, body_rows, sphere_rows, new_body):
        """Keep/reorder body rows and sphere rows; new_body maps old -> new body index."""
        for name in self._BODY_FIELDS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[body_rows]))
        for name in self._SPHERE_FIELDS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[sphere_rows]))
        self.sphere_body = np.ascontiguousarray(new_body[self.sphere_body])
        self.body_first = np.concatenate([[0], np.cumsum(self.body_count)[:-1]]).astype(np.int64)

    def permute_bodies(self, order):
        """Reorder the bodies: new body k is old body ``order[k]`` (a permutation).

        Spheres follow their bodies (still contiguous per body). Returns the old sphere
        index of each new sphere (for carrying the contact history)."""
        order = np.asarray(order, dtype=np.int64)
        if order.shape != (self.n_bodies,) or not np.array_equal(np.sort(order),
                                                                 np.arange(self.n_bodies)):
            raise ValueError("order must be a permutation of the body indices")
        first, count = self.body_first[order], self.body_count[order]
        old_sphere = (np.repeat(first - np.concatenate([[0], np.cumsum(count)[:-1]]), count)
                      + np.arange(int(count.sum()), dtype=np.int64))
        new_body = np.empty(self.n_bodies, np.int64)
        new_body[order] = np.arange(self.n_bodies)
        self._take(order, old_sphere, new_body)
        return old_sphere

    def index_of(self, body_id):
        """Current indices of the bodies with stable ids ``body_id`` (KeyError if gone)."""
        ids = np.atleast_1d(np.asarray(body_id, dtype=np.int64))
        where = {int(b): k for k, b in enumerate(self.body_id)}
        try:
            out = np.array([where[int(b)] for b in ids], dtype=np.int64)
        except KeyError as exc:
            raise KeyError(f"no body with id {exc.args[0]} (removed?)") from None
        return out if np.ndim(body_id) else int(out[0])

    def _append(self, name, values):
        setattr(self, name, np.ascontiguousarray(np.concatenate([getattr(self, name), values])))

    def add_bodies(self, templates, template_ids, positions, quats, velocities, omegas,
                   fixed=None):
        """Append bodies (template-frame quats, world omegas); returns their indices."""
        template_ids = np.asarray(template_ids, dtype=np.int64).reshape(-1)
        n = len(template_ids)
        positions = np.asarray(positions, dtype=np.float64).reshape(n, 3)
        quats = np.asarray(quats, dtype=np.float64).reshape(n, 4)
        quats = quats / np.linalg.norm(quats, axis=1, keepdims=True)
        velocities = np.asarray(velocities, dtype=np.float64).reshape(n, 3)
        omegas = np.asarray(omegas, dtype=np.float64).reshape(n, 3)
        fixed = np.zeros(n, np.int8) if fixed is None else np.asarray(fixed, np.int8)
        nb0 = self.n_bodies
        ns0 = self.n_spheres
        pq = np.array([templates[t].principal_to_template for t in template_ids]).reshape(n, 4)
        qint = quat_mul(quats, pq)
        mass = np.array([templates[t].mass for t in template_ids])
        inertia = np.array([templates[t].inertia for t in template_ids]).reshape(n, 3)
        counts = np.array([len(templates[t].radii) for t in template_ids], np.int64)
        first = ns0 + np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        angmom = np.empty((n, 3))
        for k in range(n):
            r = quat_to_matrix(qint[k])
            angmom[k] = r @ (inertia[k] * (r.T @ omegas[k]))
        self._append("body_pos", positions)
        self._append("body_vel", velocities)
        self._append("body_principal_to_world", qint)
        self._append("body_principal_to_template", pq)
        self._append("body_angmom", angmom)
        self._append("body_omega", omegas)
        self._append("body_mass", mass)
        self._append("body_inertia", inertia)
        self._append("body_imin", inertia.min(axis=1))
        self._append("body_template", template_ids)
        self._append("body_first", first)
        self._append("body_count", counts)
        self._append("body_fixed", fixed)
        self._append("body_force", np.zeros((n, 3)))
        self._append("body_torque", np.zeros((n, 3)))
        self._append("body_disp2", np.zeros(n))
        self._append("body_id", np.arange(self._next_id, self._next_id + n, dtype=np.int64))
        self._next_id += n
        sb, sm, sl, sr = [], [], [], []
        for k, t in enumerate(template_ids):
            tp = templates[t]
            m = len(tp.radii)
            sb.append(np.full(m, nb0 + k, np.int64))
            sm.append(np.full(m, tp.material, np.int32))
            sl.append(tp.local)
            sr.append(tp.radii)
        sl = np.concatenate(sl) if n else np.zeros((0, 3))
        self._append("sphere_body", np.concatenate(sb) if n else np.zeros(0, np.int64))
        self._append("sphere_material", np.concatenate(sm) if n else np.zeros(0, np.int32))
        self._append("sphere_local", sl)
        self._append("sphere_radius", np.concatenate(sr) if n else np.zeros(0))
        # world positions now (the kernels refresh them every step)
        pos = np.empty((len(sl), 3))
        vel = np.empty((len(sl), 3))
        row = 0
        for k in range(n):
            r = quat_to_matrix(qint[k])
            m = counts[k]
            arm = sl[row:row + m] @ r.T
            pos[row:row + m] = positions[k] + arm
            vel[row:row + m] = velocities[k] + np.cross(omegas[k], arm)
            row += m
        self._append("sphere_pos", pos)
        self._append("sphere_vel", vel)
        self._append("sphere_arm", pos - np.repeat(positions, counts, axis=0) if n else pos)
        self._append("sphere_ref", np.full_like(pos, np.inf))
        return np.arange(nb0, nb0 + n)
