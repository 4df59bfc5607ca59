"""The virtual angle-of-repose test (funnel method), in one call.

A simulation is a state plus scheduled operations: the builder places a conical
steel funnel over a base (an open square plate, or a disc that the grains overflow), a
factory at the funnel's large opening creates grains at a rate up to a total, the pile
forms on the base, and the run ends at ``t_end`` (default: 1.4 s after the last grain
is due; the study: 2.0 s) or, with ``settle="energy"``, as soon as every grain has
been created and the mean kinetic energy per grain has fallen below ``ke_per_grain``
(the kinetic-energy gate). The angle is then measured from the final state by
:func:`demcal.imaging.pile.pile_angle` (a pure function of the sphere positions and
the plate plane): the side-view flank angle, the straight flank of the pile's outline
between the rounded apex and the toe, over 8 camera directions; what the study's
physical method (a camera level with the platform) and a person read from the pile.

Default geometry (:class:`FunnelGeometry`; the study did not publish its apparatus):
conical funnel with a 20 mm outlet 50 mm above the plate and an 80 mm top 150 mm
above it; a factory filling a cylinder of 90 % of the top radius, 15 mm tall, just
above the top opening, creating 1000 grains/s up to 600 (done at 0.6 s), inserted at
0.5 m/s downward with random orientations; a 200 x 200 mm plate of steel or rubber;
a catch plane 50 mm under the plate for grains that leave it.

The grains, materials and pairs are a :class:`demcal.system.System` (a study file's
particle; by default the shipped wheat 2025 study's 7-sphere grain, wheat at the reduced
simulation shear modulus of 1e7 Pa, on steel or rubber), with per-grain sizes drawn from
the grain's size distributions (``n_templates`` distinct grains drawn with the run's
seed). ``filling`` refits a tri-axial grain (``planar``, ``axial``, ``tapered``).

:func:`run_repose` is a module-level function of plain arguments, so a process pool or
Dask can pickle it; for a given seed it is deterministic (the engine's serial kernels
and seeded generators).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from demcal.errors import InputError, check_range
from demcal.virtual._common import (
    Progress,
    described,
    kinetic_energy,
    new_builder,
    resolve_system,
)

SETTLE_MODES = ("time", "energy")
ROLLING_MODELS = ("standard", "rvd", "epsd", "none")


BASES = ("plate", "disc")
#: FunnelGeometry fields that are lengths [m] (given in mm in study files and on the CLI)
LENGTH_FIELDS = ("outlet_diameter", "outlet_height", "top_diameter", "top_height",
                 "plate_size", "base_diameter", "factory_height")


@dataclass(frozen=True)
class FunnelGeometry:
    """The apparatus of the funnel test [m, s, bodies/s] (module docstring).

    ``outlet_diameter``/``outlet_height``: the small opening and its height above the
    base; ``top_diameter``/``top_height``: the large opening; ``base``: ``"plate"``, an
    open square plate of ``plate_size`` (x, y) full sizes on which the pile spreads
    freely, or ``"disc"``, a round base of ``base_diameter`` that the grains overflow (the
    fixed-base methods, e.g. GB/T 16913's 80 mm plate): what falls off lands on the catch
    plane 50 mm below and is not measured; ``factory_height``: height of the factory's
    cylinder above the top; ``factory_fill``: its radius as a fraction of the top
    radius; ``insert_speed``: downward speed of created grains [m/s]; ``rate``,
    ``total``: creation rate and count; ``funnel_material``.
    """

    outlet_diameter: float = 0.020
    outlet_height: float = 0.050
    top_diameter: float = 0.080
    top_height: float = 0.150
    plate_size: tuple[float, float] = (0.200, 0.200)
    factory_height: float = 0.015
    factory_fill: float = 0.90
    insert_speed: float = 0.5
    rate: float = 1000.0
    total: int = 600
    funnel_material: str = "steel"
    base: str = "plate"
    base_diameter: float = 0.080

    def checked(self, prefix: str = "", mm: bool = False, cli: bool = False) -> FunnelGeometry:
        """Self, after checking every field; an error names the field and its accepted
        range as the user spelled it: ``prefix`` + name, with ``_mm`` and values in mm
        when ``mm`` (a study file), or as the command-line option when ``cli``
        (``--outlet-diameter-mm``, ``--grains``)."""

        def label(attr, index=None):
            name = f"{attr}_mm" if (mm or cli) and attr in LENGTH_FIELDS else attr
            if index is not None and not cli:
                name = f"{name}[{index}]"
            if cli:
                return "--" + {"total": "grains"}.get(name, name).replace("_", "-")
            return f"{prefix}{name}"

        def chk(attr, value, lo=None, hi=None, index=None, **kw):
            f = 1e3 if (mm or cli) and attr in LENGTH_FIELDS else 1.0
            name = label(attr, index)
            lo = None if lo is None else lo * f
            hi = None if hi is None else hi * f
            return check_range(name, value * f if isinstance(value, (int, float)) else value,
                               lo, hi, finite=True, **kw) / f

        # the grain's own limit: check_outlet (the grain is not known here)
        chk("outlet_diameter", self.outlet_diameter, 0.001, 0.5)
        chk("top_diameter", self.top_diameter, self.outlet_diameter, 0.5, lo_open=True)
        chk("outlet_height", self.outlet_height, 0.01, 1.0)
        chk("top_height", self.top_height, self.outlet_height, 1.0, lo_open=True)
        if self.base not in BASES:
            raise InputError(label("base"), f"unknown base {self.base!r}; valid: "
                             f"{', '.join(BASES)}")
        if len(tuple(self.plate_size)) != 2:
            raise InputError(label("plate_size"),
                             f"expected two sizes (x, y), got {self.plate_size!r}")
        for i, v in enumerate(self.plate_size):
            chk("plate_size", v, 0.02, 1.0, index=i)
        chk("base_diameter", self.base_diameter, 0.02, 1.0)
        chk("factory_height", self.factory_height, 0.0, 0.1, lo_open=True)
        chk("factory_fill", self.factory_fill, 0.0, 1.0, lo_open=True)
        chk("insert_speed", self.insert_speed, 0.0, 10.0)
        chk("rate", self.rate, 0.0, 1e5, lo_open=True)
        if int(check_range(label("total"), self.total, 1, 100000)) != self.total:
            raise InputError(label("total"), f"expected a whole number, got {self.total!r}")
        if not isinstance(self.funnel_material, str) or not self.funnel_material:
            raise InputError(label("funnel_material"), "expected a material's name")
        return self

    @property
    def base_reach(self) -> float:
        """Half-width of the base [m]: the largest distance from the axis a measured
        grain may lie at (half the plate's smaller side, or the disc's radius)."""
        if self.base == "disc":
            return 0.5 * self.base_diameter
        return 0.5 * min(self.plate_size)


#: the keys of an apparatus table (study file ``[virtual_test.apparatus]``), lengths in mm
APPARATUS_KEYS = ("outlet_diameter_mm", "outlet_height_mm", "top_diameter_mm",
                  "top_height_mm", "base", "plate_size_mm", "base_diameter_mm",
                  "factory_height_mm", "factory_fill", "insert_speed", "rate",
                  "funnel_material")


def apparatus_from_dict(d: dict | None, where: str = "apparatus") -> FunnelGeometry:
    """The apparatus of a study file's ``[virtual_test.apparatus]`` table (lengths in mm,
    keys :data:`APPARATUS_KEYS`, each optional: the defaults of :class:`FunnelGeometry`),
    checked; an unknown key or a value out of range is an InputError naming
    ``where.key``."""
    from dataclasses import replace

    d = dict(d or {})
    unknown = sorted(set(d) - set(APPARATUS_KEYS))
    if unknown:
        raise InputError(f"{where}.{unknown[0]}", "unknown apparatus field; valid: "
                         f"{', '.join(APPARATUS_KEYS)}")
    def number(field, v):
        # type and finiteness here; the ranges in FunnelGeometry.checked
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(field, f"expected a number, got {v!r:.60}")
        if not math.isfinite(v):
            raise InputError(field, f"expected a finite number, got {v}")
        return float(v)

    kw = {}
    for k, v in d.items():
        name = k[:-3] if k.endswith("_mm") else k
        f = f"{where}.{k}"
        if k == "plate_size_mm":
            vals = v if isinstance(v, list) else [v, v]
            if len(vals) != 2:
                raise InputError(f, f"expected a size or [x, y], got {v!r:.60}")
            kw[name] = tuple(number(f"{f}[{i}]", x) * 1e-3 for i, x in enumerate(vals))
        elif k.endswith("_mm"):
            kw[name] = number(f, v) * 1e-3
        elif k in ("base", "funnel_material"):
            if not isinstance(v, str):
                raise InputError(f, f"expected a name, got {v!r:.60}")
            kw[name] = v
        else:
            kw[name] = number(f, v)
    return replace(FunnelGeometry(), **kw).checked(prefix=f"{where}.", mm=True)


def apparatus_to_dict(geo: FunnelGeometry) -> dict:
    """The inverse of :func:`apparatus_from_dict` (every key, lengths in mm)."""
    return {"outlet_diameter_mm": 1e3 * geo.outlet_diameter,
            "outlet_height_mm": 1e3 * geo.outlet_height,
            "top_diameter_mm": 1e3 * geo.top_diameter, "top_height_mm": 1e3 * geo.top_height,
            "base": geo.base, "plate_size_mm": [1e3 * x for x in geo.plate_size],
            "base_diameter_mm": 1e3 * geo.base_diameter,
            "factory_height_mm": 1e3 * geo.factory_height, "factory_fill": geo.factory_fill,
            "insert_speed": geo.insert_speed, "rate": geo.rate,
            "funnel_material": geo.funnel_material}


def load_apparatus(path: str, where: str = "--apparatus") -> dict:
    """The apparatus table of a TOML file, checked, every key filled in (lengths in mm):
    a study file's ``[virtual_test.apparatus]`` or a file's own ``[apparatus]`` table.
    An unreadable file, a missing table or a bad value is an InputError naming ``where``
    (and the field)."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise InputError(where, f"cannot read {path!r}: {exc}") from None
    app = doc.get("apparatus", doc.get("virtual_test", {}).get("apparatus"))
    if not isinstance(app, dict):
        raise InputError(where, f"{path!r} has no [apparatus] or [virtual_test.apparatus] "
                         "table")
    return apparatus_to_dict(apparatus_from_dict(app, "apparatus"))


#: options of :func:`run_repose` a study file may set (``[virtual_test.options]``)
OPTION_KEYS = ("settle", "t_end", "ke_per_grain", "dt", "dt_fraction", "n_templates",
               "rolling_model", "filling", "chunk", "threads")


def check_options(options: dict | None, where: str = "options") -> dict:
    """Check the keyword options of :func:`run_repose` given in a study file before any
    simulation runs: an unknown key or a value out of range is an InputError naming
    ``where.key`` and what is accepted. Returns a copy."""
    from demcal.system import FILLINGS

    out = dict(options or {})
    for k, v in out.items():
        f = f"{where}.{k}"
        if k not in OPTION_KEYS:
            raise InputError(f, f"not an option of this virtual test; accepted: "
                             f"{', '.join(OPTION_KEYS)}")
        choices = {"settle": SETTLE_MODES, "rolling_model": ROLLING_MODELS,
                   "filling": FILLINGS}.get(k)
        if choices is not None:
            if v not in choices:
                raise InputError(f, f"expected one of {', '.join(choices)}, got {v!r:.60}")
        elif k in ("n_templates", "threads"):
            if isinstance(v, bool) or not isinstance(v, int):
                raise InputError(f, f"expected an integer, got {v!r:.60}")
            check_range(f, v, 1, 1000, finite=True)
        else:
            hi = {"t_end": 100.0, "ke_per_grain": 1e-3, "dt": 1e-3, "dt_fraction": 0.4,
                  "chunk": 1.0}[k]
            if isinstance(v, bool):
                raise InputError(f, f"expected a number, got {v!r}")
            check_range(f, v, 0.0, hi, lo_open=True, finite=True)
    return out


@dataclass
class ReposeResult:
    """Outcome of one virtual funnel test.

    ``angle_of_repose_deg``/``angle_sd_deg``: the side-view flank angle, mean and SD over
    the flanks of 8 camera views (:func:`demcal.imaging.pile.pile_angle`) [deg];
    ``silhouette_angle_deg``: the single camera view looking along +y [deg];
    ``slice_angle_deg``, ``area_angle_deg``, ``footprint_angle_deg``: the other
    estimators of pile_angle (azimuthal slices, equal-area cone, cone through the
    footprint) [deg]; ``n_grains``: grains created; ``n_on_plate``: grains on the base
    below the outlet at the end; ``simulated_s`` [s]; ``wall_s``: wall-clock time of the
    run [s]; ``settled``: the kinetic-energy gate was met (or the final kinetic energy
    is below it, in ``"time"`` mode); ``kinetic_energy_j`` at the end [J]; ``filling``:
    the grain's sphere filling (or its kind's layout: ``sphere``, ``clump``);
    ``particle``: what was simulated (name, spheres per grain, mean sizes [mm], volume
    [mm3] and mass [g] over the grains drawn); ``materials``: shear modulus, Poisson's
    ratio and density of each material as simulated; ``note``: why the angles are NaN,
    if they are (no pile formed).

    ``bulk_density_kg_m3`` and ``packing_fraction`` [-]: of the pile's core, every
    point at least two grain thicknesses from the plate and from the pile's surface,
    by the volume of grain inside it (:func:`demcal.virtual.packing.core_packing`);
    ``core``: that region's volume, margin, height and reach (NaN and a note when the
    pile is too low for a core).
    """

    angle_of_repose_deg: float
    angle_sd_deg: float
    silhouette_angle_deg: float
    n_grains: int
    simulated_s: float
    wall_s: float
    plate: str = "steel"
    seed: int = 0
    settle: str = "time"
    settled: bool = False
    kinetic_energy_j: float = float("nan")
    n_on_plate: int = 0
    pile_height_mm: float = float("nan")
    slice_angle_deg: float = float("nan")
    area_angle_deg: float = float("nan")
    footprint_angle_deg: float = float("nan")
    bulk_density_kg_m3: float = float("nan")
    packing_fraction: float = float("nan")
    core: dict = field(default_factory=dict)
    flank_angles_deg: list[float] = field(default_factory=list)
    silhouette_flank_angles_deg: list[float] = field(default_factory=list)
    shear_modulus: float = float("nan")
    dt_s: float = float("nan")
    rolling_model: str = "standard"
    filling: str = "planar"
    pairs: dict = field(default_factory=dict)
    particle: dict = field(default_factory=dict)
    materials: dict = field(default_factory=dict)
    geometry: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)
    note: str = ""

    def to_dict(self) -> dict:
        """Every field (the final arrays go to ``state_file``, not here)."""
        return asdict(self)


def build_repose_model(plate="steel", n_grains=600, seed=0, pairs=None, shear_modulus=None,
                       geometry: FunnelGeometry | None = None, n_templates=16, system=None,
                       rolling_model="standard", filling=None):
    """The model of the funnel test (builder finalised): ``(model, system, grains)``, the
    system as simulated (:func:`demcal.virtual._common.resolve_system`) and the grains
    drawn. ``filling`` refits the system's tri-axial grain (:meth:`GrainSpec.model`)."""
    from demcal.dem import walls
    from demcal.dem.factory import CylinderRegion, Factory

    geo = (geometry or FunnelGeometry()).checked()
    sys_ = resolve_system(system, shear_modulus, pairs)
    sys_.pair_with(plate, "plate")
    sys_.pair_with(geo.funnel_material, "funnel_material")
    n_grains = int(check_range("n_grains", n_grains, 1))
    base = sys_.grain if filling is None else sys_.grain_spec.model(filling)
    check_outlet(geo, base)
    # grains that leave the plate land on the catch plane and may roll far on it (single
    # spheres roll for metres): one that rolls out of the domain is no part of the pile
    # and is removed (the check runs between compiled chunks: no kernel changes)
    half = max(geo.plate_size) / 2 + 1.0
    domain = ((-half, -half, -0.1), (half, half, geo.top_height + geo.factory_height + 0.05))
    b = new_builder(sys_, rolling_model=rolling_model, domain=domain, on_leave="remove")
    rng = np.random.default_rng(seed)
    grains = base.sample(rng, n_templates) if base.size_sd is not None else [base]
    tids = [b.add_template(gr.centres, gr.radii, sys_.particle) for gr in grains]
    length = geo.top_height - geo.outlet_height
    b.add_wall(walls.Cone(centre=(0.0, 0.0, geo.outlet_height + 0.5 * length),
                          axis=(0.0, 0.0, 1.0), radius_bottom=0.5 * geo.outlet_diameter,
                          radius_top=0.5 * geo.top_diameter, length=length),
               material=geo.funnel_material)
    if geo.base == "disc":
        b.add_wall(walls.Disc(centre=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                              radius=0.5 * geo.base_diameter), material=plate)
    else:
        b.add_wall(walls.RectPlate(centre=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                                   u_axis=(1.0, 0.0, 0.0),
                                   half_extents=(0.5 * geo.plate_size[0],
                                                 0.5 * geo.plate_size[1])), material=plate)
    b.add_wall(walls.Plane(point=(0.0, 0.0, -0.05), normal=(0.0, 0.0, 1.0)), material=plate)
    region = CylinderRegion(
        centre=(0.0, 0.0, geo.top_height + 0.5 * geo.factory_height + 1e-3),
        axis=(0.0, 0.0, 1.0), radius=geo.factory_fill * 0.5 * geo.top_diameter,
        length=geo.factory_height)
    b.add_factory(Factory(region, rate=geo.rate, total=n_grains, templates=tids,
                          velocity=(0.0, 0.0, -geo.insert_speed), seed=seed))
    return b.finalize(), sys_, grains


#: an outlet under this many grain widths arches and jams almost at once (silo discharge
#: experiments: To, Lai & Pak, Phys. Rev. Lett. 86, 71, 2001; Zuriguel et al., Phys. Rev.
#: E 71, 051303, 2005); the study's 20 mm outlet is 5.7 wheat widths
OUTLET_WIDTHS = 3.0


def check_outlet(geo: FunnelGeometry, grain, where: str = "outlet_diameter") -> None:
    """Refuse an outlet that the grain cannot pass: narrower than :data:`OUTLET_WIDTHS`
    times the widest grains' width (mean + 3 SD of the grain's second size). ``grain``:
    a GrainModel, or a study file's GrainSpec (read without fitting)."""
    if hasattr(grain, "nominal_width"):
        mean, sd = grain.nominal_width()
    else:
        mean, sd = grain.width, 0.0 if grain.size_sd is None else grain.size_sd[1]
    width = mean + 3.0 * sd
    need = OUTLET_WIDTHS * width
    if geo.outlet_diameter < need:
        raise InputError(where, f"{1e3 * geo.outlet_diameter:g} mm is outside the accepted "
                         f"range [{1e3 * need:.1f}, 500] mm for this grain: its widest grains "
                         f"are {1e3 * width:.2f} mm wide (the grain's width_mm: mean "
                         f"{1e3 * mean:g} mm + 3 x sd {1e3 * sd:g} mm, the fields a study "
                         f"file gives), and an outlet under {OUTLET_WIDTHS:g} widths "
                         f"jams: the widest grains must not exceed a third of the outlet")


def measure_repose(sim, geometry: FunnelGeometry | None = None, grain_thickness=None,
                   packing: float | None = None, **kw):
    """Angle of the pile in the current state of ``sim`` (or a state): spheres below the
    funnel outlet and over the base (``demcal.imaging.pile.pile_angle``, the side-view
    flank angle; ``kw`` passed on). ``grain_thickness`` [m]: of the grain lying flat
    (default: pile_angle's, 2 x the median sphere radius). With ``packing`` (the
    particle's density [kg/m^3]), the same spheres' core packing instead
    (:func:`demcal.virtual.packing.core_packing`)."""
    from demcal.imaging.pile import pile_angle

    geo = geometry or FunnelGeometry()
    state = getattr(sim, "state", sim)
    pos = np.asarray(state.sphere_pos, float)
    rad = np.asarray(state.sphere_radius, float)
    half = geo.base_reach
    if geo.base == "disc":
        inside = np.hypot(pos[:, 0], pos[:, 1]) < half + 0.01
    else:
        inside = (np.abs(pos[:, 0]) < half) & (np.abs(pos[:, 1]) < half)
    m = (pos[:, 2] < geo.outlet_height) & inside
    if packing is not None:  # the core's packing of the same spheres
        from demcal.virtual.packing import core_packing

        return core_packing(pos[m], rad[m], packing, grain_thickness=grain_thickness)
    return pile_angle(pos[m], rad[m], plate_point=(0.0, 0.0, 0.0), plate_normal=(0, 0, 1),
                      grain_thickness=grain_thickness, **kw)


#: time the pile is left to settle after the last grain is due [s] (the study: 600
#: grains at 1000/s are done at 0.6 s and the run ends at 2.0 s)
SETTLE_AFTER_FILL_S = 1.4


def run_repose(
    plate: str = "steel",
    n_grains: int = 600,
    seed: int = 0,
    pairs: dict | None = None,
    shear_modulus: float | None = None,
    settle: str = "time",
    progress=None,
    out_dir: str | None = None,
    t_end: float | None = None,
    ke_per_grain: float = 1e-11,
    geometry: FunnelGeometry | None = None,
    dt: float | None = None,
    n_templates: int = 16,
    rolling_model: str = "standard",
    chunk: float = 0.02,
    threads: int | None = None,
    system=None,
    filling: str | None = None,
    dt_fraction: float | None = None,
    state_file: str | None = None,
) -> ReposeResult:
    """Run the virtual funnel test and measure the pile's angle.

    Parameters
    ----------
    plate : str
        Material of the base: one with a pair to the particle in ``system``.
    n_grains : int
        Grains created (the study: 600).
    seed : int
        Seeds the grain sizes and the factory (positions, orientations).
    pairs : dict, optional
        Overrides of the system's pair coefficients, ``{"wheat-steel.restitution": 0.45}``
        (a pair in either order).
    shear_modulus : float, optional
        The particle's shear modulus [Pa]; default the system's (the shipped study's:
        1e7 Pa, wheat's reduced simulation value).
    settle : {"time", "energy"}
        ``"time"``: run to ``t_end``; ``"energy"``: stop once all grains exist and the
        mean kinetic energy per grain is below ``ke_per_grain`` [J] (at most ``t_end``).
        The default 1e-11 J (a grain at ~0.6 mm/s) is met at about 1.2 s in the
        study's test; 1e-9 J stopped at ~1.0 s while the pile was still relaxing (its
        silhouette angle then read 7 deg low).
    progress : None, True or callable(dict)
        Progress (simulated time, grains, kinetic energy) to stderr (True) or a callback.
    out_dir : str, optional
        Write ``pile.png`` (flanks drawn), ``result.json`` and ``final_state.npz`` there.
    t_end : float, optional
        End of the run [s]; default ``n_grains / rate + 1.4`` (the study: 2.0 s).
    geometry : FunnelGeometry or dict, optional
        The apparatus (funnel, base, factory); default :class:`FunnelGeometry`. A dict
        is the apparatus as a study file writes it (``[virtual_test.apparatus]``, lengths
        in mm), read by :func:`apparatus_from_dict`.
    dt : float, optional
        Time step [s]; default ``dt_fraction`` x the Rayleigh step, else the engine's
        (20 % of the Rayleigh step).
    threads : int, optional
        Numba threads for this run (None: Numba's setting; give 1 in a process pool).
    system : demcal.system.System, optional
        Particle, grain, materials and pair table; default the shipped wheat 2025
        study's (:func:`demcal.system.default_system`). The grain's size distribution
        drives the per-grain sizes.
    filling : {"planar", "axial", "tapered"}, optional
        Refit the system's tri-axial grain with this sphere filling (default: the
        grain as the system has it).
    dt_fraction : float, optional
        Time step as a fraction of the Rayleigh step, in (0, 0.4].
    state_file : str, optional
        Write the final state there (``.npz``: ``sphere_pos``, ``sphere_radius``,
        ``body_pos``, ``body_quat``; folders created; named in ``result.files``), even
        when no pile could be measured, so that it can be measured again unsimulated.
    """
    from demcal.dem import Simulation

    if settle not in SETTLE_MODES:
        raise InputError("settle", f"expected one of {', '.join(SETTLE_MODES)}, got {settle!r}")
    if isinstance(geometry, dict):
        geometry = apparatus_from_dict(geometry)
    geo = (geometry or FunnelGeometry()).checked()
    n_grains = int(check_range("n_grains", n_grains, 1, 100000))
    if t_end is None:
        t_end = n_grains / geo.rate + SETTLE_AFTER_FILL_S
    t_end = check_range("t_end", t_end, 0.0, 100.0, lo_open=True)
    if rolling_model not in ROLLING_MODELS:
        raise InputError("rolling_model", f"unknown model {rolling_model!r}; valid: "
                         f"{', '.join(ROLLING_MODELS)}")
    wall0 = time.perf_counter()
    model, sys_, grains = build_repose_model(plate, n_grains, seed, pairs, shear_modulus, geo,
                                             n_templates, system=system,
                                             rolling_model=rolling_model, filling=filling)
    if dt is None and dt_fraction is not None:
        dt = check_range("dt_fraction", dt_fraction, 0.0, 0.4, lo_open=True) * \
            model.rayleigh_time_step()
    sim = Simulation(model, dt=dt, threads=threads)
    prog = Progress(progress, f"repose {plate}")
    settled = _fill_and_settle(sim, prog, t_end, chunk, settle == "energy", n_grains,
                               n_grains / geo.rate, ke_per_grain)
    d = sim.diagnostics()
    nb = int(d.get("n_bodies", 0))
    ke = kinetic_energy(sim)
    if settle == "time":
        settled = ke < ke_per_grain * max(nb, 1)
    res_angle, core, note = _measure_pile(sim, geo, sys_, grains)
    nan = float("nan")
    body_z = np.asarray(sim.state.body_pos, float).reshape(-1, 3)[:, 2]
    result = ReposeResult(
        angle_of_repose_deg=res_angle.angle_deg if res_angle else nan,
        angle_sd_deg=res_angle.sd_deg if res_angle else nan,
        silhouette_angle_deg=res_angle.silhouette_angle_deg if res_angle else nan,
        n_grains=nb,
        simulated_s=float(sim.t),
        wall_s=0.0,
        plate=plate,
        seed=int(seed),
        settle=settle,
        settled=bool(settled),
        kinetic_energy_j=ke,
        n_on_plate=int(((body_z > 0) & (body_z < geo.outlet_height)).sum()),
        pile_height_mm=1e3 * res_angle.height if res_angle else nan,
        slice_angle_deg=res_angle.slice_angle_deg if res_angle else nan,
        area_angle_deg=res_angle.area_angle_deg if res_angle else nan,
        footprint_angle_deg=res_angle.footprint_angle_deg if res_angle else nan,
        **({"bulk_density_kg_m3": core.bulk_density_kg_m3, "core": core.to_dict(),
            "packing_fraction": core.packing_fraction} if core else {}),
        flank_angles_deg=[f.angle_deg for f in res_angle.flanks] if res_angle else [],
        silhouette_flank_angles_deg=(
            [f.angle_deg for f in res_angle.silhouette_flanks] if res_angle else []),
        shear_modulus=sys_.particle_material.shear_modulus,
        dt_s=float(getattr(sim, "dt", float("nan"))),
        rolling_model=rolling_model,
        filling=filling or str(sys_.grain.layout),
        pairs={k: dict(v) for k, v in sys_.pairs.items()},
        geometry=asdict(geo),
        note=note,
        **described(sys_, grains),
    )
    final = {k: np.asarray(getattr(sim.state, k)) for k in FINAL_STATE_KEYS}
    if state_file:
        _save_state(state_file, final)
        result.files["final_state"] = state_file
    prog({"t": sim.t, "n_bodies": nb, "kinetic": ke,
          "angle_deg": f"{result.angle_of_repose_deg:.2f}"}, force=True)
    result.wall_s = time.perf_counter() - wall0
    if out_dir and res_angle is not None:
        _write_outputs(result, res_angle, final, out_dir, core,
                       f"virtual funnel test: {sys_.particle} on {plate}, {nb} grains, "
                       f"seed {seed}, "
                       f"t = {sim.t:.2f} s")
    return result


#: the arrays of a pile's final state file (``run_repose(state_file=)``, ``final_state.npz``)
FINAL_STATE_KEYS = ("sphere_pos", "sphere_radius", "body_pos", "body_quat")


def _measure_or_why(sim, geo):
    """``(PileAngle, "")``, or ``(None, why)`` when no pile formed (too few grains on the
    plate, a heap too low): its angles are then NaN, and the note says why."""
    try:
        return measure_repose(sim, geo), ""
    except InputError as exc:
        return None, str(exc)


def _measure_pile(sim, geo, system, grains):
    """The pile's angle and its core's packing, each None where it cannot be measured,
    and a note of why (``""`` when both were)."""
    res_angle, note = _measure_or_why(sim, geo)
    # the core's margin: two grain thicknesses of the grains as built (their third size)
    core, core_note = _packing_or_why(sim, geo, system.particle_material.density,
                                      float(np.mean([gr.thickness for gr in grains])))
    return res_angle, core, "; ".join(x for x in (note, core_note) if x)


def _packing_or_why(sim, geo, density, thickness):
    """``(CorePacking, "")``, or ``(None, why)`` when the pile is too low for a core."""
    try:
        return measure_repose(sim, geo, grain_thickness=thickness, packing=density), ""
    except InputError as exc:
        return None, f"bulk density: {exc}"


def _save_state(path: str, final: dict) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    np.savez_compressed(path, **final)


def _fill_and_settle(sim, prog, t_end, chunk, by_energy, n_grains, t_fill, ke_per_grain):
    """Run ``sim`` in chunks of ``chunk`` [s] to ``t_end`` [s] or, ``by_energy``, until
    every grain exists, the fill is 0.1 s past and the kinetic energy is below
    ``ke_per_grain`` [J] per grain; whether it stopped settled that way."""
    # the engine stops within half a step of the time asked for
    while sim.t < t_end - 0.5 * sim.dt:
        sim.run(min(t_end, sim.t + chunk))
        d = sim.diagnostics()
        nb = int(d.get("n_bodies", 0))
        ke = float(d.get("kinetic_translational", 0.0) + d.get("kinetic_rotational", 0.0))
        prog({"t": sim.t, "n_bodies": nb, "kinetic": ke})
        if (by_energy and nb >= n_grains and sim.t > t_fill + 0.1
                and ke < ke_per_grain * max(nb, 1)):
            return True
    return False


def _write_outputs(result: ReposeResult, angle, final: dict, out_dir: str, core, title: str):
    """``pile.png`` (flanks drawn), ``final_state.npz`` (unless ``state_file`` already
    holds the state) and ``result.json`` in ``out_dir``, named in ``result.files``."""
    from demcal.imaging.pile import draw_pile

    os.makedirs(out_dir, exist_ok=True)
    png = os.path.join(out_dir, "pile.png")
    draw_pile(angle, png, title=title, core=core)
    if "final_state" not in result.files:
        result.files["final_state"] = os.path.join(out_dir, "final_state.npz")
        _save_state(result.files["final_state"], final)
    result.files.update({"pile_png": png, "result_json": os.path.join(out_dir, "result.json")})
    with open(result.files["result_json"], "w") as f:
        json.dump(result.to_dict(), f, indent=2)
