"""Shared set-up of the virtual tests: the system a test simulates (a study's particle,
materials and pairs, with a run's overrides), the builder made from it, the bench-test
bodies, the description every result carries, progress lines.

Only this module and the test modules talk to the engine (``demcal.dem``)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict, replace

import numpy as np

from demcal.errors import InputError, check_range

SHAPES = ("sphere", "grain", "triad")


def resolve_system(system=None, shear_modulus: float | None = None, pairs: Mapping | None = None,
                   where: str = "pairs"):
    """The system a test simulates: ``system`` (default: the shipped wheat study's,
    :func:`demcal.system.default_system`) with the particle's shear modulus [Pa] and
    the pair overrides (``{"PAIR.PROPERTY": value}``, pairs in either order; unknown
    ones are named as ``where`` with the valid ones) applied."""
    from demcal.system import System, default_system

    if system is None:
        system = default_system()
    elif not isinstance(system, System):
        raise InputError("system", f"expected a demcal.system.System, got "
                         f"{type(system).__name__}")
    return system.with_shear_modulus(shear_modulus).with_pairs(pairs, where)


def check_shape(shape: str, allowed=SHAPES) -> str:
    if shape not in allowed:
        raise InputError("shape", f"unknown shape {shape!r}; valid: {', '.join(allowed)}")
    return shape


def new_builder(system, rolling_model="standard", domain=None, **kw):
    """A :class:`demcal.dem.ModelBuilder` with every material of ``system`` (a resolved
    :class:`demcal.system.System`, :func:`resolve_system`) and its pair table set."""
    from demcal.dem import Material, ModelBuilder

    b = ModelBuilder(rolling_model=rolling_model, domain=domain, **kw)
    for name, m in system.materials.items():
        b.add_material(Material(name, shear_modulus=m.shear_modulus,
                                poisson_ratio=m.poisson_ratio, density=m.density))
    for pair, props in system.pairs.items():
        a, c = pair.split("-")
        b.set_pair(a, c, **props)
    return b


def sample_grains(grain, seed: int, n_templates: int = 16) -> list:
    """The grains a poured bed is made of: ``n_templates`` sizes drawn from the grain's
    measured size distribution with ``seed`` (:meth:`demcal.grain.GrainModel.sample`),
    or the grain itself when it has no spread."""
    rng = np.random.default_rng(seed)
    return grain.sample(rng, n_templates) if grain.size_sd is not None else [grain]


def grains_to_fill(volume: float, grain, packing: float, overfill: float) -> int:
    """Grains to pour into ``volume`` [m^3]: the volume at ``packing`` over the grain's
    (union) volume, ``overfill`` times (the excess is struck off) [-]."""
    return int(math.ceil(overfill * packing * volume / float(grain.union_volume())))


def add_pour(b, system, grains, lo, hi, n_grains: int, t_fill: float, seed: int):
    """Pour ``n_grains`` of ``grains`` (one template each) into a bed: a factory over the
    box ``lo``..``hi`` [m] creating them at a steady rate over ``t_fill`` [s], falling at
    0.5 m/s, seeded with ``seed``. The pour of the leveling test and the shear box."""
    from demcal.dem.factory import BoxRegion, Factory

    tids = [b.add_template(g.centres, g.radii, system.particle) for g in grains]
    b.add_factory(Factory(BoxRegion(lo, hi), rate=n_grains / t_fill, total=n_grains,
                          templates=tids, velocity=(0.0, 0.0, -0.5), seed=seed,
                          interval=0.005))
    return tids


def add_wall_material(b, system, name: str, like: str, static_friction: float = 0.0,
                      rolling_friction: float = 0.0, restitution: float | None = None) -> str:
    """Add a wall material ``name`` of ``like``'s elasticity and density to the builder
    (not to the system) and its pair with the particle: the given friction, and the
    restitution of ``like``'s pair with the particle unless given. The leveling test's
    frictionless side walls (friction 0) and the shear box's rough platens."""
    from demcal.dem import Material

    m = system.materials[like]
    b.add_material(Material(name, shear_modulus=m.shear_modulus,
                            poisson_ratio=m.poisson_ratio, density=m.density))
    if restitution is None:
        restitution = system.pairs[system.pair_with(like, "material")]["restitution"]
    b.set_pair(system.particle, name, restitution=restitution,
               static_friction=static_friction, rolling_friction=rolling_friction)
    return name


def described(system, grains=None, body: str | None = None) -> dict:
    """What every result says was simulated: ``particle`` (its name, sphere count, mean
    sizes, volume and mass over ``grains``; ``body``: a bench test's body shape, when it
    is not the grain itself) and ``materials`` (as simulated)."""
    particle = system.describe_particle(grains)
    if body is not None:
        particle["body"] = body
    return {"particle": particle, "materials": system.materials_dict()}


def equivalent_sphere_radius(grain) -> float:
    """Radius of the sphere of the grain's (union) volume [m]: the single-sphere stand-in
    of the bench tests' verification runs."""
    if grain.n_spheres == 1:  # a sphere already: its own radius, not a quadrature's
        return float(grain.radii[0])
    return float((3.0 * grain.union_volume() / (4.0 * math.pi)) ** (1.0 / 3.0))


def triad(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Three equal touching spheres in a flat triangle (body frame, z up): a body that
    cannot roll on a plane, the verification body of the slip test."""
    a = np.radians([90.0, 210.0, 330.0])
    d = 2.0 * radius / math.sqrt(3.0)  # centre-to-centroid distance of touching spheres
    c = np.column_stack([d * np.cos(a), d * np.sin(a), np.zeros(3)])
    return c, np.full(3, radius)


def body_model(shape: str, grain):
    """The bench-test body as a :class:`demcal.grain.GrainModel`: ``grain`` the system's
    grain itself, ``sphere`` its equal-volume sphere, ``triad`` three spheres of that
    radius / 3^(1/3) (the same total volume; flat, non-rolling)."""
    from demcal.grain import GrainModel

    if shape == "grain":
        return grain
    r = equivalent_sphere_radius(grain)
    if shape == "sphere":
        return GrainModel.sphere(2.0 * r)
    if shape == "triad":
        return GrainModel.clump(*triad(r / 3.0 ** (1.0 / 3.0)))  # same total sphere volume
    raise InputError("shape", f"unknown shape {shape!r}; valid: {', '.join(SHAPES)}")


class Progress:
    """Progress lines on stderr (never stdout): simulated time, grains inserted, kinetic
    energy. ``sink``: None = silent, True = stderr, or a callable(dict)."""

    def __init__(self, sink, label: str, every_s: float = 2.0):
        self.sink = sink
        self.label = label
        self.every = every_s
        self.t0 = time.perf_counter()
        self.last = -math.inf

    def __call__(self, info: dict, force: bool = False):
        if not self.sink:
            return
        now = time.perf_counter()
        if not force and now - self.last < self.every:
            return
        self.last = now
        info = dict(info, wall_s=now - self.t0, test=self.label)
        if callable(self.sink):
            self.sink(info)
            return
        parts = [f"t={info.get('t', 0.0):.3f} s"]
        if "n_bodies" in info:
            parts.append(f"grains={info['n_bodies']}")
        if "kinetic" in info:
            parts.append(f"KE={info['kinetic']:.3e} J")
        for k in ("angle_deg", "note"):
            if k in info:
                parts.append(f"{k}={info[k]}")
        parts.append(f"wall={info['wall_s']:.0f} s")
        print(f"[{self.label}] " + "  ".join(parts), file=sys.stderr, flush=True)


def kinetic_energy(sim) -> float:
    d = sim.diagnostics()
    return float(d.get("kinetic_translational", 0.0) + d.get("kinetic_rotational", 0.0))


class MmApparatus:
    """What a frozen dataclass apparatus whose lengths a study file and the command line
    give in mm shares (the shear box, the leveling test): a field's spelling in an error,
    the range check in the user's units, and the study file's table both ways.

    A subclass sets ``LENGTH_FIELDS`` (fields in m, ``NAME_mm`` in a table, values in mm)
    and ``TEXT_FIELDS`` (fields that are names); every other field is a number."""

    LENGTH_FIELDS: tuple = ()
    TEXT_FIELDS: tuple = ()

    @staticmethod
    def to_metres(mm: float) -> float:
        """A length [m] from mm: the study table's and the command line's conversion."""
        return mm / 1e3

    def label(self, attr: str, prefix: str = "", mm: bool = False, cli: bool = False) -> str:
        """``prefix`` + the field's name (``_mm`` when ``mm`` or ``cli``), or its flag
        (``--box-length-mm``) when ``cli``."""
        name = f"{attr}_mm" if (mm or cli) and attr in self.LENGTH_FIELDS else attr
        return "--" + name.replace("_", "-") if cli else f"{prefix}{name}"

    def check_field(self, attr: str, lo=None, hi=None, prefix: str = "", mm: bool = False,
                    cli: bool = False, **kw) -> float:
        """``check_range`` of one field with its range in m, the value, the range and the
        error in the user's units (mm for a length when ``mm`` or ``cli``)."""
        f = 1e3 if (mm or cli) and attr in self.LENGTH_FIELDS else 1.0
        v = getattr(self, attr)
        return check_range(self.label(attr, prefix, mm, cli),
                           v * f if isinstance(v, int | float) and not isinstance(v, bool)
                           else v, None if lo is None else lo * f,
                           None if hi is None else hi * f, finite=True, **kw) / f

    @classmethod
    def table_keys(cls) -> tuple:
        """The keys of the apparatus's study-file table (lengths ``NAME_mm``)."""
        return tuple(f"{k}_mm" if k in cls.LENGTH_FIELDS else k
                     for k in cls.__dataclass_fields__)

    @classmethod
    def from_table(cls, d: Mapping | None, where: str):
        """The apparatus of a study-file table (lengths in mm, every key optional: the
        defaults), checked; an unknown key, a name that is not a string, a number that is
        not finite or out of range is an InputError naming ``where.key``."""
        d = dict(d or {})
        keys = cls.table_keys()
        unknown = sorted(set(d) - set(keys))
        if unknown:
            raise InputError(f"{where}.{unknown[0]}", f"unknown field; valid: "
                             f"{', '.join(keys)}")
        kw = {}
        for k, v in d.items():
            f = f"{where}.{k}"
            name = k.removesuffix("_mm")
            if name in cls.TEXT_FIELDS:
                if not isinstance(v, str):
                    raise InputError(f, f"expected a name, got {v!r:.60}")
                kw[name] = v
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(f, f"expected a finite number, got {v!r:.60}")
            kw[name] = cls.to_metres(float(v)) if k.endswith("_mm") else float(v)
        return replace(cls(), **kw).checked(prefix=f"{where}.", mm=True)

    def to_table(self) -> dict:
        """The inverse of :meth:`from_table`: every key, lengths in mm."""
        return {f"{k}_mm" if k in self.LENGTH_FIELDS else k:
                1e3 * v if k in self.LENGTH_FIELDS else v for k, v in asdict(self).items()}
