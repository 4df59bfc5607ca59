"""The virtual direct shear test: the bed's internal friction angle, measured in demcal.

A simulation is a state plus scheduled operations, the leveling test's pour
(:func:`demcal.virtual._common.add_pour`) in a split box: a lower box (floor, two end
walls) and an upper ring (two end walls) stand on one shear plane z = ``lower_depth``;
the study's grains are poured in, settle, and every grain whose centre lies above
``lower_depth + upper_depth`` is removed (the sample struck off level); a lid lands on
the sample and carries the normal load N = sigma A0 (A0 = box length x width) while
the sample consolidates; then the ring and the lid move along +x at constant ``speed``
for ``travel`` while the lower box stands still (Jenike's shear cell and ASTM D3080's
direct shear box, the sample sheared on the plane between the two halves).

The load is a dead weight, as in Jenike's tester: the lid's vertical motion is
integrated every ``SERVO_STEPS`` time steps from the interval-mean contact force on it,
M dv/dt = F_z - N with M = N / g (an operation between compiled chunks; the engine's
walls move only as prescribed), so the normal load stays N while the sample dilates or
contracts. The side walls (y) and the end walls of both halves are frictionless (the
sample is a slice of a wide one, as in the leveling test, and no wall carries any of
the vertical load: Janssen's wall friction would lower the stress on the plane); the
lid and the floor are rough, their pair with the particle that of the particle with
itself (a platen as rough as a layer of grains glued to it, the role of the lab's
serrated platens), so the lid drags the sample's top along and the floor holds its
bottom. Two horizontal plates stand for the walls' thickness at the plane: a ledge on
the lower box's front wall (z = ``lower_depth``, x from L to L + travel: the upper
grains pushed past the lower box rest on it, as on a real box's wall) and a foot under
the ring's back wall (covering the lower grains the ring uncovers behind it).

Measured, pure functions of the recorded data, every ``sample_interval`` (the mean over
the interval of the contact forces, :class:`demcal.dem.probes.WallForceRecorder`'s
impulse): the shear force T (the grains' force on the ring and the lid against the
motion, what the lab's load cell on the ring reads) and the normal force on the plane,
N + the weight of the grains above it; on the corrected area A(u) = (L - u) w of the
two halves' overlap at the ring's displacement u, tau = T / A(u) and sigma = (N + W) /
A(u) [Pa]; the stress ratio tau / sigma and the lid's rise (dilation). The peak
friction angle phi_p = atan(max tau / sigma) (the ratio smoothed over ``SMOOTH_MM`` of
displacement), the critical-state (residual) angle phi_cs = atan(mean tau / sigma over
the last third of the travel). :func:`run_shear` runs one test per normal stress and
fits the Mohr-Coulomb line tau = c + sigma tan(phi) to the peaks and to the critical
states (least squares; through the origin, c = 0 for cohesionless grains, and with c
free), with the slopes' standard errors.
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

#: ShearApparatus fields that are lengths [m] (in mm in a study file and on the CLI)
LENGTH_FIELDS = ("box_length", "box_width", "lower_depth", "upper_depth", "travel")
#: the materials of the frictionless walls and of the rough platens (added to the model)
WALL_MATERIAL = "shear_wall"
PLATEN_MATERIAL = "shear_platen"
G = 9.81
#: the lid's dead-weight integration: every this many time steps [-]
SERVO_STEPS = 2
#: the pour, the settling after it and after the strike-off, the lid's consolidation [s]
POUR_S = 0.25
SETTLE_S = 0.35
RESETTLE_S = 0.05
CONSOLIDATE_S = 0.1
PACKING_GUESS = 0.62
OVERFILL = 1.25
#: the stress ratio is smoothed over this much displacement before its peak is read [mm]
SMOOTH_MM = 0.5
#: the critical state: the mean over this last fraction of the travel
CRITICAL_FRACTION = 1.0 / 3.0
#: the normal stresses of run_shear by default [Pa]: a blade 15-30 mm deep in a bed of
#: 8 kN/m^3 loads its wedge with gamma d = 120-240 Pa, a heap above it adds as much
NORMAL_STRESSES = (100.0, 250.0, 400.0)


@dataclass(frozen=True)
class ShearApparatus(MmApparatus):
    """The shear box [m, m/s] (module docstring). The default: a 60 x 45 mm box, 20 mm
    below and 20 mm above the plane (8.6 x 6.4 x 5.7 grain lengths of the shipped
    wheat), the ring moving 9 mm (15 % of the box) at 0.02 m/s."""

    LENGTH_FIELDS = LENGTH_FIELDS
    TEXT_FIELDS = ("lid_material",)

    box_length: float = 0.060
    box_width: float = 0.045
    lower_depth: float = 0.020
    upper_depth: float = 0.020
    speed: float = 0.02
    travel: float = 0.009
    lid_material: str = "steel"

    def checked(self, prefix: str = "", mm: bool = False, cli: bool = False) -> ShearApparatus:
        """Self, after checking every field; an error names it as the user spelled it
        (``prefix`` + name, ``_mm`` and values in mm when ``mm`` or ``cli``, a flag's
        spelling when ``cli``)."""
        mm = mm or cli

        def chk(attr, lo, hi, **kw):
            return self.check_field(attr, lo, hi, prefix, mm, cli, **kw)

        chk("box_length", 0.005, 1.0)
        chk("box_width", 0.005, 1.0)
        chk("lower_depth", 0.002, 0.5)
        chk("upper_depth", 0.002, 0.5)
        # a quasi-static shear: the inertial number I = gamma_dot d sqrt(rho / sigma)
        # stays below 1e-2 up to about 0.05 m/s at these stresses (docs/virtual_lab.md)
        chk("speed", 0.0, 1.0, lo_open=True)
        # past half the box the two halves overlap on too little of the plane
        chk("travel", 0.0, 0.5 * self.box_length, lo_open=True)
        if not isinstance(self.lid_material, str) or not self.lid_material:
            raise InputError(self.label("lid_material", prefix, cli=cli),
                             "expected a material's name")
        return self

    @property
    def plane_z(self) -> float:
        return self.lower_depth

    @property
    def fill(self) -> float:
        return self.lower_depth + self.upper_depth


#: the keys of a study file's ``[shear]`` apparatus (lengths in mm)
APPARATUS_KEYS = ShearApparatus.table_keys()


def apparatus_from_dict(d: dict | None, where: str = "shear") -> ShearApparatus:
    """The apparatus of a ``[shear]``-style table (lengths in mm, keys
    :data:`APPARATUS_KEYS`, each optional), checked; errors name ``where.key``."""
    return ShearApparatus.from_table(d, where)


def apparatus_to_dict(app: ShearApparatus) -> dict:
    """The inverse of :func:`apparatus_from_dict` (every key, lengths in mm)."""
    return app.to_table()


def check_grain(app: ShearApparatus, grain, where: str = "shear") -> None:
    """Refuse a box the grain cannot fill as a sample: a box shorter or narrower than
    three grain lengths, or a half shallower than two (ASTM D3080 asks for 10 and 6
    maximum particle sizes; below a few the sample is a handful of grains)."""
    length = float(grain.length)
    for attr, k in (("box_length", 3.0), ("box_width", 3.0), ("lower_depth", 2.0),
                    ("upper_depth", 2.0)):
        v = getattr(app, attr)
        if v < k * length:
            raise InputError(f"{where}.{attr}_mm", f"{1e3 * v:g} mm is below {k:g} grain "
                             f"lengths ({1e3 * k * length:.1f} mm)")


def check_normal_stresses(values, where: str = "normal_stresses_pa") -> tuple:
    """The normal stresses [Pa] of a test series: 1 to 10 values in (0, 1e6], distinct."""
    if isinstance(values, int | float) and not isinstance(values, bool):
        values = [values]
    if not isinstance(values, list | tuple) or not 1 <= len(values) <= 10:
        raise InputError(where, f"expected a list of 1 to 10 normal stresses [Pa], got "
                         f"{values!r:.60}")
    out = tuple(check_range(f"{where}[{i}]", v, 0.0, 1e6, lo_open=True, finite=True)
                for i, v in enumerate(values))
    if len(set(out)) != len(out):
        raise InputError(where, f"the normal stresses must differ, got {list(out)}")
    return out


# --------------------------------------------------------------------- measurements
def smoothed(x, y, width: float):
    """``y`` averaged over a window of ``width`` in ``x`` centred on each sample (x
    sorted) [same unit as y]."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    out = np.empty_like(y)
    for i, xi in enumerate(x):
        m = np.abs(x - xi) <= 0.5 * width
        out[i] = y[m].mean()
    return out


def peak_and_critical(u, ratio, travel: float, smooth: float = SMOOTH_MM * 1e-3):
    """``(peak ratio, index of the peak, critical ratio, critical SD)`` of a stress-ratio
    trace ``ratio`` over the displacement ``u`` [m]: the peak of the ratio smoothed over
    ``smooth`` [m], the critical state its mean (and SD) over the last
    :data:`CRITICAL_FRACTION` of ``travel``."""
    u = np.asarray(u, float)
    ratio = np.asarray(ratio, float)
    ok = np.isfinite(ratio)
    if ok.sum() < 3:
        return math.nan, -1, math.nan, math.nan
    s = np.full_like(ratio, math.nan)
    s[ok] = smoothed(u[ok], ratio[ok], smooth)
    k = int(np.nanargmax(s))
    late = ok & (u >= (1.0 - CRITICAL_FRACTION) * travel)
    crit = float(ratio[late].mean()) if late.any() else math.nan
    crit_sd = float(ratio[late].std(ddof=1)) if late.sum() > 1 else math.nan
    return float(s[k]), k, crit, crit_sd


@dataclass(frozen=True)
class CoulombFit:
    """A Mohr-Coulomb line tau = c + sigma tan(phi) fitted by least squares to ``n``
    points: through the origin (``phi_deg`` +- ``phi_se_deg``, c = 0) and with the
    intercept free (``phi_free_deg`` +- ``phi_free_se_deg``, ``c_pa`` +- ``c_se_pa``);
    standard errors from the residuals (NaN where the points leave no degree of
    freedom)."""

    phi_deg: float
    phi_se_deg: float
    phi_free_deg: float
    phi_free_se_deg: float
    c_pa: float
    c_se_pa: float
    n: int

    def to_dict(self) -> dict:
        return asdict(self)


def coulomb_fit(sigma, tau) -> CoulombFit:
    """:class:`CoulombFit` of the points (``sigma``, ``tau``) [Pa]. The slope's standard
    error s / sqrt(sum sigma^2) (through the origin, s^2 = residual sum of squares /
    (n - 1)) or s / sqrt(sum (sigma - mean)^2) (free, n - 2), as an angle: SE(tan phi)
    / (1 + tan^2 phi) [rad -> deg] (the delta method)."""
    s = np.asarray(sigma, float)
    t = np.asarray(tau, float)
    ok = np.isfinite(s) & np.isfinite(t)
    s, t = s[ok], t[ok]
    n = len(s)
    nan = math.nan
    if n == 0:
        return CoulombFit(nan, nan, nan, nan, nan, nan, 0)
    k0 = float(s @ t / (s @ s))
    se0 = (math.sqrt(float(np.sum((t - k0 * s) ** 2)) / (n - 1) / float(s @ s))
           if n > 1 else nan)
    phi_free = se_free = c = c_se = nan
    if n > 1 and np.ptp(s) > 0:
        k1, c = (float(x) for x in np.polyfit(s, t, 1))
        phi_free = math.degrees(math.atan(k1))
        if n > 2:
            r2 = float(np.sum((t - k1 * s - c) ** 2)) / (n - 2)
            sxx = float(np.sum((s - s.mean()) ** 2))
            se_k1 = math.sqrt(r2 / sxx)
            se_free = math.degrees(se_k1 / (1.0 + k1 * k1))
            c_se = math.sqrt(r2 * (1.0 / n + s.mean() ** 2 / sxx))
    return CoulombFit(phi_deg=math.degrees(math.atan(k0)),
                      phi_se_deg=math.degrees(se0 / (1.0 + k0 * k0)) if n > 1 else nan,
                      phi_free_deg=phi_free, phi_free_se_deg=se_free, c_pa=c, c_se_pa=c_se,
                      n=n)


# --------------------------------------------------------------------- results
@dataclass
class ShearPoint:
    """One shear test at one normal load (SI; stresses [Pa], lengths ``*_mm``).

    ``normal_stress_pa``: the lid's load N / A0; ``sigma_peak_pa``/``tau_peak_pa``: the
    stresses on the plane at the peak of the ratio; ``ratio_peak``/``phi_peak_deg``:
    the peak stress ratio and its angle, ``u_peak_mm`` the displacement it was reached
    at (a sample with no distinct peak reaches its maximum late, in the critical-state
    window); ``ratio_critical``/``phi_critical_deg`` (and
    ``ratio_critical_sd``): over the last third of the travel, with ``sigma_critical_pa``
    and ``tau_critical_pa``; ``dilation_mm``: the lid's rise from the start of the shear
    to its end; ``packing_fraction``/``bulk_density``: of the sample under the lid before
    the shear (grains' mass over the box's volume up to the lid); ``shear_lower_ratio``:
    the lower box's reaction over the ring's force over the last third (1 for a sample
    in equilibrium); ``trace``: per sample ``u_mm``, ``tau_pa``, ``sigma_pa``, ``ratio``,
    ``lid_mm``, ``lower_tau_pa``."""

    normal_stress_pa: float
    sigma_peak_pa: float
    tau_peak_pa: float
    ratio_peak: float
    phi_peak_deg: float
    u_peak_mm: float
    sigma_critical_pa: float
    tau_critical_pa: float
    ratio_critical: float
    ratio_critical_sd: float
    phi_critical_deg: float
    dilation_mm: float
    packing_fraction: float
    bulk_density: float
    shear_lower_ratio: float
    n_grains: int
    simulated_s: float
    wall_s: float
    dt_s: float
    kinetic_energy_j: float
    seed: int = 0
    trace: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class ShearResult:
    """A direct shear test series: ``points`` (one :class:`ShearPoint` per normal
    stress), the Mohr-Coulomb fits to the peaks (``peak``) and to the critical states
    (``critical``), ``phi_peak_deg``/``phi_peak_se_deg`` and ``phi_critical_deg``/
    ``phi_critical_se_deg`` (the fits through the origin), the apparatus and the system
    simulated; ``n_grains``, ``dt_s`` (the first test's), ``simulated_s`` (the tests'
    sum) and ``kinetic_energy_j`` (the largest at a test's end), for a campaign's check
    of a run gone wrong."""

    phi_peak_deg: float
    phi_peak_se_deg: float
    phi_critical_deg: float
    phi_critical_se_deg: float
    peak: dict
    critical: dict
    points: list
    wall_s: float
    n_grains: int = 0
    simulated_s: float = 0.0
    dt_s: float = float("nan")
    kinetic_energy_j: float = float("nan")
    plate: str = "steel"
    seed: int = 0
    shear_modulus: float = float("nan")
    apparatus: dict = field(default_factory=dict)
    pairs: dict = field(default_factory=dict)
    particle: dict = field(default_factory=dict)
    materials: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


# --------------------------------------------------------------------- the model
def build_shear_model(system, app: ShearApparatus, seed=0, n_templates=16,
                      rolling_model="standard"):
    """The shear box's model: ``(model, grains, n_poured, groups)``, ``groups`` the wall
    groups by name (``lid``, ``ring`` (the ring's walls and foot), ``lower`` (the floor,
    the lower box's walls and ledge)). ``system`` resolved (:func:`resolve_system`); the
    frictionless and the rough wall materials are added here."""
    from demcal.dem import walls

    grain = system.grain
    grains = sample_grains(grain, seed, n_templates)
    L, W = app.box_length, app.box_width
    n_grains = grains_to_fill(L * W * app.fill, grain, PACKING_GUESS, OVERFILL)
    glen = float(grain.length)
    top = app.fill * (1.0 + OVERFILL) + 4 * glen
    margin = app.travel + 2 * glen
    domain = ((-margin - 0.01, -0.5 * W - 0.01, -0.01), (L + margin + 0.01, 0.5 * W + 0.01,
                                                         top + 0.02))
    b = new_builder(system, rolling_model=rolling_model, domain=domain, on_leave="remove")
    add_pour(b, system, grains, (0.0, -0.5 * W, app.fill + glen), (L, 0.5 * W, top),
             n_grains, POUR_S, seed)
    side = add_wall_material(b, system, WALL_MATERIAL, app.lid_material)
    pp = system.pairs[system.pair_with(system.particle, "particle")]
    rough = add_wall_material(b, system, PLATEN_MATERIAL, app.lid_material,
                              static_friction=pp["static_friction"],
                              rolling_friction=pp["rolling_friction"])
    t_shear = POUR_S + SETTLE_S + RESETTLE_S + CONSOLIDATE_S
    ring_motion = walls.Motion.translation((app.speed, 0.0, 0.0), start=t_shear,
                                           stop=t_shear + app.travel / app.speed)
    zp = app.plane_z
    h_up = top - zp

    def end_wall(x, nx, z0, h, motion=None):
        return b.add_wall(walls.RectPlate((x, 0.0, z0 + 0.5 * h), (nx, 0.0, 0.0),
                                          (0.0, 1.0, 0.0), (0.5 * W, 0.5 * h), motion=motion),
                          material=side)

    lower = [b.add_wall(walls.Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)), material=rough),
             end_wall(0.0, 1.0, 0.0, zp), end_wall(L, -1.0, 0.0, zp),
             # the lower front wall's top: the upper grains pushed past the box rest on it
             b.add_wall(walls.RectPlate((L + 0.5 * margin, 0.0, zp), (0.0, 0.0, 1.0),
                                        (1.0, 0.0, 0.0), (0.5 * margin, 0.5 * W)),
                        material=side)]
    ring = [end_wall(0.0, 1.0, zp, h_up, ring_motion), end_wall(L, -1.0, zp, h_up, ring_motion),
            # the ring's back wall's bottom: it covers the lower grains the ring uncovers
            b.add_wall(walls.RectPlate((-0.5 * margin, 0.0, zp), (0.0, 0.0, -1.0),
                                       (1.0, 0.0, 0.0), (0.5 * margin, 0.5 * W),
                                       motion=ring_motion), material=side)]
    for y, ny in ((-0.5 * W, 1.0), (0.5 * W, -1.0)):
        b.add_wall(walls.Plane((0.0, y, 0.0), (0.0, ny, 0.0)), material=side)
    # the lid waits above the pour; its motion row is rewritten by the dead-weight
    # operation (active from t = 0 on, so that its velocity is always the one set)
    lid = b.add_wall(walls.RectPlate((0.5 * L, 0.0, top + 0.01), (0.0, 0.0, -1.0),
                                     (1.0, 0.0, 0.0), (0.5 * L, 0.5 * W),
                                     motion=walls.Motion(start=0.0)), material=rough)
    groups = {"lid": lid, "ring": ring, "lower": lower}
    return b.finalize(), grains, n_grains, groups


class DeadWeightLid:
    """The operation that makes the lid a dead weight of load ``load`` [N] (module
    docstring): every call, the mean contact force on all wall groups since the last
    call (impulse / interval), the lid's velocity v += (F_z - N) / M dt with M = N / g,
    capped at ``v_max`` [m/s] (a lid landing from above), and its x velocity ``speed``
    during the shear ``(t0, t1)``; the impulses are also summed per sampling bin for
    the trace."""

    def __init__(self, lid: int, load: float, speed: float, t0: float, t1: float,
                 v_max: float = 0.2):
        self.lid = lid
        self.load = load
        self.mass = load / G
        self.speed = speed
        self.t0, self.t1 = t0, t1
        self.v_max = v_max
        self.v = 0.0
        self.t_prev = None
        self.active = False
        self.impulse = None

    def __call__(self, sim):
        t = sim.t
        imp = np.array(sim.wall_impulse)
        sim.reset_wall_impulse()
        if self.impulse is None:
            self.impulse = np.zeros_like(imp)
        if self.t_prev is not None and t > self.t_prev and self.active:
            h = t - self.t_prev
            self.impulse += imp
            fz = imp[self.lid, 2] / h
            self.v = float(np.clip(self.v + (fz - self.load) / self.mass * h,
                                   -self.v_max, self.v_max))
        self.t_prev = t
        row = sim.state.walls.group_motion[self.lid]
        if self.active:  # before, the lid's approach is set by the test itself
            row[2] = self.v
        row[0] = self.speed if self.t0 - 0.5 * sim.dt <= t < self.t1 - 0.5 * sim.dt else 0.0

    def take(self):
        """The impulses summed since the last take [N s] (ng, 3)."""
        out = self.impulse.copy()
        self.impulse[:] = 0.0
        return out


def run_shear_point(normal_stress: float, seed: int = 0, pairs: dict | None = None,
                    shear_modulus: float | None = None, system=None, apparatus=None,
                    progress=None, dt: float | None = None, threads: int | None = None,
                    n_templates: int = 16, rolling_model: str = "standard",
                    sample_interval: float | None = None) -> ShearPoint:
    """One direct shear test at the lid's normal stress ``normal_stress`` [Pa] (module
    docstring). ``sample_interval`` [s]: the trace's bins (default: 0.1 mm of the
    ring's displacement). Other parameters as :func:`run_shear`."""
    from demcal.dem import Simulation

    app = _apparatus(apparatus)
    sigma0 = check_range("normal_stress", normal_stress, 0.0, 1e6, lo_open=True, finite=True)
    sys_ = resolve_system(system, shear_modulus, pairs)
    sys_.pair_with(app.lid_material, "lid_material")
    check_grain(app, sys_.grain, "apparatus")
    if sample_interval is None:
        sample_interval = 1e-4 / app.speed
    sample_interval = check_range("sample_interval", sample_interval, 1e-5, 0.1)
    wall0 = time.perf_counter()
    model, grains, n_poured, groups = build_shear_model(sys_, app, seed, n_templates,
                                                        rolling_model)
    sim = Simulation(model, dt=dt, threads=threads)
    prog = Progress(progress, f"shear {sigma0:g} Pa")
    L, W, zp = app.box_length, app.box_width, app.plane_z
    area0 = L * W
    t_strike = POUR_S + SETTLE_S
    t_lid = t_strike + RESETTLE_S
    t_shear = t_lid + CONSOLIDATE_S
    t_end = t_shear + app.travel / app.speed
    lid = DeadWeightLid(groups["lid"], sigma0 * area0, app.speed, t_shear, t_end)
    sim.attach(lid, steps=SERVO_STEPS, at_start=True)

    def advance(t_to, every=0.02):
        while sim.t < t_to - 0.5 * sim.dt:
            sim.run(min(t_to, sim.t + every))
            prog({"t": sim.t, "n_bodies": sim.state.n_bodies, "kinetic": kinetic_energy(sim)})

    advance(t_strike)
    st = sim.state
    sim.remove_bodies(np.flatnonzero(st.body_pos[:, 2] > app.fill))
    # the lid comes down while the sample resettles, to half a grain radius above its
    # highest grain (walls move by their velocity only: the contact lists follow them),
    # then falls onto it from rest as the dead weight
    wa = sim.state.walls
    z_top = float(np.max(sim.state.sphere_pos[:, 2] + sim.state.sphere_radius))
    z_goal = z_top + 0.5 * float(np.min(sys_.grain.radii))
    wa.group_motion[groups["lid"], 2] = (z_goal - wa.group_origin[groups["lid"], 2]) / (
        t_lid - sim.t)
    advance(t_lid)
    wa.group_motion[groups["lid"], 2] = 0.0
    lid.active = True
    advance(t_shear)
    mass = np.array(sim.state.body_mass)
    lid_z0 = float(wa.group_origin[groups["lid"], 2])
    bulk = float(mass.sum()) / (area0 * lid_z0)
    lid.take()
    ring = groups["ring"] + [groups["lid"]]
    rows = []
    t_prev = sim.t
    while sim.t < t_end - 0.5 * sim.dt:
        sim.run(min(t_end, sim.t + sample_interval))
        imp = lid.take()
        h = sim.t - t_prev
        t_prev = sim.t
        f = imp / h
        u = app.speed * (sim.t - 0.5 * h - t_shear)  # the mean displacement of the bin
        above = sim.state.body_pos[:, 2] > zp
        w_above = G * float(sim.state.body_mass[above].sum())
        area = (L - u) * W
        rows.append((u, -f[ring, 0].sum() / area, (lid.load + w_above) / area,
                     float(wa.group_origin[groups["lid"], 2]) - lid_z0,
                     f[groups["lower"], 0].sum() / area))
        prog({"t": sim.t, "n_bodies": sim.state.n_bodies, "kinetic": kinetic_energy(sim),
              "note": f"u {1e3 * u:.2f} mm tau/sigma {rows[-1][1] / rows[-1][2]:.3f}"})
    u, tau, sigma, lid_dz, low = (np.array(c) for c in zip(*rows, strict=True))
    ratio = tau / sigma
    peak, k, crit, crit_sd = peak_and_critical(u, ratio, app.travel)
    late = u >= (1.0 - CRITICAL_FRACTION) * app.travel
    point = ShearPoint(
        normal_stress_pa=sigma0, sigma_peak_pa=float(sigma[k]) if k >= 0 else math.nan,
        tau_peak_pa=float(peak * sigma[k]) if k >= 0 else math.nan, ratio_peak=peak,
        phi_peak_deg=math.degrees(math.atan(peak)),
        u_peak_mm=1e3 * float(u[k]) if k >= 0 else math.nan,
        sigma_critical_pa=float(sigma[late].mean()),
        tau_critical_pa=float(tau[late].mean()), ratio_critical=crit,
        ratio_critical_sd=crit_sd, phi_critical_deg=math.degrees(math.atan(crit)),
        dilation_mm=1e3 * float(lid_dz[-1]),
        packing_fraction=bulk / sys_.particle_material.density, bulk_density=bulk,
        shear_lower_ratio=float(low[late].mean() / tau[late].mean()),
        n_grains=int(sim.state.n_bodies), simulated_s=float(sim.t),
        wall_s=time.perf_counter() - wall0, dt_s=float(sim.dt),
        kinetic_energy_j=kinetic_energy(sim), seed=int(seed),
        trace={"u_mm": (1e3 * u).tolist(), "tau_pa": tau.tolist(),
               "sigma_pa": sigma.tolist(), "ratio": ratio.tolist(),
               "lid_mm": (1e3 * lid_dz).tolist(), "lower_tau_pa": low.tolist()})
    prog({"t": sim.t, "n_bodies": sim.state.n_bodies, "kinetic": point.kinetic_energy_j,
          "note": f"phi peak {point.phi_peak_deg:.1f} critical {point.phi_critical_deg:.1f}"},
         force=True)
    return point


def _apparatus(apparatus) -> ShearApparatus:
    if isinstance(apparatus, dict):
        apparatus = apparatus_from_dict(apparatus, "apparatus")
    if apparatus is not None and not isinstance(apparatus, ShearApparatus):
        raise InputError("apparatus", f"expected a ShearApparatus or a table, got "
                         f"{type(apparatus).__name__}")
    return (apparatus or ShearApparatus()).checked()


def run_shear(normal_stresses=NORMAL_STRESSES, seed: int = 0, pairs: dict | None = None,
              shear_modulus: float | None = None, system=None, apparatus=None,
              plate: str | None = None, n_grains: int | None = None, progress=None,
              out_dir: str | None = None, dt: float | None = None,
              threads: int | None = None, n_templates: int = 16,
              rolling_model: str = "standard") -> ShearResult:
    """Run the direct shear test at each normal stress (module docstring) and fit the
    Mohr-Coulomb lines of the peaks and of the critical states.

    Parameters
    ----------
    normal_stresses : sequence of float
        The lid's normal stresses [Pa] (default :data:`NORMAL_STRESSES`), one test each,
        every one on its own pour of the same seed.
    seed : int
        Seeds the grain sizes and the pour.
    pairs, shear_modulus, system
        As :func:`demcal.virtual.level.run_level`: pair overrides, the particle's shear
        modulus [Pa], the study's system (default: the shipped wheat study's).
    apparatus : ShearApparatus or dict, optional
        A dict is a study file's ``[shear]`` table (lengths in mm).
    plate : str, optional
        The lid's and the walls' material (their elasticity; a campaign's plate);
        default the apparatus's ``lid_material``.
    n_grains : int, optional
        Not an input: the box's volume sets it (a campaign passes one; it must be None
        or the number the box takes).
    out_dir : str, optional
        Write ``shear.png`` (the stress ratio over the displacement, the Mohr-Coulomb
        lines) and ``result.json`` there.
    """
    app = _apparatus(apparatus)
    if plate is not None:
        app = replace(app, lid_material=plate).checked()
    stresses = check_normal_stresses(normal_stresses, "normal_stresses")
    sys_ = resolve_system(system, shear_modulus, pairs)
    if n_grains is not None:
        need = grains_to_fill(app.box_length * app.box_width * app.fill, sys_.grain,
                              PACKING_GUESS, OVERFILL)
        if int(n_grains) != need:  # a campaign passes its [virtual_test] n_grains
            raise InputError("n_grains", f"the shear box pours {need} grains for its "
                             f"volume, got {n_grains}: give none, or {need}")
    wall0 = time.perf_counter()
    points = [run_shear_point(s, seed=seed, system=sys_, apparatus=app, progress=progress,
                              dt=dt, threads=threads, n_templates=n_templates,
                              rolling_model=rolling_model) for s in stresses]
    peak = coulomb_fit([p.sigma_peak_pa for p in points], [p.tau_peak_pa for p in points])
    crit = coulomb_fit([p.sigma_critical_pa for p in points],
                       [p.tau_critical_pa for p in points])
    grains = sample_grains(sys_.grain, seed, n_templates)
    result = ShearResult(
        phi_peak_deg=peak.phi_deg, phi_peak_se_deg=peak.phi_se_deg,
        phi_critical_deg=crit.phi_deg, phi_critical_se_deg=crit.phi_se_deg,
        peak=peak.to_dict(), critical=crit.to_dict(), points=[p.to_dict() for p in points],
        wall_s=time.perf_counter() - wall0, n_grains=points[0].n_grains,
        simulated_s=float(sum(p.simulated_s for p in points)), dt_s=points[0].dt_s,
        kinetic_energy_j=max(p.kinetic_energy_j for p in points),
        plate=app.lid_material, seed=int(seed),
        shear_modulus=sys_.particle_material.shear_modulus,
        apparatus=apparatus_to_dict(app), pairs={k: dict(v) for k, v in sys_.pairs.items()},
        **described(sys_, grains))
    if out_dir:
        _write_outputs(result, out_dir)
    return result


def _write_outputs(result: ShearResult, out_dir: str) -> None:
    """``shear.png`` (the stress ratio of each test over the displacement; the peaks and
    critical states on the Mohr-Coulomb plane with the fitted lines) and
    ``result.json``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for i, p in enumerate(result.points):
        tr = p["trace"]
        a1.plot(tr["u_mm"], tr["ratio"], lw=0.8, color=f"C{i}",
                label=f"{p['normal_stress_pa']:g} Pa: peak {p['phi_peak_deg']:.1f}, "
                      f"critical {p['phi_critical_deg']:.1f} deg")
        a2.plot(p["sigma_peak_pa"], p["tau_peak_pa"], "o", color=f"C{i}")
        a2.plot(p["sigma_critical_pa"], p["tau_critical_pa"], "s", mfc="none", color=f"C{i}")
    travel = result.apparatus.get("travel_mm")  # the window peak_and_critical averages
    if travel:
        a1.axvspan((1.0 - CRITICAL_FRACTION) * travel, travel, color="0.9", zorder=0,
                   label="the critical state's window")
    # the critical states lie at a higher sigma than the peaks (the area shrinks)
    smax = 1.1 * max(max(p["sigma_peak_pa"], p["sigma_critical_pa"]) for p in result.points)
    for fit, ls, what in ((result.peak, "-", "peak"), (result.critical, "--", "critical")):
        se = fit["phi_se_deg"]
        err = f" +- {se:.1f}" if math.isfinite(se) else " (one test: no standard error)"
        a2.plot([0, smax], [0, smax * math.tan(math.radians(fit["phi_deg"]))], ls, color="k",
                lw=0.8, label=f"{what}: phi {fit['phi_deg']:.1f}{err} deg")
    a1.set_xlabel("ring displacement [mm]")
    a1.set_ylabel("tau / sigma [-]")
    a1.legend(fontsize=7)
    a1.grid(alpha=0.3)
    a2.set_xlabel("sigma on the plane [Pa]")
    a2.set_ylabel("tau [Pa]")
    a2.set_xlim(0, smax)
    a2.set_ylim(0, None)
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3)
    fig.suptitle(f"direct shear: {result.particle.get('name', '')} "
                 f"({result.particle.get('n_spheres', '?')}-sphere grains)", fontsize=9)
    fig.tight_layout()
    png = os.path.join(out_dir, "shear.png")
    fig.savefig(png, dpi=120)
    plt.close(fig)
    result.files.update({"shear_png": png, "result_json": os.path.join(out_dir,
                                                                       "result.json")})
    with open(result.files["result_json"], "w") as fh:
        json.dump(result.to_dict(), fh, indent=2)
