"""ModelBuilder -> Model: the static description of a DEM simulation.

A builder collects materials, pair coefficients, body templates (rigid clumps of
spheres), initial bodies, walls and factories; :meth:`ModelBuilder.finalize` derives the
pair tables and the mass properties once and returns an immutable-by-convention
:class:`Model`. The changing data live in :class:`demcal.dem.state.State`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from demcal.dem import walls as _walls
from demcal.dem._laws import NORMAL_LAWS, ROLLING_LAWS
from demcal.dem.materials import Material, PairCoefficients, pair_tables
from demcal.dem.rotation import quat_from_matrix
from demcal.errors import InputError, check_range


def _vec(field_name, value, n=3):
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(field_name, f"expected {n} numbers, got {value!r}") from None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise InputError(field_name, f"expected {n} finite numbers, got {value!r}")
    return a


@dataclass
class Template:
    """A rigid clump of spheres, derived once by :meth:`ModelBuilder.finalize`.

    ``centres`` (n, 3) [m]: sphere centres in the *template* frame relative to the
    centre of mass; ``radii`` (n,) [m]; ``material`` int; ``mass`` [kg] of the union;
    ``inertia`` (3,) [kg m^2] principal moments; ``principal_to_template`` (4,): the
    rotation from the principal frame to the template frame; ``local`` (n, 3) centres in the
    principal frame (what the kernels use); ``com_offset`` (3,) centre of mass in the
    coordinates the user gave.
    """

    centres: np.ndarray
    radii: np.ndarray
    material: int
    mass: float
    inertia: np.ndarray
    principal_to_template: np.ndarray
    local: np.ndarray
    com_offset: np.ndarray


def make_template(centres, radii, material_index, density) -> Template:
    """Mass properties of the union of overlapping spheres, in its principal frame."""
    from demcal.dem.bodies import principal_frame, union_mass_properties

    c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if c.shape[0] == 0 or c.shape[0] != r.shape[0]:
        raise InputError("template", f"need n >= 1 centres and n radii, got {c.shape}, {r.shape}")
    for k, rk in enumerate(r):
        check_range(f"template.radii[{k}]", rk, 0.0, None, lo_open=True)
    if c.shape[0] == 1:
        mass = density * 4.0 / 3.0 * math.pi * r[0] ** 3
        com = c[0].copy()
        moments = np.full(3, 0.4 * mass * r[0] ** 2)
        axes = np.eye(3)
    else:
        mass, com, inertia = union_mass_properties(c, r, density)
        moments, axes = principal_frame(inertia)
        # a spherical top needs no frame; keep the template frame
        if np.allclose(moments, moments.mean(), rtol=1e-9):
            axes = np.eye(3)
    pq = np.asarray(quat_from_matrix(axes), dtype=np.float64)
    rel = c - com
    local = rel @ axes  # principal-frame coordinates: axes^T rel
    return Template(rel, r.copy(), int(material_index), float(mass), np.asarray(moments),
                    pq, np.ascontiguousarray(local), com)


@dataclass
class BodySpec:
    template: int
    position: np.ndarray
    quat: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    fixed: bool = False


@dataclass
class Model:
    """Static data of a simulation (see :class:`ModelBuilder`).

    Attributes: ``materials`` (list of Material), ``material_index`` (name -> int),
    ``tables`` (dict of (nm, nm) arrays: e_star [Pa], g_star [Pa], damp [-], mu_s,
    mu_r, e), ``templates`` (list of Template), ``bodies`` (initial BodySpec list),
    ``walls`` (WallArrays), ``factories``, ``gravity`` (3,) [m/s^2], ``rolling_model``
    (str), ``clip_normal_force`` (bool), ``rolling_damping`` (EPSD eta_r),
    ``domain`` ((3,), (3,)) or None, ``max_overlap_ratio``, ``on_leave``,
    ``contact_model`` (str, a key of ``_laws.NORMAL_LAWS``).
    """

    materials: list
    material_index: dict
    tables: dict
    templates: list
    bodies: list
    walls: object
    factories: list
    gravity: np.ndarray
    rolling_model: str
    clip_normal_force: bool
    rolling_damping: float
    domain: tuple | None
    max_overlap_ratio: float
    pairs: dict = field(default_factory=dict)
    on_leave: str = "stop"
    contact_model: str = "hertz_mindlin"

    @property
    def template_centres(self):
        """Per template: (n, 3) sphere centres [m] about the centre of mass, template frame."""
        return [t.centres for t in self.templates]

    @property
    def template_radii(self):
        return [t.radii for t in self.templates]

    def min_sphere_radius(self):
        return min(float(t.radii.min()) for t in self.templates) if self.templates else math.inf

    def rayleigh_time_step(self):
        """Smallest Rayleigh step over all template spheres [s] (inf without templates)."""
        from demcal.dem.timestep import rayleigh_time_step

        best = math.inf
        for t in self.templates:
            m = self.materials[t.material]
            best = min(best, rayleigh_time_step(float(t.radii.min()), m.density,
                                                m.shear_modulus, m.poisson_ratio))
        return best


class ModelBuilder:
    """Collects the parts of a simulation and finalises them into a :class:`Model`.

    Parameters
    ----------
    gravity : (3,) [m/s^2]
    rolling_model : "standard" (EDEM constant directional torque), "rvd" (type A on the
        relative rolling velocity, LIGGGHTS ``cdt``), "epsd" (type C spring-dashpot) or
        "none".
    domain : ((3,), (3,)) [m] or None. A body whose centre of mass leaves the box stops
        the simulation with a clear reason (None: only non-finite positions do).
    clip_normal_force : bool, default False. False (EDEM, LIGGGHTS default): the normal
        damping may pull at the end of a contact and a normal impact returns the input
        restitution exactly. True: the total normal force is clipped at zero (no
        attraction); the rebound is then livelier (input e = 0.2 gives about 0.32).
    rolling_damping : float, default 0.3: eta_r of the "epsd" model (viscous damping
        ratio of the rolling spring; Ai et al. 2011 use 0.3).
    max_overlap_ratio : float, default 0.25: overlap / radius above which the
        simulation stops (the time step or the stiffness is wrong). The overlap is the
        deepest the contact law's window reaches within the step, d + dt |v_n| / 2, so
        a step that would carry two surfaces through each other stops too.
    on_leave : "stop" (default: a body leaving the domain raises SimulationError) or
        "remove" (it is deleted, counted in ``sim.n_removed``; e.g. grains falling off
        a plate).
    contact_model : "hertz_mindlin" (default; the normal-tangential laws registered in
        ``demcal.dem._laws.NORMAL_LAWS``).
    """

    def __init__(self, gravity=(0.0, 0.0, -9.81), rolling_model="standard", domain=None,
                 clip_normal_force=False, rolling_damping=0.3, max_overlap_ratio=0.25,
                 on_leave="stop", contact_model="hertz_mindlin"):
        if rolling_model not in ROLLING_LAWS:
            raise InputError("rolling_model", f"expected one of {sorted(ROLLING_LAWS)}, "
                             f"got {rolling_model!r}")
        if contact_model not in NORMAL_LAWS:
            raise InputError("contact_model", f"expected one of {sorted(NORMAL_LAWS)}, "
                             f"got {contact_model!r}")
        self.contact_model = contact_model
        self.gravity = _vec("gravity", gravity)
        self.rolling_model = rolling_model
        if domain is not None:
            lo = _vec("domain[0]", domain[0])
            hi = _vec("domain[1]", domain[1])
            if not np.all(hi > lo):
                raise InputError("domain", "need domain[1] > domain[0] on every axis")
            domain = (lo, hi)
        self.domain = domain
        self.clip_normal_force = bool(clip_normal_force)
        self.rolling_damping = check_range("rolling_damping", rolling_damping, 0.0)
        self.max_overlap_ratio = check_range("max_overlap_ratio", max_overlap_ratio, 0.0, 1.0,
                                             lo_open=True)
        if on_leave not in ("stop", "remove"):
            raise InputError("on_leave", f"expected 'stop' or 'remove', got {on_leave!r}")
        self.on_leave = on_leave
        self.materials: list[Material] = []
        self.material_index: dict[str, int] = {}
        self.pairs: dict[tuple[int, int], PairCoefficients] = {}
        self._templates: list[tuple] = []
        self.bodies: list[BodySpec] = []
        self.walls: list = []
        self.factories: list = []

    # --- parts -------------------------------------------------------------------------
    def add_material(self, material: Material) -> int:
        """Register a :class:`Material`; returns its index."""
        if not isinstance(material, Material):
            raise InputError("material", f"expected a demcal.dem.Material, got {material!r}")
        if material.name in self.material_index:
            raise InputError("material.name", f"{material.name!r} is already defined")
        self.material_index[material.name] = len(self.materials)
        self.materials.append(material)
        return self.material_index[material.name]

    def _mat(self, name, field_name="material") -> int:
        if isinstance(name, int | np.integer) and 0 <= int(name) < len(self.materials):
            return int(name)
        if name not in self.material_index:
            raise InputError(field_name, f"unknown material {name!r}; known: "
                             f"{sorted(self.material_index)}")
        return self.material_index[name]

    def set_pair(self, a, b, restitution=0.5, static_friction=0.5, rolling_friction=0.0):
        """Contact coefficients of the material pair (a, b) (symmetric)."""
        ia, ib = self._mat(a, "pair"), self._mat(b, "pair")
        name = f"{self.materials[ia].name}-{self.materials[ib].name}"
        pc = PairCoefficients(restitution, static_friction, rolling_friction).checked(name)
        self.pairs[(ia, ib)] = pc
        self.pairs[(ib, ia)] = pc
        return pc

    def add_template(self, sphere_centres, sphere_radii, material) -> int:
        """A rigid clump of spheres (body-frame centres [m], radii [m]); returns its id.

        The radii are checked here (> 0); mass properties are derived at finalize.
        """
        c = np.asarray(sphere_centres, dtype=np.float64).reshape(-1, 3)
        r = np.atleast_1d(np.asarray(sphere_radii, dtype=np.float64))
        if c.shape[0] != r.shape[0] or c.shape[0] == 0:
            raise InputError("sphere_radii", f"need one radius per centre, got {r.shape[0]} "
                             f"radii for {c.shape[0]} centres")
        for k, rk in enumerate(r):
            check_range(f"sphere_radii[{k}]", rk, 0.0, None, lo_open=True)
        self._templates.append((c, r, self._mat(material)))
        return len(self._templates) - 1

    def add_sphere_template(self, radius, material) -> int:
        """A single sphere of ``radius`` [m]."""
        return self.add_template([[0.0, 0.0, 0.0]], [radius], material)

    def add_body(self, template, position, quat=(1.0, 0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
                 omega=(0.0, 0.0, 0.0), fixed=False) -> int:
        """A body of ``template`` with its centre of mass at ``position`` [m].

        ``quat`` (w, x, y, z) orients the template frame; ``velocity`` [m/s] of the centre
        of mass, ``omega`` [rad/s] (world frame). ``fixed`` bodies never move.
        """
        if not 0 <= int(template) < len(self._templates):
            raise InputError("template", f"unknown template id {template!r}")
        q = _vec("quat", quat, 4)
        nq = np.linalg.norm(q)
        if nq < 1e-12:
            raise InputError("quat", "must be a non-zero quaternion")
        self.bodies.append(BodySpec(int(template), _vec("position", position), q / nq,
                                    _vec("velocity", velocity), _vec("omega", omega),
                                    bool(fixed)))
        return len(self.bodies) - 1

    def add_wall(self, wall, material=None) -> int:
        """A wall primitive of :mod:`demcal.dem.walls`; returns its group index."""
        if not isinstance(wall, _walls.Wall):
            raise InputError("wall", f"expected a demcal.dem.walls object, got {wall!r}")
        mat = material if material is not None else wall.material
        if mat is None:
            raise InputError("wall.material", "give the wall a material")
        self.walls.append((wall, self._mat(mat, "wall.material")))
        return len(self.walls) - 1

    def add_factory(self, factory):
        """A particle factory (see :mod:`demcal.dem.factory`), run between chunks."""
        self.factories.append(factory)
        return len(self.factories) - 1

    # --- finalize ---------------------------------------------------------------------
    def finalize(self) -> Model:
        """Derive pair tables and template mass properties; returns the :class:`Model`."""
        if not self.materials:
            raise InputError("materials", "add at least one material")
        tables = pair_tables(self.materials, self.pairs)
        templates = [
            make_template(c, r, m, self.materials[m].density) for (c, r, m) in self._templates
        ]
        wa = _walls.compile_walls([w for w, _ in self.walls], [m for _, m in self.walls])
        return Model(
            materials=list(self.materials),
            material_index=dict(self.material_index),
            tables=tables,
            templates=templates,
            bodies=list(self.bodies),
            walls=wa,
            factories=list(self.factories),
            gravity=self.gravity.copy(),
            rolling_model=self.rolling_model,
            clip_normal_force=self.clip_normal_force,
            rolling_damping=self.rolling_damping,
            domain=self.domain,
            max_overlap_ratio=self.max_overlap_ratio,
            pairs=dict(self.pairs),
            on_leave=self.on_leave,
            contact_model=self.contact_model,
        )
