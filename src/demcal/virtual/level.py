"""The virtual leveling test: a steel blade pushed through a poured bed of grains.

A simulation is a state plus scheduled operations: a factory pours the study's grains
into a box (floor, two end walls, two side walls) with the blade already standing in
it near the back wall; the bed settles; every grain whose centre lies above the bed's
nominal depth is removed (the bed is struck off level, as a container is for a bulk
density); the bed settles again; then the blade moves along +x at constant speed for
its travel, while an operation records every ``sample_interval`` the contact force on
the blade averaged over the interval (:class:`demcal.dem.probes.WallForceRecorder`)
and the bed's surface profile along x. Times are fixed before the run (the blade's
prescribed motion starts at ``t_pass``); the kinetic energy at the strike-off and at
the pass's start says whether the bed had settled.

Geometry (:class:`LevelApparatus`, lengths in m; a study file's ``[level]`` in mm):
the box spans 0 <= x <= ``box_length``, |y| <= ``box_width``/2, z >= 0; the blade is a
plate across the whole width, its lower edge ``blade_depth`` below the bed's nominal
surface z = ``bed_depth``, at x = ``start`` at the beginning, leaning back from its
edge at ``rake_angle_deg`` from the horizontal (90: vertical). The side walls are
frictionless (a material of the blade's elasticity whose pair with the particle has
zero sliding and rolling friction: the bed then behaves as a slice of a wide bed, the
issue's stand-in for periodic sides) unless ``side_walls = "blade"``.

Measurements, pure functions of the recorded data (docs/virtual_lab.md): the draft
(the grains' force on the blade against its motion) and the vertical force over the
travel, their mean and SD over the steady part, the stick-slip amplitude; the bed
before the pass (bulk density, packing fraction of a core region); the heap ahead of
the blade at the end (height, slope); the surface behind (SD of its height); and the
passive-wedge model's band (:mod:`demcal.virtual.wedge`) for the bed's measured unit
weight, depth and heap, the heap's own slope as the internal friction angle and the
pair table's grain-blade friction.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from demcal.errors import InputError, check_range
from demcal.virtual._common import (
    MmApparatus,
    Progress,
    add_pour,
    add_wall_material,
    described,
    grains_to_fill,
    kinetic_energy,
    new_builder,
    resolve_system,
    sample_grains,
)

#: LevelApparatus fields that are lengths [m] (in mm in a study file and on the CLI)
LENGTH_FIELDS = ("box_length", "box_width", "bed_depth", "blade_depth", "blade_height",
                 "travel", "start")
SIDE_WALLS = ("frictionless", "blade")
#: the material of the frictionless side walls (added to the model, not to the system)
SIDE_MATERIAL = "level_side_wall"
G = 9.81
#: the flattest heap a box's length is checked for [deg] (LevelApparatus.checked)
HEAP_MIN_DEG = 20.0


@dataclass(frozen=True)
class LevelApparatus(MmApparatus):
    """The leveling test's apparatus [m, deg, m/s] (module docstring).

    The default is the small case a 2-core machine runs in minutes (docs/virtual_lab.md):
    a 200 x 45 mm box, a 30 mm bed, a vertical blade 15 mm deep moving 60 mm at 0.1 m/s.
    """

    LENGTH_FIELDS = LENGTH_FIELDS
    TEXT_FIELDS = ("blade_material", "floor_material", "side_walls")

    @staticmethod
    def to_metres(mm: float) -> float:
        # mm x 1e-3, not mm / 1e3 as the shear box: the figures in docs/virtual_lab.md
        # were made so, and the two differ in the last bit for some lengths
        return mm * 1e-3

    box_length: float = 0.200
    box_width: float = 0.045
    bed_depth: float = 0.030
    blade_depth: float = 0.015
    blade_height: float = 0.060
    rake_angle_deg: float = 90.0
    speed: float = 0.1
    travel: float = 0.060
    start: float = 0.015
    blade_material: str = "steel"
    floor_material: str = "steel"
    side_walls: str = "frictionless"

    def checked(self, prefix: str = "", mm: bool = False, cli: bool = False) -> LevelApparatus:
        """Self, after checking every field; an error names the field as the user spelled
        it (``prefix`` + name, ``_mm`` and values in mm when ``mm`` or ``cli``)."""

        def chk(attr, lo=None, hi=None, **kw):
            return self.check_field(attr, lo, hi, prefix, mm, cli, **kw)

        chk("box_length", 0.02, 2.0)
        chk("box_width", 0.005, 1.0)
        chk("bed_depth", 0.003, 0.5)
        # a blade at or below the floor would cut nothing but the floor's contacts
        chk("blade_depth", 0.0, self.bed_depth, lo_open=True, hi_open=True)
        chk("blade_height", self.blade_depth, 1.0, lo_open=True)
        chk("rake_angle_deg", 30.0, 150.0)
        chk("speed", 0.0, 5.0, lo_open=True)
        # the blade's top edge, leaning back, must stay inside the box
        back = max(0.0, self.blade_height * math.cos(math.radians(self.rake_angle_deg)))
        chk("start", back, self.box_length, lo_open=True, hi_open=True)
        # the heap ahead must end before the front wall, or the wall holds it up: its
        # length after a travel T is sqrt(2 d T / tan theta) by a mass balance of a
        # triangular heap (leveling_notes.md), theta >= 20 deg for any grain that forms
        # a heap; one depth more of room for its rounded toe (a 6.6-diameter sphere bed
        # in a box with no such margin had its toe at the front wall at the end)
        room = self.box_length - self.start - 3.0 * self.blade_depth
        if room <= 0:
            raise InputError(self.label("start", prefix, mm, cli),
                             f"leaves no room to travel: the blade must start at least three "
                             f"depths ({3e3 * self.blade_depth:g} mm) before the front wall")
        free = self.box_length - self.start - self.blade_depth
        tan_t = math.tan(math.radians(HEAP_MIN_DEG))
        # the largest T with T + sqrt(2 d T / tan theta) <= free: a quadratic in sqrt(T)
        root = (-math.sqrt(2 * self.blade_depth / tan_t)
                + math.sqrt(2 * self.blade_depth / tan_t + 4 * free)) / 2
        t_max = min(room, root ** 2)
        chk("travel", 0.0, t_max, lo_open=True)
        if self.side_walls not in SIDE_WALLS:
            raise InputError(self.label("side_walls", prefix), f"expected one of "
                             f"{', '.join(SIDE_WALLS)}, got {self.side_walls!r}")
        for attr in ("blade_material", "floor_material"):
            v = getattr(self, attr)
            if not isinstance(v, str) or not v:
                raise InputError(self.label(attr, prefix), "expected a material's name")
        return self

    @property
    def blade_edge_z(self) -> float:
        """Height of the blade's lower edge [m]."""
        return self.bed_depth - self.blade_depth


#: the keys of a study file's ``[level]`` apparatus (lengths in mm)
APPARATUS_KEYS = LevelApparatus.table_keys()


def apparatus_from_dict(d: dict | None, where: str = "level") -> LevelApparatus:
    """The apparatus of a ``[level]``-style table (lengths in mm, keys
    :data:`APPARATUS_KEYS`, each optional), checked; errors name ``where.key``."""
    return LevelApparatus.from_table(d, where)


def apparatus_to_dict(app: LevelApparatus) -> dict:
    """The inverse of :func:`apparatus_from_dict` (every key, lengths in mm)."""
    return app.to_table()


PHI_SOURCES = ("heap", "shear", "shear_critical")
#: the sources that run the direct shear test: its peak angle, or its critical-state one
SHEAR_SOURCES = ("shear", "shear_critical")


def check_phi_source(source, phi_se=None, where: str = "phi_source",
                     where_se: str = "phi_se") -> tuple:
    """``(kind, angle, se)`` of the wedge band's friction angle: ``"heap"``, ``"shear"``
    or ``"shear_critical"`` (angle and se NaN: measured in the run), or a given angle in [5, 60]
    deg (kind ``"given"``) with ``phi_se`` in [0, 20] deg (default 0); ``phi_se`` is
    refused with the measured sources (theirs is measured)."""
    if isinstance(source, str):
        if source not in PHI_SOURCES:
            raise InputError(where, f"expected one of {', '.join(PHI_SOURCES)} or an angle "
                             f"[deg], got {source!r:.60}")
        if phi_se is not None:
            raise InputError(where_se, f"only with a given angle: the {source} source "
                             f"measures its own")
        return source, math.nan, math.nan
    phi = check_range(where, source, 5.0, 60.0, finite=True)
    se = 0.0 if phi_se is None else check_range(where_se, phi_se, 0.0, 20.0, finite=True)
    return "given", phi, se


def _shear_settings(shear, source, system) -> dict:
    """run_shear's ``apparatus`` and ``normal_stresses`` from ``shear`` (a dict of those
    two, each optional), checked against the grain; refused unless the source is the
    shear test."""
    if not shear:
        shear = {}
    if not isinstance(shear, dict):
        raise InputError("shear", f"expected a dict of apparatus and normal_stresses, got "
                         f"{type(shear).__name__}")
    if source not in SHEAR_SOURCES:
        if shear:
            raise InputError("shear", "only with phi_source = \"shear\" or "
                             "\"shear_critical\"")
        return {}
    from demcal.virtual import shear as sh

    unknown = sorted(set(shear) - {"apparatus", "normal_stresses"})
    if unknown:
        raise InputError(f"shear.{unknown[0]}", "unknown; valid: apparatus, normal_stresses")
    app = shear.get("apparatus")
    app = sh.apparatus_from_dict(app, "shear.apparatus") if isinstance(app, dict) else (
        app or sh.ShearApparatus()).checked("shear.apparatus.")
    sh.check_grain(app, system.grain, "shear.apparatus")
    system.pair_with(app.lid_material, "shear.apparatus.lid_material")
    return {"apparatus": app, "normal_stresses": sh.check_normal_stresses(
        shear.get("normal_stresses", sh.NORMAL_STRESSES), "shear.normal_stresses")}


def check_grain(app: LevelApparatus, grain, where: str = "level") -> None:
    """Refuse a box or blade that the grain cannot fill sensibly: a box narrower than
    three grain lengths (the bed is then a column of single grains) or a blade
    shallower than one grain width (it skims single grains). ``grain``: a GrainModel."""
    length, width = float(grain.length), float(grain.width)
    if app.box_width < 3.0 * length:
        raise InputError(f"{where}.box_width_mm", f"{1e3 * app.box_width:g} mm is below "
                         f"three grain lengths ({3e3 * length:.1f} mm)")
    if app.blade_depth < width:
        raise InputError(f"{where}.blade_depth_mm", f"{1e3 * app.blade_depth:g} mm is below "
                         f"one grain width ({1e3 * width:.2f} mm)")


# --------------------------------------------------------------------- measurements
def surface_grid(sphere_pos, sphere_radius, app: LevelApparatus, cell: float):
    """The bed's height map, as a laser profilometer would scan it from above:
    ``(x (nx,), y (ny,), top (nx, ny))`` [m], ``top`` at each point of a grid of pitch
    ~``cell`` [m] the highest sphere surface above that point, z + sqrt(r^2 - rho^2)
    over the spheres whose horizontal distance rho to the point is below their radius
    r (NaN: no sphere above the point). A pitch below the smallest radius leaves no
    gap between the spheres of a dense layer unsampled."""
    nx = max(1, int(round(app.box_length / cell)))
    ny = max(1, int(round(app.box_width / cell)))
    cx = app.box_length / nx
    cy = app.box_width / ny
    pos = np.asarray(sphere_pos, float).reshape(-1, 3)
    rad = np.asarray(sphere_radius, float).reshape(-1)
    xc = (np.arange(nx) + 0.5) * cx
    yc = (np.arange(ny) + 0.5) * cy - 0.5 * app.box_width
    grid = np.full(nx * ny, -np.inf)
    if len(rad):
        ix0 = np.floor(pos[:, 0] / cx).astype(np.int64)
        iy0 = np.floor((pos[:, 1] + 0.5 * app.box_width) / cy).astype(np.int64)
        kx = int(math.ceil(rad.max() / cx)) + 1
        ky = int(math.ceil(rad.max() / cy)) + 1
        for di in range(-kx, kx + 1):
            ix = ix0 + di
            for dj in range(-ky, ky + 1):
                iy = iy0 + dj
                ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
                rho2 = ((ix + 0.5) * cx - pos[:, 0]) ** 2 + \
                    ((iy + 0.5) * cy - 0.5 * app.box_width - pos[:, 1]) ** 2
                ok &= rho2 < rad ** 2
                if ok.any():
                    np.maximum.at(grid, ix[ok] * ny + iy[ok],
                                  pos[ok, 2] + np.sqrt(rad[ok] ** 2 - rho2[ok]))
    grid = grid.reshape(nx, ny)
    grid[~np.isfinite(grid)] = np.nan
    return xc, yc, grid


def surface_profile(sphere_pos, sphere_radius, app: LevelApparatus, cell: float):
    """``(x (nx,), z_s (nx,))``: the surface height along x [m], the median over y of
    :func:`surface_grid`'s height map (robust to one grain standing up)."""
    xc, _, grid = surface_grid(sphere_pos, sphere_radius, app, cell)
    return xc, _nanmedian(grid, axis=1)


@dataclass(frozen=True)
class Heap:
    """The heap ahead of the blade: ``height`` above the bed's surface before the pass
    [m] (the profile's highest point ahead of the edge), ``crest_x`` [m], ``slope_deg``
    the front flank's angle (a line fitted to the profile where the heap is between 20
    and 80 % of its height, ahead of the crest; NaN with fewer than 3 points), ``toe_x``
    [m] the first point ahead of the crest back at the surface."""

    height: float
    crest_x: float
    slope_deg: float
    toe_x: float


def heap_ahead(x, z, surface0: float, edge_x: float) -> Heap:
    """The heap of a surface profile ``(x, z)`` [m] ahead of the blade's lower edge at
    ``edge_x`` [m], above the surface height ``surface0`` [m] of the bed before the
    pass (:class:`Heap`)."""
    x = np.asarray(x, float)
    h = np.asarray(z, float) - surface0
    ahead = (x > edge_x) & np.isfinite(h)
    if not ahead.any():
        return Heap(math.nan, math.nan, math.nan, math.nan)
    xa, ha = x[ahead], h[ahead]
    k = int(np.argmax(ha))
    height = float(ha[k])
    flank_x, flank_h = xa[k:], ha[k:]
    below = np.flatnonzero(flank_h <= 0.0)
    toe = float(flank_x[below[0]]) if below.size else math.nan
    m = (flank_h >= 0.2 * height) & (flank_h <= 0.8 * height)
    if below.size:
        m &= np.arange(len(flank_h)) < below[0]
    slope = math.nan
    if height > 0 and m.sum() >= 3:
        a = np.polyfit(flank_x[m], flank_h[m], 1)[0]
        slope = math.degrees(math.atan(-a))
    return Heap(height, float(xa[k]), slope, toe)


def core_region(app: LevelApparatus, margin: float, surface: float):
    """The bed's core where the bulk density is measured: ``(lo (3,), hi (3,))`` [m], the
    part of the bed ahead of the blade at least ``margin`` from every wall, the blade's
    edge and the surface ``surface`` [m] (``margin``: one grain length)."""
    lo = np.array([app.start + margin, -0.5 * app.box_width + margin, margin])
    hi = np.array([app.box_length - margin, 0.5 * app.box_width - margin, surface - margin])
    return lo, hi


def bulk_density(body_pos, body_mass, lo, hi) -> float:
    """Mass of the bodies whose centre lies in the box ``lo``..``hi`` over its volume
    [kg/m^3] (a body counted whole by its centre: unbiased for a region much larger than
    a grain)."""
    p = np.asarray(body_pos, float).reshape(-1, 3)
    inside = np.all((p >= lo) & (p <= hi), axis=1)
    vol = float(np.prod(np.asarray(hi) - np.asarray(lo)))
    if vol <= 0:
        return math.nan
    return float(np.asarray(body_mass)[inside].sum() / vol)


def steady_window(travel_x, depth: float, travel: float):
    """The samples of the steady part: the blade past the force's initial rise, which
    lasts until the wedge has formed (about one depth of travel, ``travel_x >= depth``,
    or a quarter of the travel, whichever is more), to the end of the travel."""
    x0 = max(depth, 0.25 * travel)
    return (np.asarray(travel_x) >= x0) & (np.asarray(travel_x) <= travel + 1e-12)


def stick_slip_amplitude(t, f) -> float:
    """Half the 5-95 % range of ``f`` about its straight-line trend over ``t`` [N]: the
    amplitude of the force's stick-slip oscillation (a growing heap's slow rise
    removed)."""
    t = np.asarray(t, float)
    f = np.asarray(f, float)
    if len(f) < 3:
        return math.nan
    res = f - np.polyval(np.polyfit(t, f, 1), t)
    lo, hi = np.percentile(res, [5, 95])
    return 0.5 * float(hi - lo)


# --------------------------------------------------------------------- the result
@dataclass
class LevelResult:
    """Outcome of one leveling test (SI; ``*_n`` forces [N], ``*_mm`` lengths).

    ``draft_mean_n``/``draft_sd_n``: the draft (the grains' force on the blade against
    its motion, averaged over each sampling interval) over the steady part
    (:func:`steady_window`), ``vertical_mean_n``/``vertical_sd_n``: the vertical force
    on the blade (positive up); ``stick_slip_n``: :func:`stick_slip_amplitude` of the
    draft; ``bulk_density``/``packing_fraction``: of the bed's core before the pass
    (:func:`core_region`); ``surface_mm``: the bed's mean surface height before the
    pass, ``depth_mm`` the blade's actual depth below it; ``heap_*``: :class:`Heap` at
    the end; ``surface_sd_mm``/``surface_behind_mm``: SD and mean of the surface
    columns' heights behind the blade at the end; ``heap_phi_deg``/``heap_phi_sd_deg``:
    the heap's front slope at rest after the pass (the blade stopped for ``REST_S``),
    mean and SD over ``N_STRIPS`` strips across the width; ``phi_deg``/``phi_sd_deg``:
    the internal friction angle the wedge is computed at, from ``phi_source``
    (:func:`check_phi_source`: the heap's slope and its SD, the direct shear test's
    peak angle and its standard error, with that test's summary in ``shear``, or a
    given angle); ``delta_deg``: atan of the grain-blade sliding friction;
    ``wedge_draft_n`` and ``wedge_lo_n``/``wedge_hi_n``: the passive-wedge draft over
    the steady part (mean over the samples, each with its own heap as surcharge) at phi
    and at phi -/+ its SD or SE; ``heap_wedge_*``: the same at the heap's slope (-/+
    its SD), whatever the source; ``n_grains``: grains in the box at the end,
    ``n_poured``: the grains poured (the strike-off removed the rest); ``trace``: per
    sample ``t``, ``travel_mm``, ``draft_n``, ``vertical_n``, ``wedge_n`` and
    ``heap_mm``.
    """

    draft_mean_n: float
    draft_sd_n: float
    vertical_mean_n: float
    vertical_sd_n: float
    stick_slip_n: float
    bulk_density: float
    packing_fraction: float
    surface_mm: float
    depth_mm: float
    heap_height_mm: float
    heap_slope_deg: float
    surface_sd_mm: float
    surface_behind_mm: float
    phi_deg: float
    phi_sd_deg: float
    delta_deg: float
    phi_equivalent_deg: float
    wedge_draft_n: float
    wedge_lo_n: float
    wedge_hi_n: float
    heap_phi_deg: float
    heap_phi_sd_deg: float
    heap_wedge_draft_n: float
    heap_wedge_lo_n: float
    heap_wedge_hi_n: float
    n_grains: int
    n_poured: int
    simulated_s: float
    wall_s: float
    dt_s: float
    kinetic_energy_j: float
    ke_at_strike_j: float
    ke_at_pass_j: float
    plate: str = "steel"
    seed: int = 0
    speed: float = 0.0
    shear_modulus: float = float("nan")
    unit_weight: float = float("nan")
    phi_source: str = "heap"
    shear: dict = field(default_factory=dict)
    trace: dict = field(default_factory=dict)
    apparatus: dict = field(default_factory=dict)
    pairs: dict = field(default_factory=dict)
    particle: dict = field(default_factory=dict)
    materials: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


# --------------------------------------------------------------------- the model
#: settle time after the pour and after the strike-off [s]; packing fraction guessed
#: for the number of grains poured, and the over-fill that the strike-off removes
SETTLE_S = 0.35
RESETTLE_S = 0.1
#: the blade's rest after the pass, for the heap to come to rest [s]; the y-strips the
#: heap's slope is measured in (phi: their mean, its SD: theirs)
REST_S = 0.1
N_STRIPS = 3
POUR_S = 0.25
PACKING_GUESS = 0.62
OVERFILL = 1.2


def grains_for_bed(app: LevelApparatus, grain) -> int:
    """Grains to pour for the bed [-]: its volume at a packing of :data:`PACKING_GUESS`
    over the grain's (nominal) volume, :data:`OVERFILL` times (the excess is struck
    off)."""
    return grains_to_fill(app.box_length * app.box_width * app.bed_depth, grain,
                          PACKING_GUESS, OVERFILL)


def build_level_model(system, app: LevelApparatus, seed=0, n_grains=None, n_templates=16,
                      rolling_model="standard"):
    """The leveling test's model: ``(model, grains, n_poured, t_strike, t_pass,
    blade_group)``. ``system`` resolved (:func:`resolve_system`); the side walls'
    frictionless material is added here when asked for."""
    from demcal.dem import walls

    grain = system.grain
    grains = sample_grains(grain, seed, n_templates)
    need = grains_for_bed(app, grain)
    if n_grains is None:
        n_grains = need
    n_grains = int(check_range("n_grains", n_grains, 1, 200000))
    if n_grains < need / OVERFILL:
        raise InputError("n_grains", f"{n_grains} grains cannot fill the bed "
                         f"({app.box_length * 1e3:g} x {app.box_width * 1e3:g} x "
                         f"{app.bed_depth * 1e3:g} mm needs about {int(need / OVERFILL)} "
                         f"at a packing of {PACKING_GUESS}); give at least {need} or none")
    glen = float(grain.length)
    top = app.bed_depth * (1.0 + OVERFILL) + 4 * glen
    L, W = app.box_length, app.box_width
    domain = ((-0.02, -0.5 * W - 0.02, -0.02), (L + 0.02, 0.5 * W + 0.02,
                                                top + app.blade_height + 0.05))
    b = new_builder(system, rolling_model=rolling_model, domain=domain, on_leave="remove")
    region = ((0.0, -0.5 * W, app.bed_depth + glen), (L, 0.5 * W, top))
    add_pour(b, system, grains, *region, n_grains, POUR_S, seed)
    side = app.blade_material
    if app.side_walls == "frictionless":
        side = add_wall_material(b, system, SIDE_MATERIAL, app.blade_material)
    a = math.radians(app.rake_angle_deg)
    # the blade: a plate across the width; its face normal points into the bed ahead
    # (sin a, 0, cos a), its up-slope axis (-cos a, 0, sin a) from the lower edge
    normal = (math.sin(a), 0.0, math.cos(a))
    up = np.array([-math.cos(a), 0.0, math.sin(a)])
    centre = np.array([app.start, 0.0, app.blade_edge_z]) + 0.5 * app.blade_height * up
    t_fill = POUR_S
    t_strike = t_fill + SETTLE_S
    t_pass = t_strike + RESETTLE_S
    blade = b.add_wall(walls.RectPlate(
        centre=tuple(centre), normal=normal, u_axis=(0.0, 1.0, 0.0),
        half_extents=(0.5 * W, 0.5 * app.blade_height),
        motion=walls.Motion.translation((app.speed, 0.0, 0.0), start=t_pass,
                                        stop=t_pass + app.travel / app.speed)),
        material=app.blade_material)
    b.add_wall(walls.Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)), material=app.floor_material)
    b.add_wall(walls.Plane((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)), material=side)
    b.add_wall(walls.Plane((L, 0.0, 0.0), (-1.0, 0.0, 0.0)), material=side)
    b.add_wall(walls.Plane((0.0, -0.5 * W, 0.0), (0.0, 1.0, 0.0)), material=side)
    b.add_wall(walls.Plane((0.0, 0.5 * W, 0.0), (0.0, -1.0, 0.0)), material=side)
    return b.finalize(), grains, n_grains, t_strike, t_pass, blade


def run_level(plate: str | None = None, seed: int = 0, pairs: dict | None = None,
              shear_modulus: float | None = None, system=None, apparatus=None,
              n_grains: int | None = None, progress=None, out_dir: str | None = None,
              dt: float | None = None, dt_fraction: float | None = None,
              threads: int | None = None, n_templates: int = 16,
              rolling_model: str = "standard", sample_interval: float = 0.005,
              state_file: str | None = None, phi_source="heap", phi_se: float | None = None,
              shear: dict | None = None) -> LevelResult:
    """Run the virtual leveling test (module docstring).

    Parameters
    ----------
    plate : str, optional
        The blade's material (a campaign's plate); default the apparatus's
        ``blade_material``.
    seed : int
        Seeds the grain sizes and the pour.
    pairs, shear_modulus, system
        As :func:`demcal.virtual.repose.run_repose`: pair overrides, the particle's
        shear modulus [Pa], the study's system (default: the shipped wheat study's).
    apparatus : LevelApparatus or dict, optional
        The apparatus; a dict is a study file's ``[level]`` apparatus (lengths in mm).
    n_grains : int, optional
        Grains poured; default enough for the bed (its volume at a packing of 0.62,
        20 % more, removed at the strike-off).
    out_dir, state_file : str, optional
        Write ``force.png``, ``bed.png``, ``result.json`` there; the bed before and after
        the pass to the ``.npz`` file.
    dt, dt_fraction : float, optional
        Time step [s], or as a fraction of the Rayleigh step (default 0.2).
    sample_interval : float
        The force's averaging and the surface's recording interval [s].
    phi_source : "heap", "shear", "shear_critical" or float
        The internal friction angle of the wedge's band (:func:`check_phi_source`):
        the heap's slope at rest after the pass (-/+ its SD over the strips), the peak
        angle of the direct shear test on the same system (:func:`demcal.virtual.shear.
        run_shear`, -/+ its standard error; run after the pass, the same seed), the same
        test's critical-state (late) angle, or a given angle [deg] (-/+ ``phi_se``,
        default 0). The heap's band is reported whatever the source.
    shear : dict, optional
        The shear test's settings for the two shear sources: ``apparatus`` (a
        ShearApparatus or a ``[shear]`` table, lengths in mm) and ``normal_stresses``
        [Pa] (default :data:`demcal.virtual.shear.NORMAL_STRESSES`).
    """
    from demcal.dem import Simulation

    if isinstance(apparatus, dict):
        apparatus = apparatus_from_dict(apparatus)
    app = (apparatus or LevelApparatus()).checked()
    if plate is not None:
        app = replace(app, blade_material=plate).checked()
    sample_interval = check_range("sample_interval", sample_interval, 1e-4, 0.1)
    source, phi_given, phi_se = check_phi_source(phi_source, phi_se)
    sys_ = resolve_system(system, shear_modulus, pairs)
    shear_kw = _shear_settings(shear, source, sys_)
    for name, where in ((app.blade_material, "blade_material"),
                        (app.floor_material, "floor_material")):
        sys_.pair_with(name, where)
    check_grain(app, sys_.grain, "apparatus")
    wall0 = time.perf_counter()
    model, grains, n_poured, t_strike, t_pass, blade = build_level_model(
        sys_, app, seed, n_grains, n_templates, rolling_model)
    if dt is None and dt_fraction is not None:
        dt = check_range("dt_fraction", dt_fraction, 0.0, 0.4, lo_open=True) * \
            model.rayleigh_time_step()
    sim = Simulation(model, dt=dt, threads=threads)
    prog = Progress(progress, f"level {app.blade_material}")
    glen = float(sys_.grain.length)

    def advance(t_to):
        while sim.t < t_to - 0.5 * sim.dt:
            sim.run(min(t_to, sim.t + 0.02))
            prog({"t": sim.t, "n_bodies": sim.state.n_bodies, "kinetic": kinetic_energy(sim)})

    advance(t_strike)
    ke_strike = kinetic_energy(sim)
    st = sim.state
    sim.remove_bodies(np.flatnonzero(st.body_pos[:, 2] > app.bed_depth))
    advance(t_pass)
    ke_pass = kinetic_energy(sim)
    before, cell, x_prof, surface0, depth, rho_bulk = _bed_before(sim, app, sys_, glen)
    packing = rho_bulk / sys_.particle_material.density
    t, f, profiles = _record_pass(sim, app, blade, cell, sample_interval,
                                  lambda: advance(t_pass + app.travel / app.speed))
    # the blade's position at the middle of each interval (the force is its mean)
    x_mid = app.speed * np.clip(t - 0.5 * sample_interval - t_pass, 0.0, None)
    draft = -f[:, 0]  # the grains push the blade back, along -x
    vert = f[:, 2]
    steady = steady_window(x_mid, depth, app.travel)
    # the blade stands still while the heap comes to rest: its front flank is then a
    # slope of repose of the pushed grains, taken as their internal friction angle phi
    # (the usual approximation for a cohesionless, loosely sheared material)
    advance(sim.t + REST_S)
    ke_end = kinetic_energy(sim)
    heaps = [heap_ahead(x_prof, z, surface0, app.start + app.speed * (tt - t_pass))
             for z, tt in zip(profiles, t, strict=True)]
    slopes = np.array([h.slope_deg for h in heaps])
    final = {k: np.array(getattr(sim.state, k)) for k in ("sphere_pos", "sphere_radius")}
    heap_end, phi, phi_sd, behind = _after_pass(final, app, x_prof, surface0, cell, glen)
    mu = sys_.pairs[sys_.pair_with(app.blade_material, "blade_material")]["static_friction"]
    delta = math.degrees(math.atan(mu))
    gamma = rho_bulk * G
    draft_mean = float(np.mean(draft[steady])) if steady.any() else math.nan
    phi_b, se_b, shear_summary = _band_angle(
        source, (phi_given, phi_se), (phi, phi_sd), shear_kw,
        dict(seed=seed, system=sys_, dt=dt, threads=threads, n_templates=n_templates,
             rolling_model=rolling_model, progress=progress))
    band = _wedge_band(app, x_prof, profiles, t - t_pass, steady, surface0, depth, gamma,
                       delta, draft_mean)
    wedge = band.at(phi_b, se_b)
    heap_wedge = band.at(phi, phi_sd)
    phi_eq = band.equivalent_phi
    nan = math.nan  # a measure of too few samples
    result = LevelResult(
        draft_mean_n=draft_mean,
        draft_sd_n=float(np.std(draft[steady], ddof=1)) if steady.sum() > 1 else nan,
        vertical_mean_n=float(np.mean(vert[steady])) if steady.any() else nan,
        vertical_sd_n=float(np.std(vert[steady], ddof=1)) if steady.sum() > 1 else nan,
        stick_slip_n=stick_slip_amplitude(t[steady], draft[steady]),
        bulk_density=rho_bulk, packing_fraction=packing,
        surface_mm=1e3 * surface0, depth_mm=1e3 * depth,
        heap_height_mm=1e3 * heap_end.height, heap_slope_deg=heap_end.slope_deg,
        surface_sd_mm=1e3 * float(np.std(behind, ddof=1)) if len(behind) > 1 else nan,
        surface_behind_mm=1e3 * float(np.mean(behind)) if len(behind) else nan,
        phi_deg=phi_b, phi_sd_deg=se_b, delta_deg=delta, phi_equivalent_deg=phi_eq,
        wedge_draft_n=_nanmean(wedge[1, steady]), wedge_lo_n=_nanmean(wedge[0, steady]),
        wedge_hi_n=_nanmean(wedge[2, steady]), heap_phi_deg=phi, heap_phi_sd_deg=phi_sd,
        heap_wedge_draft_n=_nanmean(heap_wedge[1, steady]),
        heap_wedge_lo_n=_nanmean(heap_wedge[0, steady]),
        heap_wedge_hi_n=_nanmean(heap_wedge[2, steady]),
        phi_source=source if source != "given" else f"{phi_b:g} deg", shear=shear_summary,
        n_grains=int(sim.state.n_bodies), n_poured=int(n_poured), simulated_s=float(sim.t),
        wall_s=0.0, dt_s=float(sim.dt), kinetic_energy_j=ke_end, ke_at_strike_j=ke_strike,
        ke_at_pass_j=ke_pass, plate=app.blade_material, seed=int(seed), speed=app.speed,
        shear_modulus=sys_.particle_material.shear_modulus, unit_weight=gamma,
        trace=_trace(t, x_mid, draft, vert, wedge, heap_wedge, steady, heaps, slopes),
        apparatus=apparatus_to_dict(app),
        pairs={k: dict(v) for k, v in sys_.pairs.items()},
        **described(sys_, grains),
    )
    result.wall_s = time.perf_counter() - wall0
    _save(result, app, before, final, state_file, out_dir, cell)
    prog({"t": sim.t, "n_bodies": sim.state.n_bodies, "kinetic": ke_end,
          "note": f"draft {result.draft_mean_n:.3g} N"}, force=True)
    return result


def _bed_before(sim, app, system, glen):
    """The struck-off bed before the pass: its spheres and bodies, the height map's pitch
    [m] (below the smallest sphere radius: ``surface_grid``), the profile's x [m], the
    mean surface ahead of the blade [m], the blade's depth below it [m] and the core's
    bulk density [kg/m^3]."""
    before = {k: np.array(getattr(sim.state, k)) for k in ("sphere_pos", "sphere_radius",
                                                           "body_pos", "body_mass")}
    cell = 0.9 * float(np.min(system.grain.radii))
    x_prof, z_prof = surface_profile(before["sphere_pos"], before["sphere_radius"], app, cell)
    ahead0 = (x_prof > app.start + glen) & np.isfinite(z_prof)
    surface0 = float(np.mean(z_prof[ahead0]))
    lo, hi = core_region(app, glen, surface0)
    rho_bulk = bulk_density(before["body_pos"], before["body_mass"], lo, hi)
    return before, cell, x_prof, surface0, surface0 - app.blade_edge_z, rho_bulk


def _record_pass(sim, app, blade, cell, sample_interval, run_pass):
    """Run the pass (``run_pass()``) recording the mean force on the blade and the
    surface profile over each ``sample_interval``: (interval ends [s], forces (n, 3)
    [N], profiles (n, nx) [m])."""
    from demcal.dem.probes import WallForceRecorder

    rec = WallForceRecorder([blade])
    profiles = []
    passing = [True]  # the sampler records during the pass only

    def sample(s):
        if passing[0]:
            rec(s)
            profiles.append(surface_profile(s.state.sphere_pos, s.state.sphere_radius, app,
                                            cell)[1])

    sim.attach(sample, every=sample_interval, at_start=True)
    run_pass()
    passing[0] = False
    # the first call only started the first interval
    return rec.times, rec.forces[:, 0, :], np.array(profiles[1:])


def _band_angle(source, given, heap, shear_kw, run_kw):
    """(phi, its SD or SE [deg], the shear test's summary) of the wedge band: the direct
    shear test's peak angle (``"shear"``) or its critical-state angle
    (``"shear_critical"``), the test run now on the same system and seed, a ``given``
    (angle, se), or the ``heap``'s (slope, SD over the strips)."""
    if source in SHEAR_SOURCES:
        from demcal.virtual.shear import run_shear

        sh = run_shear(**run_kw, **shear_kw)
        d = sh.to_dict()
        summary = {k: v for k, v in d.items() if k not in (
            "points", "pairs", "particle", "materials", "files")}
        summary["points"] = [{k: v for k, v in p.items() if k != "trace"}
                             for p in d["points"]]
        if source == "shear_critical":
            return sh.phi_critical_deg, sh.phi_critical_se_deg, summary
        return sh.phi_peak_deg, sh.phi_peak_se_deg, summary
    if source == "given":
        return given[0], given[1], {}
    return heap[0], heap[1], {}


def _trace(t, x_mid, draft, vert, wedge, heap_wedge, steady, heaps, slopes) -> dict:
    """The force trace of :class:`LevelResult` (lists, for JSON)."""
    return {"t": t.tolist(), "travel_mm": (1e3 * x_mid).tolist(),
            "draft_n": draft.tolist(), "vertical_n": vert.tolist(),
            "wedge_n": wedge[1].tolist(), "wedge_lo_n": wedge[0].tolist(),
            "wedge_hi_n": wedge[2].tolist(), "heap_wedge_n": heap_wedge[1].tolist(),
            "steady": steady.tolist(),
            "heap_mm": [1e3 * h.height for h in heaps], "heap_slope_deg": slopes.tolist()}


def _save(result, app, before, final, state_file, out_dir, cell):
    """The bed before and after the pass to ``state_file`` (.npz), the pictures and
    ``result.json`` to ``out_dir`` (each when given), named in ``result.files``."""
    if state_file:
        os.makedirs(os.path.dirname(os.path.abspath(state_file)), exist_ok=True)
        np.savez_compressed(state_file, before_sphere_pos=before["sphere_pos"],
                            before_sphere_radius=before["sphere_radius"],
                            after_sphere_pos=final["sphere_pos"],
                            after_sphere_radius=final["sphere_radius"])
        result.files["state"] = state_file
    if out_dir:
        _write_outputs(result, app, before, final, out_dir, cell)


def _after_pass(final, app, x_prof, surface0, cell, glen):
    """``(heap, phi, phi_sd, behind)`` of the bed at rest after the pass: the heap ahead
    of the blade (:func:`heap_ahead` on the median profile), its front slope in
    :data:`N_STRIPS` strips across the width (mean, SD) and the height map's values [m]
    behind the blade (one grain length clear of the start and of the blade)."""
    x_end = app.start + app.travel
    heap_end = heap_ahead(x_prof, surface_profile(final["sphere_pos"],
                                                  final["sphere_radius"], app, cell)[1],
                          surface0, x_end)
    xc, _, grid = surface_grid(final["sphere_pos"], final["sphere_radius"], app, cell)
    strips = [heap_ahead(xc, _nanmedian(grid[:, cols], axis=1), surface0, x_end).slope_deg
              for cols in np.array_split(np.arange(grid.shape[1]), N_STRIPS)]
    strips = np.array([a for a in strips if math.isfinite(a)])
    phi = float(strips.mean()) if strips.size else math.nan
    phi_sd = float(strips.std(ddof=1)) if strips.size > 1 else math.nan
    behind = grid[(xc > app.start + glen) & (xc < x_end - glen)].ravel()
    return heap_end, phi, phi_sd, behind[np.isfinite(behind)]


class _WedgeBand:
    """The passive wedge's draft at each steady sample of a pass, at any angle: ``at(phi,
    spread)`` (3, n) [N] at phi - spread, phi, phi + spread [deg] (NaN rows for a NaN
    angle, NaN columns outside the steady part), ``equivalent_phi`` [deg] the angle at
    which its mean over the steady part is the measured draft."""

    def __init__(self, wedge_at, n, steady, alpha_deg, delta_deg, draft_mean):
        self.wedge_at = wedge_at
        self.n = n
        self.equivalent_phi = _equivalent_phi(lambda p: _nanmean(wedge_at(p)[steady]),
                                              draft_mean, alpha_deg, delta_deg)

    def at(self, phi: float, spread: float):
        out = np.full((3, self.n), math.nan)
        spread = spread if math.isfinite(spread) else math.nan
        for j, p in enumerate((phi - spread, phi, phi + spread)):
            if math.isfinite(p):
                out[j] = self.wedge_at(p)
        return out


def _wedge_band(app, x_prof, profiles, t_rel, steady, surface0, depth, gamma, delta,
                draft_mean) -> _WedgeBand:
    """The passive wedge of a pass (:class:`_WedgeBand`): at each steady sample its own
    heap as surcharge (``t_rel`` the samples' times since the pass began), the bed's
    unit weight ``gamma`` [N/m^3], the blade's depth [m] and ``delta`` [deg]."""
    from demcal.virtual.wedge import passive_wedge

    n = len(t_rel)
    loads = [(k, _heap_surcharge(x_prof, profiles[k], surface0,
                                 app.start + app.speed * t_rel[k], gamma))
             for k in np.flatnonzero(steady)]

    def wedge_at(p):
        out = np.full(n, math.nan)
        for k, q in loads:
            out[k] = passive_wedge(gamma, depth, app.box_width, p, delta,
                                   app.rake_angle_deg, app.speed, q).draft
        return out

    return _WedgeBand(wedge_at, n, steady, app.rake_angle_deg, delta, draft_mean)


def _equivalent_phi(mean_wedge, draft: float, alpha_deg: float, delta_deg: float) -> float:
    """The friction angle [deg] at which the wedge's mean draft over the steady part,
    ``mean_wedge(phi)``, equals the measured ``draft`` [N] (scipy's brentq between 1 deg
    and the largest angle the wedge exists for); NaN when none in that range does."""
    from scipy.optimize import brentq

    if not math.isfinite(draft) or draft <= 0:
        return math.nan
    hi = min(89.0, 179.0 - alpha_deg - delta_deg) - 1.0
    f = lambda p: mean_wedge(p) - draft  # noqa: E731
    try:
        lo_v, hi_v = f(1.0), f(hi)
    except (ValueError, InputError):
        return math.nan
    if not (math.isfinite(lo_v) and math.isfinite(hi_v)) or lo_v * hi_v > 0:
        return math.nan
    return float(brentq(f, 1.0, hi, xtol=0.01))


def _nanmedian(a, axis):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an empty column: NaN
        return np.nanmedian(a, axis=axis)


def _nanmean(a) -> float:
    a = np.asarray(a, float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else math.nan


def _heap_surcharge(x, z, surface0, edge_x, gamma):
    """q(length) [Pa]: gamma times the mean heap height (profile above ``surface0``,
    negative parts as zero) over ``[edge_x, edge_x + length]``: the heap's weight on
    the wedge's top (:func:`demcal.virtual.wedge.passive_wedge`)."""
    x = np.asarray(x, float)
    h = np.clip(np.nan_to_num(np.asarray(z, float) - surface0, nan=0.0), 0.0, None)

    def q(length):
        m = (x >= edge_x) & (x <= edge_x + length)
        return gamma * float(h[m].mean()) if m.any() else 0.0

    return q


# --------------------------------------------------------------------- pictures
def _write_outputs(result: LevelResult, app, before, final, out_dir, cell):
    """``force.png`` (draft and vertical force over the travel, the wedge band),
    ``bed.png`` (side views before and after the pass) and ``result.json``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection

    os.makedirs(out_dir, exist_ok=True)
    tr = result.trace
    x = np.asarray(tr["travel_mm"])
    steady = np.asarray(tr["steady"], bool)
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.plot(x, tr["draft_n"], lw=1.0, color="C0", label="draft (DEM)")
    ax.plot(x, tr["vertical_n"], lw=1.0, color="C2", label="vertical force, up (DEM)")
    lo = np.asarray(tr["wedge_lo_n"], float)
    hi = np.asarray(tr["wedge_hi_n"], float)
    ax.fill_between(x, lo, hi, where=np.isfinite(lo) & np.isfinite(hi), color="C1", alpha=0.3,
                    label=f"passive wedge ({result.phi_source}), phi = {result.phi_deg:.1f} "
                          f"+- {result.phi_sd_deg:.1f} deg")
    ax.plot(x, tr["wedge_n"], color="C1", lw=1.0)
    if result.phi_source != "heap":  # the heap's wedge beside it: the lower bound
        ax.plot(x, tr["heap_wedge_n"], color="C3", lw=1.0, ls="--",
                label=f"passive wedge at the heap's {result.heap_phi_deg:.1f} deg")
    if steady.any():
        ax.axvspan(x[steady][0], x[steady][-1], color="0.9", zorder=0, label="steady part")
    ax.set_xlabel("blade travel [mm]")
    ax.set_ylabel("force on the blade [N]")
    ax.set_title(f"leveling test: {result.particle.get('name', '')} bed "
                 f"({result.particle.get('n_spheres', '?')}-sphere grains), blade "
                 f"{result.depth_mm:.1f} mm deep, {app.speed:g} m/s; draft "
                 f"{result.draft_mean_n:.3g} +- {result.draft_sd_n:.2g} N", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    force_png = os.path.join(out_dir, "force.png")
    fig.savefig(force_png, dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    x_end = app.start + app.travel
    for ax, (state, title, bx) in zip(axes, ((before, "before the pass", app.start),
                                             (final, "after the pass", x_end)), strict=True):
        p = state["sphere_pos"]
        r = state["sphere_radius"]
        order = np.argsort(p[:, 1])  # far side first, near side on top
        d = 2e3 * r[order]
        ax.add_collection(EllipseCollection(
            d, d, np.zeros(len(d)), units="xy", offsets=1e3 * p[order][:, [0, 2]],
            offset_transform=ax.transData, array=1e3 * p[order, 1], cmap="viridis",
            edgecolors="none", alpha=0.9))
        xs, zs = surface_profile(state["sphere_pos"], state["sphere_radius"], app, cell)
        ax.plot(1e3 * xs, 1e3 * zs, color="k", lw=1.0, label="surface (median over y)")
        a = math.radians(app.rake_angle_deg)
        ax.plot(1e3 * np.array([bx, bx - app.blade_height * math.cos(a)]),
                1e3 * np.array([app.blade_edge_z, app.blade_edge_z
                                + app.blade_height * math.sin(a)]), color="r", lw=2.5,
                label="blade")
        ax.axhline(result.surface_mm, color="0.5", ls="--", lw=0.8,
                   label="bed surface before")
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("z [mm]")
        ax.set_aspect("equal")
        ax.set_xlim(0, 1e3 * app.box_length)
        ax.set_ylim(0, 1e3 * (app.bed_depth + max(result.heap_height_mm / 1e3, 0.0)) * 1.3
                    + 5)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[1].set_xlabel("x [mm]")
    fig.suptitle(f"side view (colour: y); heap {result.heap_height_mm:.1f} mm high, slope "
                 f"{result.heap_slope_deg:.1f} deg; surface behind SD "
                 f"{result.surface_sd_mm:.2f} mm", fontsize=9)
    fig.tight_layout()
    bed_png = os.path.join(out_dir, "bed.png")
    fig.savefig(bed_png, dpi=120)
    plt.close(fig)
    result.files.update({"force_png": force_png, "bed_png": bed_png,
                         "result_json": os.path.join(out_dir, "result.json")})
    with open(result.files["result_json"], "w") as fh:
        json.dump(result.to_dict(), fh, indent=2)
