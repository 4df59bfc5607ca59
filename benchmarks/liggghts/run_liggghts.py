"""Drive LIGGGHTS 3.8 (``/usr/bin/liggghts``) on demcal's reference cases.

Each case writes a LIGGGHTS input deck (plus STL walls, written with trimesh from
demcal's own wall classes) into a work directory, runs LIGGGHTS, and returns wall time
and parsed results as a plain dict. The contact law is LIGGGHTS' ``hertz`` normal,
``history`` tangential and ``cdt`` rolling model (RVD / type A in demcal's terms); its
damping is the same EDEM-style law, derived from the restitution coefficient.

Cases::

    impact_plate(e)      one sphere onto a steel plane: rebound ratio and contact time
    impact_sphere(e)     two equal spheres head-on: restitution from relative velocities
    pile(n)              a monodisperse sphere pile poured onto a plate: height and angle
    funnel(threads=1)    the issue-3 reference case: 600 7-sphere grains (fix multisphere)
                         through a conical funnel onto a plate, 2.0 s simulated

Use from another script (e.g. ``benchmarks/bench_funnel.py``)::

    import importlib.util, pathlib
    p = pathlib.Path(__file__).parent / "liggghts" / "run_liggghts.py"
    spec = importlib.util.spec_from_file_location("run_liggghts", p)
    run_liggghts = importlib.util.module_from_spec(spec); spec.loader.exec_module(run_liggghts)
    if run_liggghts.available():
        print(run_liggghts.funnel(threads=1)["wall_s"])

or from the command line: ``python benchmarks/liggghts/run_liggghts.py funnel --threads 1``.

Multi-sphere grains: Debian's LIGGGHTS-PUBLIC 3.8 ships ``fix multisphere`` and
``fix particletemplate/multisphere`` (``liggghts -h`` lists them), so the funnel case
uses real rigid clumps, as demcal and EDEM do. LIGGGHTS computes the clump's mass and
inertia itself (Monte Carlo, ``ntry`` samples) from the same sphere list.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

LIGGGHTS = "liggghts"

#: materials of the reference case (SI): shear modulus, Poisson ratio, density
WHEAT = {"G": 1e7, "nu": 0.29, "rho": 1350.0}
STEEL = {"G": 7.9e10, "nu": 0.3, "rho": 7865.0}
#: contact pairs (restitution, static friction, rolling friction)
WHEAT_WHEAT = (0.52, 0.53, 0.04)
WHEAT_STEEL = (0.472, 0.494, 0.113)
STEEL_STEEL = (0.5, 0.5, 0.05)  # never used (no steel particles); LIGGGHTS wants a value

# the reference case's grain and funnel, shared with demcal's own benchmark so that both
# codes run exactly the same case
from demcal.dem.reference import FUNNEL, GRAIN_CENTRES, GRAIN_RADII  # noqa: E402

# primes (LIGGGHTS wants prime seeds > 10000)
_SEEDS = (15485863, 32452843, 49979687, 67867967, 86028121)


def _is_prime(n: int) -> bool:
    return n > 1 and all(n % k for k in range(2, math.isqrt(n) + 1))


def seeds_for(seed: int) -> tuple[int, ...]:
    """The deck's five random seeds for run ``seed``: the fixed ``_SEEDS`` for 0, else the
    first primes above ``_SEEDS[i] + 1000 seed`` (another factory, the same case)."""
    if int(seed) == 0:
        return _SEEDS
    out = []
    for base in _SEEDS:
        n = base + 1000 * int(seed)
        while not _is_prime(n):
            n += 1
        out.append(n)
    return tuple(out)


def available() -> bool:
    """True when the ``liggghts`` executable is on PATH."""
    return shutil.which(LIGGGHTS) is not None


def young(m):
    """E = 2 G (1 + nu) [Pa]."""
    return 2.0 * m["G"] * (1.0 + m["nu"])


def rayleigh_time_step(radius, m):
    """T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766) [s]."""
    return math.pi * radius * math.sqrt(m["rho"] / m["G"]) / (0.1631 * m["nu"] + 0.8766)


def hertz_contact_time(m_eff, r_eff, e_eff, v):
    """Undamped Hertz contact duration 2.87 (m*^2 / (R* E*^2 v))^(1/5) [s]."""
    return 2.87 * (m_eff**2 / (r_eff * e_eff**2 * v)) ** 0.2


def effective_modulus(a, b):
    """1/E* = (1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b."""
    return 1.0 / ((1 - a["nu"] ** 2) / young(a) + (1 - b["nu"] ** 2) / young(b))


# --- deck pieces ---------------------------------------------------------------------


def _materials(pp=WHEAT_WHEAT, pw=WHEAT_STEEL, ww=STEEL_STEEL, particle=WHEAT, wall=STEEL):
    """Type 1 = particle material, type 2 = wall material."""
    e = f"{pp[0]} {pw[0]} {pw[0]} {ww[0]}"
    mu = f"{pp[1]} {pw[1]} {pw[1]} {ww[1]}"
    mur = f"{pp[2]} {pw[2]} {pw[2]} {ww[2]}"
    return f"""fix m1 all property/global youngsModulus peratomtype &
    {young(particle):.6g} {young(wall):.6g}
fix m2 all property/global poissonsRatio peratomtype {particle["nu"]} {wall["nu"]}
fix m3 all property/global coefficientRestitution peratomtypepair 2 {e}
fix m4 all property/global coefficientFriction peratomtypepair 2 {mu}
fix m5 all property/global coefficientRollingFriction peratomtypepair 2 {mur}
"""


_MODEL = "model hertz tangential history rolling_friction cdt"


def _head(lo, hi, skin):
    return f"""atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
hard_particles yes
region domain block {lo[0]} {hi[0]} {lo[1]} {hi[1]} {lo[2]} {hi[2]} units box
create_box 2 domain
neighbor {skin} bin
neigh_modify delay 0
"""


def run_deck(deck: str, workdir: Path, threads: int = 1, timeout: float | None = None):
    """Write ``in.deck`` into workdir, run LIGGGHTS (MPI ranks when threads > 1).

    Returns (stdout text, wall seconds); ``run_deck.last_cpu_s`` holds the CPU seconds
    LIGGGHTS used (user + system, all ranks). Raises RuntimeError with the tail of the
    output if LIGGGHTS fails.
    """
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "in.deck").write_text(deck)
    exe = shutil.which(LIGGGHTS)
    if exe is None:
        raise RuntimeError("liggghts is not installed (not on PATH)")
    cmd = [exe, "-in", "in.deck", "-log", "log.liggghts", "-echo", "none", "-nocite"]
    if threads > 1:
        cmd = ["mpirun", "--oversubscribe", "-np", str(threads), *cmd]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    if threads > 1 and hasattr(os, "geteuid") and os.geteuid() == 0:
        # Open MPI refuses to start as root (containers) unless told twice
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(
        cmd, cwd=workdir, capture_output=True, text=True, timeout=timeout, env=env
    )
    wall = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU seconds of LIGGGHTS (all ranks): on a shared machine wall time also counts
    # the time other jobs held the cores, CPU time does not
    run_deck.last_cpu_s = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    out = proc.stdout + proc.stderr
    if proc.returncode != 0 or "ERROR" in out:
        raise RuntimeError(f"LIGGGHTS failed (rc {proc.returncode}):\n{out[-3000:]}")
    return out, wall


def _results(out):
    """Parse lines ``RESULT key value`` printed by the decks."""
    res = {}
    for m in re.finditer(r"^RESULT (\S+) (\S+)", out, re.M):
        res[m.group(1)] = float(m.group(2))
    return res


def _loop_time(out):
    m = re.findall(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", out)
    return [(float(a), int(b), int(c), int(d)) for a, b, c, d in m]


def _workdir(workdir, name):
    if workdir is not None:
        return Path(workdir)
    return Path(tempfile.mkdtemp(prefix=f"demcal-liggghts-{name}-"))


# --- single impacts ------------------------------------------------------------------


def impact_plate(e, v=1.0, radius=2e-3, mu=0.5, mur=0.1, dt=None, workdir=None, keep=False,
                 gap=None):
    """A wheat sphere hits a steel plane (zplane primitive) normally at ``v`` [m/s],
    starting ``gap`` [m] above it (default 2 % of the radius; the gap sets where within
    a step the contact begins).

    Returns dict(e_in, rebound_ratio = v_out/v_in, contact_time [s] (overlap > 0),
    contact_time_theory [s] (undamped Hertz), wall_s).
    """
    wd = _workdir(workdir, "plate")
    tr = rayleigh_time_step(radius, WHEAT)
    dt = dt if dt is not None else tr / 100.0
    m = WHEAT["rho"] * 4.0 / 3.0 * math.pi * radius**3
    e_star = effective_modulus(WHEAT, STEEL)
    tc = hertz_contact_time(m, radius, e_star, v)
    gap = 0.02 * radius if gap is None else float(gap)
    n_steps = int(math.ceil((gap / v + 3.0 * tc) / dt))
    pair = (e, mu, mur)
    lo = (-4 * radius, -4 * radius, -radius)
    hi = (4 * radius, 4 * radius, 6 * radius)
    deck = (
        _head(lo, hi, 0.5 * radius)
        + _materials(pair, pair, pair)
        + f"""
pair_style gran {_MODEL}
pair_coeff * *
timestep {dt:.6g}
fix wall all wall/gran {_MODEL} primitive type 2 zplane 0.0
create_atoms 1 single 0 0 {radius + gap:.9g} units box
set atom 1 diameter {2 * radius:.9g} density {WHEAT["rho"]}
velocity all set 0 0 {-v} units box
fix integr all nve/sphere
variable vz equal vz[1]
variable z equal z[1]
variable t equal step*dt
fix traj all print 1 "${{t}} ${{z}} ${{vz}}" file traj.txt screen no
thermo 1000
run {n_steps}
print "RESULT vz ${{vz}}"
"""
    )
    out, wall = run_deck(deck, wd)
    res = _results(out)
    traj = np.loadtxt(wd / "traj.txt", comments="#")
    touching = traj[traj[:, 1] < radius]
    t_contact = touching[-1, 0] - touching[0, 0] + dt if len(touching) else 0.0
    if not keep and workdir is None:
        shutil.rmtree(wd, ignore_errors=True)
    return {
        "e_in": e,
        "rebound_ratio": res["vz"] / v,
        "contact_time": t_contact,
        "contact_time_theory": tc,
        "dt": dt,
        "wall_s": wall,
    }


def impact_sphere(e, v=1.0, radius=2e-3, mu=0.5, mur=0.1, dt=None, workdir=None, keep=False):
    """Two equal wheat spheres approach head-on at relative speed ``v`` [m/s].

    Returns dict(e_in, restitution = -(v1' - v2')/(v1 - v2), contact_time, theory, wall_s).
    """
    wd = _workdir(workdir, "sphere")
    tr = rayleigh_time_step(radius, WHEAT)
    dt = dt if dt is not None else tr / 100.0
    m = WHEAT["rho"] * 4.0 / 3.0 * math.pi * radius**3
    e_star = effective_modulus(WHEAT, WHEAT)
    tc = hertz_contact_time(0.5 * m, 0.5 * radius, e_star, v)
    gap = 0.02 * radius
    n_steps = int(math.ceil((gap / v + 3.0 * tc) / dt))
    pair = (e, mu, mur)
    x0 = radius + 0.5 * gap
    lo = (-6 * radius, -3 * radius, -3 * radius)
    hi = (6 * radius, 3 * radius, 3 * radius)
    deck = (
        _head(lo, hi, 0.5 * radius)
        + _materials(pair, pair, pair)
        + f"""
pair_style gran {_MODEL}
pair_coeff * *
timestep {dt:.6g}
create_atoms 1 single {-x0:.9g} 0 0 units box
create_atoms 1 single {x0:.9g} 0 0 units box
set group all diameter {2 * radius:.9g} density {WHEAT["rho"]}
group a id 1
group b id 2
velocity a set {0.5 * v} 0 0 units box
velocity b set {-0.5 * v} 0 0 units box
fix integr all nve/sphere
variable v1 equal vx[1]
variable v2 equal vx[2]
variable dx equal x[2]-x[1]
variable t equal step*dt
fix traj all print 1 "${{t}} ${{dx}}" file traj.txt screen no
thermo 1000
run {n_steps}
print "RESULT v1 ${{v1}}"
print "RESULT v2 ${{v2}}"
"""
    )
    out, wall = run_deck(deck, wd)
    res = _results(out)
    traj = np.loadtxt(wd / "traj.txt", comments="#")
    touching = traj[traj[:, 1] < 2 * radius]
    t_contact = touching[-1, 0] - touching[0, 0] + dt if len(touching) else 0.0
    if not keep and workdir is None:
        shutil.rmtree(wd, ignore_errors=True)
    return {
        "e_in": e,
        "restitution": -(res["v1"] - res["v2"]) / v,
        "contact_time": t_contact,
        "contact_time_theory": tc,
        "dt": dt,
        "wall_s": wall,
    }


# --- STL walls -----------------------------------------------------------------------


def write_funnel_stl(workdir, resolution=96, rings=1):
    """Write cone.stl and plate.stl (metres) from demcal's own wall classes.

    ``rings`` > 1 splits the cone along its axis into that many bands, so its
    triangles are less slender (LIGGGHTS warns about "highly skewed" elements).
    """
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
    from demcal.dem import walls

    f = FUNNEL
    length = f["top_z"] - f["outlet_z"]
    cone = walls.Cone(
        (0.0, 0.0, 0.5 * (f["top_z"] + f["outlet_z"])),
        (0, 0, 1),
        f["outlet_radius"],
        f["top_radius"],
        length,
    )
    h = f["plate_half_width"]
    plate = walls.RectPlate((0, 0, 0), (0, 0, 1), (1, 0, 0), (h, h))
    if rings <= 1:
        walls.to_mesh(cone, resolution).save_stl(Path(workdir) / "cone.stl")
    else:
        walls.Mesh(*_banded_cone(cone, resolution, rings)).save_stl(Path(workdir) / "cone.stl")
    # LIGGGHTS rejects a plate of two huge triangles ("Mesh error ... dimensions too
    # small"); a 20 x 20 grid of 1 cm squares imports fine and bins well
    walls.Mesh(*_grid_plate(h, 20)).save_stl(Path(workdir) / "plate.stl")
    return cone, plate


def _banded_cone(cone, resolution, rings):
    """World triangles of a cone frustum split into ``rings`` bands along the axis."""
    from demcal.dem.rotation import quat_to_matrix

    a = np.linspace(0.0, 2 * np.pi, resolution, endpoint=False)
    t = np.linspace(0.0, 1.0, rings + 1)
    rad = cone.radius_bottom + t * (cone.radius_top - cone.radius_bottom)
    z = -0.5 * cone.length + t * cone.length
    v = np.array(
        [[r * np.cos(p), r * np.sin(p), zz] for r, zz in zip(rad, z, strict=True) for p in a]
    )
    faces = []
    for k in range(rings):
        for i in range(resolution):
            j = (i + 1) % resolution
            p0, p1 = k * resolution + i, k * resolution + j
            q0, q1 = p0 + resolution, p1 + resolution
            faces += [[p0, p1, q1], [p0, q1, q0]]
    return v @ quat_to_matrix(cone.quat).T + cone.origin, np.array(faces)


def _grid_plate(h, n):
    """Square z = 0 plate of half width h as an n x n grid of triangle pairs."""
    x = np.linspace(-h, h, n + 1)
    gx, gy = np.meshgrid(x, x)
    v = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    f = np.vstack(
        [np.column_stack([a, a + 1, a + n + 2]), np.column_stack([a, a + n + 2, a + n + 1])]
    )
    return v, f


# --- pile angle ----------------------------------------------------------------------


def flank_angle(pos, radius, centre=(0.0, 0.0), n_bins=30, band=(0.2, 0.8)):
    """Angle of a conical pile [deg] from sphere positions (n, 3) and radii.

    The top surface h(r) is the 95th percentile of sphere tops in each radial bin
    around ``centre``; a straight line is fitted to h(r) where h lies between
    max(0.2 h_max, 3 r_max) and 0.8 h_max: the flank, away from the rounded top and
    from the toe, where grains that rolled away lie one layer thick (top at about
    2 r_max) and would flatten the fit. Returns (angle_deg, height_m, base_radius_m).
    """
    pos = np.asarray(pos).reshape(-1, 3)
    if len(pos) < 10:
        return float("nan"), float("nan"), float("nan")
    rad = np.broadcast_to(np.asarray(radius, dtype=float), (len(pos),))
    r = np.hypot(pos[:, 0] - centre[0], pos[:, 1] - centre[1])
    top = pos[:, 2] + rad
    r_max = np.quantile(r, 0.98)
    edges = np.linspace(0.0, r_max, n_bins + 1)
    idx = np.clip(np.digitize(r, edges) - 1, 0, n_bins - 1)
    h = np.full(n_bins, np.nan)
    for k in range(n_bins):
        sel = idx == k
        if sel.sum() >= 3:
            h[k] = np.quantile(top[sel], 0.95)
    mid = 0.5 * (edges[1:] + edges[:-1])
    ok = np.isfinite(h)
    h_max = np.nanmax(h)
    lower = max(band[0] * h_max, 3.0 * float(rad.max()))
    flank = ok & (h > lower) & (h < band[1] * h_max)
    if flank.sum() < 3:
        return float("nan"), float(h_max), float(r_max)
    slope, icpt = np.polyfit(mid[flank], h[flank], 1)
    base = -icpt / slope if slope < 0 else float("nan")
    return float(math.degrees(math.atan(-slope))), float(h_max), float(base)


def _read_last_dump(path):
    """Last snapshot of a LIGGGHTS custom dump: dict column -> array."""
    lines = Path(path).read_text().splitlines()
    starts = [i for i, s in enumerate(lines) if s.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise RuntimeError(f"no snapshot in {path}")
    s = starts[-1]
    n = int(lines[s + 3])
    cols = lines[s + 8].split()[2:]
    data = np.array([list(map(float, ln.split())) for ln in lines[s + 9 : s + 9 + n]])
    data = data.reshape(n, len(cols))
    return {c: data[:, k] for k, c in enumerate(cols)}


# --- monodisperse pile ---------------------------------------------------------------


#: a steel fence (vertical cylinder) around the pile keeps spheres that roll away on the
#: plate inside the domain, identically in LIGGGHTS and demcal (none is lost)
PILE_FENCE_RADIUS = 0.11


def pile(
    n=3000,
    radius=1.5e-3,
    t_end=2.0,
    dt_fraction=0.2,
    rate=3000.0,
    threads=1,
    pair=WHEAT_WHEAT,
    wall_pair=WHEAT_STEEL,
    workdir=None,
    keep=False,
):
    """Pour ``n`` wheat spheres of ``radius`` [m] from a 15 mm-radius tube onto a plate.

    Spheres enter at ``rate`` [1/s] in a cylinder 60-80 mm above a steel plane
    (falling ~0.05 m) fenced by a steel cylinder of radius 0.11 m, and the run goes
    on to ``t_end`` [s] so the pile settles.
    Returns dict(angle_deg, height_m, base_radius_m, n_spheres, steps, wall_s,
    sphere_steps_per_s, dt).
    """
    wd = _workdir(workdir, "pile")
    dt = dt_fraction * rayleigh_time_step(radius, WHEAT)
    n_steps = int(round(t_end / dt))
    every = max(1, int(round(0.01 / dt)))
    lo = (-0.12, -0.12, -0.005)
    hi = (0.12, 0.12, 0.1)
    deck = (
        _head(lo, hi, 0.6 * radius)
        + _materials(pair, wall_pair)
        + f"""
pair_style gran {_MODEL}
pair_coeff * *
timestep {dt:.6g}
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix floor all wall/gran {_MODEL} primitive type 2 zplane 0.0
fix fence all wall/gran {_MODEL} primitive type 2 zcylinder {PILE_FENCE_RADIUS} 0.0 0.0
fix pts all particletemplate/sphere {_SEEDS[0]} atom_type 1 &
    density constant {WHEAT["rho"]} radius constant {radius}
fix pdd all particledistribution/discrete {_SEEDS[1]} 1 pts 1.0
region feed cylinder z 0 0 0.015 0.06 0.08 units box
fix ins all insert/rate/region seed {_SEEDS[2]} distributiontemplate pdd &
    nparticles {n} particlerate {rate} insert_every {every} overlapcheck yes all_in yes &
    vel constant 0 0 -0.5 region feed ntry_mc 10000
fix integr all nve/sphere
compute ke all ke
thermo_style custom step atoms c_ke
thermo_modify lost ignore norm no
thermo {max(1, n_steps // 20)}
dump d1 all custom {n_steps} pile.dump id x y z radius
run {n_steps}
"""
    )
    out, wall = run_deck(deck, wd, threads=threads)
    snap = _read_last_dump(wd / "pile.dump")
    pos = np.column_stack([snap["x"], snap["y"], snap["z"]])
    on_plate = pos[:, 2] > -radius
    angle, height, base = flank_angle(pos[on_plate], snap["radius"][on_plate])
    loops = _loop_time(out)
    atoms = loops[-1][3] if loops else len(pos)
    if not keep and workdir is None:
        shutil.rmtree(wd, ignore_errors=True)
    return {
        "angle_deg": angle,
        "height_m": height,
        "base_radius_m": base,
        "n_spheres": int(on_plate.sum()),
        "atoms_at_end": atoms,
        "steps": n_steps,
        "dt": dt,
        "wall_s": wall,
        "cpu_s": run_deck.last_cpu_s,
        "sphere_steps_per_s": atoms * n_steps / wall,
    }


# --- the funnel reference case -------------------------------------------------------


def funnel(
    threads=1,
    n_grains=None,
    t_end=None,
    template=None,
    workdir=None,
    keep=False,
    stl_resolution=96,
    cone_rings=1,
    plate="mesh",
    seed=0,
):
    """Run the issue-3 funnel reference case in LIGGGHTS; returns a dict.

    600 grains of 7 spheres (``GRAIN_CENTRES``/``GRAIN_RADII`` or ``template`` =
    (centres (7, 3), radii (7,)) [m]) from a factory at the top of the cone at 1000/s,
    2.0 s simulated, dt = 20 % of the Rayleigh step of the smallest sphere, wheat-wheat
    and wheat-steel pairs of the study, hertz + history + cdt rolling friction; cone
    and plate as STL meshes (``fix mesh/surface``), grains as ``fix multisphere`` clumps.

    ``seed``: the factory's and the size distribution's random seeds (:func:`seeds_for`;
    0 the fixed deck of the timings).

    Returns dict(wall_s, cpu_s, inserted (grains), loop_s, steps, dt, spheres and grains
    (at the end: LIGGGHTS drops grains that leave the domain), sphere_steps_per_s,
    threads, angle_deg, height_m, base_radius_m, seed, final (sphere positions (n, 3)
    and radii (n,) [m] of the last snapshot), workdir (if kept)).
    """
    sd = seeds_for(seed)
    f = FUNNEL
    n_grains = int(f["n_grains"] if n_grains is None else n_grains)
    t_end = float(f["t_end"] if t_end is None else t_end)
    centres, radii = (GRAIN_CENTRES, GRAIN_RADII) if template is None else template
    centres = np.asarray(centres, float)
    radii = np.asarray(radii, float)
    wd = _workdir(workdir, "funnel")
    wd.mkdir(parents=True, exist_ok=True)
    if plate not in ("mesh", "primitive"):
        raise ValueError(f"plate: expected 'mesh' or 'primitive', got {plate!r}")
    write_funnel_stl(wd, stl_resolution, cone_rings)
    with open(wd / "grain.ms", "w") as fh:
        for c, r in zip(centres, radii, strict=True):
            fh.write(f"{c[0]:.9g} {c[1]:.9g} {c[2]:.9g} {r:.9g}\n")
    dt = f["dt_fraction"] * rayleigh_time_step(float(radii.min()), WHEAT)
    n_steps = int(round(t_end / dt))
    every = max(1, int(round(f["insert_every_s"] / dt)))
    h = f["plate_half_width"]
    lo = (-h - 0.01, -h - 0.01, -0.01)
    hi = (h + 0.01, h + 0.01, f["top_z"] + 0.01)
    z0, z1 = f["factory_z"]
    vx, vy, vz = f["velocity"]
    if plate == "mesh":
        plate_lines = (
            "fix plate all mesh/surface file plate.stl type 2 scale 1.0\n"
            f"fix walls all wall/gran {_MODEL} mesh n_meshes 2 meshes cone plate"
        )
    else:  # infinite z = 0 plane: LIGGGHTS' cheapest wall, like demcal's walls.Plane
        plate_lines = (
            f"fix walls all wall/gran {_MODEL} mesh n_meshes 1 meshes cone\n"
            f"fix floor all wall/gran {_MODEL} primitive type 2 zplane 0.0"
        )
    deck = (
        _head(lo, hi, float(radii.min()))
        + _materials()
        + f"""
pair_style gran {_MODEL}
pair_coeff * *
timestep {dt:.6g}
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix cone all mesh/surface file cone.stl type 2 scale 1.0
{plate_lines}
fix pts all particletemplate/multisphere {sd[0]} atom_type 1 &
    density constant {WHEAT["rho"]} nspheres {len(radii)} ntry 1000000 &
    spheres file grain.ms scale 1.0 type 1
fix pdd all particledistribution/discrete {sd[1]} 1 pts 1.0
region feed cylinder z 0 0 {f["factory_radius"]} {z0} {z1} units box
fix ms all multisphere
fix ins all insert/rate/region seed {sd[2]} distributiontemplate pdd &
    nparticles {n_grains} particlerate {f["rate"]} insert_every {every} &
    overlapcheck yes all_in yes orientation random vel constant {vx} {vy} {vz} &
    region feed ntry_mc 10000
compute ke all ke
thermo_style custom step atoms c_ke
thermo_modify lost ignore norm no
thermo {max(1, n_steps // 20)}
dump d1 all custom {n_steps} final.dump id mol x y z radius
run {n_steps}
"""
    )
    out, wall = run_deck(deck, wd, threads=threads)
    loops = _loop_time(out)
    loop_s, _, steps, atoms = loops[-1] if loops else (float("nan"), threads, n_steps, 0)
    inserted = re.findall(r"a total of (\d+) particle templates", out)
    res = {
        "wall_s": wall,
        "cpu_s": run_deck.last_cpu_s,
        "inserted": int(inserted[-1]) if inserted else 0,
        "loop_s": loop_s,
        "steps": steps,
        "dt": dt,
        "spheres": atoms,
        "grains": atoms // len(radii),
        "sphere_steps_per_s": atoms * steps / wall if wall > 0 else float("nan"),
        "threads": threads,
        "seed": int(seed),
    }
    try:
        snap = _read_last_dump(wd / "final.dump")
        pos = np.column_stack([snap["x"], snap["y"], snap["z"]])
        below = (pos[:, 2] < f["outlet_z"] - 0.005) & (pos[:, 2] > -0.005)
        a, hgt, base = flank_angle(pos[below], snap["radius"][below])
        res.update(angle_deg=a, height_m=hgt, base_radius_m=base,
                   final={"sphere_pos": pos, "sphere_radius": snap["radius"]})
    except (RuntimeError, OSError, ValueError):
        pass
    if keep or workdir is not None:
        res["workdir"] = str(wd)
    else:
        shutil.rmtree(wd, ignore_errors=True)
    return res


# --- the same cases in demcal (for the cross-check) ------------------------------------


def _demcal_builder(pair, wall_pair, gravity=(0.0, 0.0, -9.81), domain=None):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
    from demcal.dem import Material, ModelBuilder

    b = ModelBuilder(gravity=gravity, rolling_model="rvd", domain=domain)
    b.add_material(
        Material("wheat", shear_modulus=WHEAT["G"], poisson_ratio=WHEAT["nu"], density=WHEAT["rho"])
    )
    b.add_material(
        Material("steel", shear_modulus=STEEL["G"], poisson_ratio=STEEL["nu"], density=STEEL["rho"])
    )
    b.set_pair(
        "wheat", "wheat", restitution=pair[0], static_friction=pair[1], rolling_friction=pair[2]
    )
    b.set_pair(
        "wheat",
        "steel",
        restitution=wall_pair[0],
        static_friction=wall_pair[1],
        rolling_friction=wall_pair[2],
    )
    return b


def demcal_impact(e, target="plate", v=1.0, radius=2e-3, mu=0.5, mur=0.1):
    """impact_plate / impact_sphere in demcal (rvd rolling = LIGGGHTS cdt, dt = T_R/100).

    Returns dict(e_in, rebound_ratio or restitution, wall_s).
    """
    from demcal.dem import Simulation, walls

    b = _demcal_builder((e, mu, mur), (e, mu, mur), gravity=(0.0, 0.0, 0.0))
    tid = b.add_template(np.zeros((1, 3)), [radius], material="wheat")
    gap = 0.02 * radius
    if target == "plate":
        b.add_wall(walls.Plane((0, 0, 0), (0, 0, 1)), material="steel")
        b.add_body(tid, (0, 0, radius + gap), velocity=(0, 0, -v))
    else:
        b.add_body(tid, (-radius - gap / 2, 0, 0), velocity=(v / 2, 0, 0))
        b.add_body(tid, (radius + gap / 2, 0, 0), velocity=(-v / 2, 0, 0))
    model = b.finalize()
    sim = Simulation(model, dt=rayleigh_time_step(radius, WHEAT) / 100)
    t0 = time.perf_counter()
    sim.run(gap / v + 5e-4)
    wall = time.perf_counter() - t0
    vel = sim.state.body_vel
    if target == "plate":
        return {"e_in": e, "rebound_ratio": float(vel[0, 2] / v), "wall_s": wall}
    return {"e_in": e, "restitution": float(-(vel[0, 0] - vel[1, 0]) / v), "wall_s": wall}


def demcal_pile(
    n=3000,
    radius=1.5e-3,
    t_end=2.0,
    dt_fraction=0.2,
    rate=3000.0,
    pair=WHEAT_WHEAT,
    wall_pair=WHEAT_STEEL,
    threads=None,
    seed=0,
):
    """:func:`pile` in demcal: same feed cylinder, rate, floor, pairs and rvd rolling."""
    from demcal.dem import Factory, Simulation, walls
    from demcal.dem.factory import CylinderRegion

    b = _demcal_builder(pair, wall_pair, domain=((-0.12, -0.12, -0.005), (0.12, 0.12, 0.1)))
    tid = b.add_template(np.zeros((1, 3)), [radius], material="wheat")
    b.add_wall(walls.Plane((0, 0, 0), (0, 0, 1)), material="steel")
    fence = walls.Cylinder((0, 0, 0.045), (0, 0, 1), PILE_FENCE_RADIUS, 0.1, inside=True)
    b.add_wall(fence, material="steel")
    b.add_factory(
        Factory(
            CylinderRegion((0, 0, 0.07), (0, 0, 1), 0.015, 0.02),
            rate=rate,
            total=n,
            templates=[tid],
            velocity=(0, 0, -0.5),
            seed=seed,
        )
    )
    model = b.finalize()
    sim = Simulation(model, dt=dt_fraction * rayleigh_time_step(radius, WHEAT), threads=threads)
    t0 = time.perf_counter()
    sim.run(t_end)
    wall = time.perf_counter() - t0
    pos = sim.state.sphere_pos
    on = pos[:, 2] > -radius
    angle, height, base = flank_angle(pos[on], sim.state.sphere_radius[on])
    return {
        "angle_deg": angle,
        "height_m": height,
        "base_radius_m": base,
        "n_spheres": int(on.sum()),
        "steps": sim.step_count,
        "wall_s": wall,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("case", choices=["impact", "pile", "funnel"])
    p.add_argument("--threads", type=int, default=1, help="MPI ranks")
    p.add_argument("--n", type=int, default=None, help="spheres (pile) or grains (funnel)")
    p.add_argument("--t-end", type=float, default=None)
    p.add_argument("--keep", default=None, help="work directory to keep")
    p.add_argument("--compare", action="store_true", help="also run the case in demcal")
    p.add_argument("--plate", choices=["mesh", "primitive"], default="mesh", help="funnel plate")
    p.add_argument("--cone-rings", type=int, default=1, help="funnel cone bands along the axis")
    p.add_argument("--seed", type=int, default=0, help="funnel: the deck's random seeds")
    a = p.parse_args(argv)
    if not available():
        print("liggghts not found on PATH", file=sys.stderr)
        return 1
    if a.case == "impact":
        rows = []
        for e in (0.2, 0.5, 0.9, 1.0):
            rows.append({"case": "plate", **impact_plate(e)})
            rows.append({"case": "sphere", **impact_sphere(e)})
            if a.compare:
                rows[-2]["demcal"] = demcal_impact(e, "plate")["rebound_ratio"]
                rows[-1]["demcal"] = demcal_impact(e, "sphere")["restitution"]
        print(json.dumps(rows, indent=1))
    elif a.case == "pile":
        kw = {"threads": a.threads, "workdir": a.keep}
        if a.n:
            kw["n"] = a.n
        if a.t_end:
            kw["t_end"] = a.t_end
        out = {"liggghts": pile(**kw)}
        if a.compare:
            kw.pop("workdir")
            kw.pop("threads")
            out["demcal"] = demcal_pile(threads=a.threads, **kw)
        print(json.dumps(out, indent=1))
    else:
        res = funnel(threads=a.threads, n_grains=a.n, t_end=a.t_end, workdir=a.keep,
                     plate=a.plate, cone_rings=a.cone_rings, seed=a.seed)
        res.pop("final", None)  # the arrays: for scripts, not for the terminal
        print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
