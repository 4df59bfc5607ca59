"""The virtual angle-of-repose test (funnel method), in one call.

A simulation is a state plus scheduled operations: the builder places a conical
steel funnel over a square base plate, a factory at the funnel's large opening
creates grains at a rate up to a total, the pile forms on the plate, and the run ends
at ``t_end`` (the study: 2.0 s) or, with ``settle="energy"``, as soon as every grain
has been created and the mean kinetic energy per grain has fallen below
``ke_per_grain`` (the kinetic-energy gate). The angle is then measured from the final
state by :func:`demcal.imaging.pile.pile_angle` (a pure function of the sphere
positions and the plate plane): mean and SD over azimuthal slices, and the camera-view
silhouette angle, which is what the study's physical method measured.

Default geometry (:class:`FunnelGeometry`; the study did not publish its apparatus):
conical funnel with a 20 mm outlet 50 mm above the plate and an 80 mm top 150 mm
above it; a factory filling a cylinder of 90 % of the top radius, 15 mm tall, just
above the top opening, creating 1000 grains/s up to 600 (done at 0.6 s), inserted at
0.5 m/s downward with random orientations; a 200 x 200 mm plate of steel or rubber;
a catch plane 50 mm under the plate for grains that leave it.

The grains are the study's 7-sphere wheat grain (:meth:`demcal.grain.GrainModel.study`)
with per-grain sizes drawn from the measured normal distributions (``n_templates``
distinct grains drawn with the run's seed). Wheat's shear modulus defaults to the
reduced simulation value ``demcal.defaults.WHEAT_SIMULATION_SHEAR_MODULUS`` (1e7 Pa).

:func:`run_repose` is a module-level function of plain arguments, so a process pool or
Dask can pickle it; for a given seed it is deterministic (the engine's serial kernels
and seeded generators).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from demcal.errors import InputError, check_range
from demcal.virtual._common import Progress, check_plate, kinetic_energy, new_builder

SETTLE_MODES = ("time", "energy")


@dataclass(frozen=True)
class FunnelGeometry:
    """Dimensions of the funnel test [m, s, bodies/s] (module docstring).

    ``outlet_diameter``/``outlet_height``: the small opening and its height above the
    plate; ``top_diameter``/``top_height``: the large opening; ``plate_size`` (x, y)
    full sizes; ``factory_height``: height of the factory's cylinder above the top;
    ``factory_fill``: its radius as a fraction of the top radius; ``insert_speed``:
    downward speed of created grains [m/s]; ``rate``, ``total``: creation rate and count.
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

    def checked(self) -> FunnelGeometry:
        check_range("outlet_diameter", self.outlet_diameter, 0.0, lo_open=True)
        check_range("top_diameter", self.top_diameter, self.outlet_diameter, lo_open=True)
        check_range("outlet_height", self.outlet_height, 0.0, lo_open=True)
        check_range("top_height", self.top_height, self.outlet_height, lo_open=True)
        check_range("rate", self.rate, 0.0, lo_open=True)
        check_range("total", self.total, 1)
        return self


@dataclass
class ReposeResult:
    """Outcome of one virtual funnel test.

    ``angle_of_repose_deg``/``angle_sd_deg``: mean and SD over the slice flanks [deg];
    ``silhouette_angle_deg``: camera-view angle [deg]; ``n_grains``: grains created;
    ``n_on_plate``: grains below the outlet at the end; ``simulated_s`` [s];
    ``wall_s``: wall-clock time of the run [s]; ``settled``: the kinetic-energy gate
    was met (or the final kinetic energy is below it, in ``"time"`` mode);
    ``kinetic_energy_j`` at the end [J]; ``note``: why the angles are NaN, if they are
    (no pile formed).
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
    flank_angles_deg: list[float] = field(default_factory=list)
    silhouette_flank_angles_deg: list[float] = field(default_factory=list)
    shear_modulus: float = float("nan")
    dt_s: float = float("nan")
    pairs: dict = field(default_factory=dict)
    geometry: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)
    note: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


def build_repose_model(plate="steel", n_grains=600, seed=0, pairs=None, shear_modulus=None,
                       geometry: FunnelGeometry | None = None, n_templates=16, grain=None,
                       rolling_model="standard"):
    """The model of the funnel test (builder finalised): ``(model, resolved_pairs, G)``."""
    from demcal.dem import walls
    from demcal.dem.factory import CylinderRegion, Factory
    from demcal.grain import GrainModel

    geo = (geometry or FunnelGeometry()).checked()
    plate = check_plate(plate)
    n_grains = int(check_range("n_grains", n_grains, 1))
    # grains that leave the plate land on the catch plane and may roll far on it
    half = max(geo.plate_size) / 2 + 1.0
    domain = ((-half, -half, -0.1), (half, half, geo.top_height + geo.factory_height + 0.05))
    b, resolved, g = new_builder(shear_modulus, pairs, rolling_model=rolling_model,
                                 domain=domain)
    base = grain if grain is not None else GrainModel.study()
    rng = np.random.default_rng(seed)
    grains = base.sample(rng, n_templates) if base.size_sd is not None else [base]
    tids = [b.add_template(gr.centres, gr.radii, "wheat") for gr in grains]
    length = geo.top_height - geo.outlet_height
    b.add_wall(walls.Cone(centre=(0.0, 0.0, geo.outlet_height + 0.5 * length),
                          axis=(0.0, 0.0, 1.0), radius_bottom=0.5 * geo.outlet_diameter,
                          radius_top=0.5 * geo.top_diameter, length=length),
               material=geo.funnel_material)
    b.add_wall(walls.RectPlate(centre=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                               u_axis=(1.0, 0.0, 0.0),
                               half_extents=(0.5 * geo.plate_size[0], 0.5 * geo.plate_size[1])),
               material=plate)
    b.add_wall(walls.Plane(point=(0.0, 0.0, -0.05), normal=(0.0, 0.0, 1.0)), material=plate)
    region = CylinderRegion(
        centre=(0.0, 0.0, geo.top_height + 0.5 * geo.factory_height + 1e-3),
        axis=(0.0, 0.0, 1.0), radius=geo.factory_fill * 0.5 * geo.top_diameter,
        length=geo.factory_height)
    b.add_factory(Factory(region, rate=geo.rate, total=n_grains, templates=tids,
                          velocity=(0.0, 0.0, -geo.insert_speed), seed=seed))
    return b.finalize(), resolved, g


def measure_repose(sim, geometry: FunnelGeometry | None = None, **kw):
    """Angle of the pile in the current state of ``sim``: spheres below the funnel outlet
    and over the plate (``demcal.imaging.pile.pile_angle``; ``kw`` passed on)."""
    from demcal.imaging.pile import pile_angle

    geo = geometry or FunnelGeometry()
    pos = np.asarray(sim.state.sphere_pos, float)
    rad = np.asarray(sim.state.sphere_radius, float)
    half = 0.5 * min(geo.plate_size)
    m = (pos[:, 2] < geo.outlet_height) & (np.abs(pos[:, 0]) < half) & (np.abs(pos[:, 1]) < half)
    return pile_angle(pos[m], rad[m], plate_point=(0.0, 0.0, 0.0), plate_normal=(0, 0, 1), **kw)


def run_repose(
    plate: str = "steel",
    n_grains: int = 600,
    seed: int = 0,
    pairs: dict | None = None,
    shear_modulus: float | None = None,
    settle: str = "time",
    progress=None,
    out_dir: str | None = None,
    t_end: float = 2.0,
    ke_per_grain: float = 1e-11,
    geometry: FunnelGeometry | None = None,
    dt: float | None = None,
    n_templates: int = 16,
    rolling_model: str = "standard",
    chunk: float = 0.02,
    threads: int | None = None,
    grain=None,
) -> ReposeResult:
    """Run the virtual funnel test and measure the pile's angle.

    Parameters
    ----------
    plate : {"steel", "rubber", "wheat"}
        Material of the base plate.
    n_grains : int
        Grains created (the study: 600).
    seed : int
        Seeds the grain sizes and the factory (positions, orientations).
    pairs : dict, optional
        Overrides of the study's pair coefficients, ``{"wheat-steel.restitution": 0.45}``.
    shear_modulus : float, optional
        Wheat shear modulus [Pa]; default 1e7 (reduced simulation value).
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
    t_end : float
        End of the run [s] (the study: 2.0).
    dt : float, optional
        Time step [s]; default the engine's (20 % of the Rayleigh step).
    threads : int, optional
        Numba threads for this run (None: Numba's setting; give 1 in a process pool).
    grain : GrainModel, optional
        The grain (default :meth:`GrainModel.study`); its ``size_sd`` drives the sizes.
    """
    from demcal.dem import Simulation

    if settle not in SETTLE_MODES:
        raise InputError("settle", f"expected one of {', '.join(SETTLE_MODES)}, got {settle!r}")
    t_end = check_range("t_end", t_end, 0.0, lo_open=True)
    geo = (geometry or FunnelGeometry()).checked()
    wall0 = time.perf_counter()
    model, resolved, g = build_repose_model(plate, n_grains, seed, pairs, shear_modulus, geo,
                                            n_templates, grain=grain,
                                            rolling_model=rolling_model)
    sim = Simulation(model, dt=dt, threads=threads)
    prog = Progress(progress, f"repose {plate}")
    t_fill = n_grains / geo.rate
    settled = False
    # the engine stops within half a step of the time asked for
    while sim.t < t_end - 0.5 * sim.dt:
        sim.run(min(t_end, sim.t + chunk))
        d = sim.diagnostics()
        nb = int(d.get("n_bodies", 0))
        ke = float(d.get("kinetic_translational", 0.0) + d.get("kinetic_rotational", 0.0))
        prog({"t": sim.t, "n_bodies": nb, "kinetic": ke})
        if (settle == "energy" and nb >= n_grains and sim.t > t_fill + 0.1
                and ke < ke_per_grain * max(nb, 1)):
            settled = True
            break
    d = sim.diagnostics()
    nb = int(d.get("n_bodies", 0))
    ke = kinetic_energy(sim)
    if settle == "time":
        settled = ke < ke_per_grain * max(nb, 1)
    try:
        res_angle = measure_repose(sim, geo)
    except InputError as exc:  # no pile (too few grains on the plate): NaN, say why
        res_angle = None
        note = str(exc)
    else:
        note = ""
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
        flank_angles_deg=[f.angle_deg for f in res_angle.flanks] if res_angle else [],
        silhouette_flank_angles_deg=(
            [f.angle_deg for f in res_angle.silhouette_flanks] if res_angle else []),
        shear_modulus=g,
        dt_s=float(getattr(sim, "dt", float("nan"))),
        pairs=resolved,
        geometry=asdict(geo),
        note=note,
    )
    prog({"t": sim.t, "n_bodies": nb, "kinetic": ke,
          "angle_deg": f"{result.angle_of_repose_deg:.2f}"}, force=True)
    result.wall_s = time.perf_counter() - wall0
    if out_dir and res_angle is not None:
        from demcal.imaging.pile import draw_pile

        os.makedirs(out_dir, exist_ok=True)
        png = os.path.join(out_dir, "pile.png")
        draw_pile(res_angle, png, title=f"virtual funnel test on {plate}, {nb} grains, "
                  f"seed {seed}, t = {sim.t:.2f} s")
        npz = os.path.join(out_dir, "final_state.npz")
        np.savez_compressed(npz, sphere_pos=np.asarray(sim.state.sphere_pos),
                            sphere_radius=np.asarray(sim.state.sphere_radius),
                            body_pos=np.asarray(sim.state.body_pos),
                            body_quat=np.asarray(sim.state.body_quat))
        result.files = {"pile_png": png, "final_state": npz,
                        "result_json": os.path.join(out_dir, "result.json")}
        with open(result.files["result_json"], "w") as f:
            json.dump(result.to_dict(), f, indent=2)
    return result
