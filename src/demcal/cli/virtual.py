"""``demcal virtual``: the virtual laboratory.

    demcal virtual repose [--study FILE] [--plate NAME] [--grains N] [--seed S]
                          [--set PAIR.PROPERTY=VALUE ...] [--settle time|energy] [--json]
    demcal virtual drop [--study FILE] --shape sphere|grain [--plate NAME] [--restitution E]
    demcal virtual roll [--study FILE] --shape sphere|grain [--plate NAME]
                        [--rolling-friction MU] [--incline-deg T] [--slope-mm S]
    demcal virtual slip [--study FILE] --shape sphere|grain|triad [--plate NAME]
                        [--static-friction MU] [--grains K]
    demcal virtual invert drop|roll|slip VALUE [--study FILE] [--shape grain] [--plate NAME]
    demcal virtual level [--study FILE] [--plate NAME] [--seed S] [--depth-mm D]
                         [--speed V] [--travel-mm T] [--out-dir DIR] [--json] ...
    demcal virtual shear [--study FILE] [--plate NAME] [--seed S]
                         [--normal-stress-pa S ...] [--out-dir DIR] [--json] ...
    demcal virtual level-uq --campaign DIR [--pb DIR] [--samples N] [--replicates K]
                            --out DIR [--workers W] [--dask ADDRESS]
                            [--executor local|serial|dask|gpu] [--gpu-backend cuda|cpu]

``--study FILE`` runs that study file's particle (its [materials], [grain] and [bench]
pair table; for repose also its [virtual_test]: grain count, shear modulus, apparatus;
for level its [level]: the box, the bed and the blade; for shear its [shear]: the
box and the normal stresses);
without it, the shipped wheat 2025 study. ``--plate`` is any material with a pair to
the particle (the particle's own name: the particle-particle pair); ``--set`` takes the
study's pair names, in either order. Options given override the study's values.
Progress goes to stderr; with ``--json`` stdout carries only the JSON result.
"""

from __future__ import annotations

import argparse
import json
import sys


def _finite(text: str) -> float:
    """argparse type: a finite number (``--t-end inf`` would run for ever)."""
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


#: where each test's shear modulus comes from when --shear-modulus is not given
_MODULUS_FROM = {
    "level": "the study's [level] value, else its [virtual_test]'s; the shipped study: 2e6",
    "shear": "the study's [shear] value, else its [level]'s; the shipped study: 2e6",
}


def _common(p: argparse.ArgumentParser, test: str = "") -> None:
    p.add_argument("--study", default=None, metavar="FILE",
                   help="the study file whose particle, materials and pairs to simulate "
                   "(default: the shipped wheat 2025 study)")
    p.add_argument("--plate", default=None, metavar="NAME",
                   help="plate material: any with a pair to the particle (default: the "
                   "study's first screening plate, else its first pair's)")
    p.add_argument("--set", dest="sets", action="append", default=[],
                   metavar="PAIR.PROPERTY=VALUE",
                   help="override a pair coefficient, e.g. wheat-steel.restitution=0.45")
    p.add_argument("--shear-modulus", type=_finite, default=None,
                   help="the particle's shear modulus for the simulation [Pa] (default: "
                   + _MODULUS_FROM.get(test, "the study's [virtual_test] value; the shipped "
                                       "study: 1e7") + ")")
    p.add_argument("--dt", type=_finite, default=None, help="time step [s] (default: engine's)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _print(res, as_json: bool, keys: list[str]) -> None:
    d = res.to_dict()
    if as_json:
        json.dump(d, sys.stdout, indent=2, default=float)
        print()
        return
    for k in keys:
        v = d[k]
        print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="demcal virtual", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="test", required=True)

    r = sub.add_parser("repose", help="funnel angle-of-repose test")
    _common(r)
    r.add_argument("--grains", type=int, default=None,
                   help="grains created (default: the study's; the shipped study: 600)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--settle", choices=("time", "energy"), default="time",
                   help="time: run to --t-end; energy: stop once settled (KE gate)")
    r.add_argument("--t-end", type=_finite, default=None,
                   help="end time [s] (default: 1.4 s after the last grain is due; 2.0 s "
                   "for the study's 600 at 1000/s)")
    r.add_argument("--ke-per-grain", type=_finite, default=1e-11,
                   help="kinetic-energy gate per grain [J] (default 1e-11)")
    r.add_argument("--out-dir", help="write pile.png, result.json, final_state.npz here")
    r.add_argument("--threads", type=int, default=None)
    r.add_argument("--filling", choices=("planar", "axial", "tapered"), default=None,
                   help="refit a tri-axial grain with this sphere filling (default: the "
                   "study's layout)")
    r.add_argument("--rolling-model", choices=("standard", "rvd", "epsd", "none"),
                   default="standard", help="rolling friction model (default standard)")
    r.add_argument("--dt-fraction", type=_finite, default=None,
                   help="time step as a fraction of the Rayleigh step (default 0.2)")
    g = r.add_argument_group("apparatus (default: the study's [virtual_test.apparatus]; "
                             "docs/virtual_lab.md)")
    for flag, what in APPARATUS_FLAGS.items():
        g.add_argument(flag, type=_finite, default=None, help=what)
    g.add_argument("--base", choices=("plate", "disc"), default=None,
                   help="plate: an open square plate; disc: a round base the grains overflow")

    d = sub.add_parser("drop", help="free-fall restitution test")
    _common(d)
    d.add_argument("--shape", choices=("sphere", "grain", "triad"), default="sphere")
    d.add_argument("--restitution", type=_finite, default=None, help="DEM input e of the pair")
    d.add_argument("--height-mm", type=_finite, default=200.0)
    d.add_argument("--repeats", type=int, default=None)
    d.add_argument("--seed", type=int, default=0)

    o = sub.add_parser("roll", help="incline-roll rolling-friction test")
    _common(o)
    o.add_argument("--shape", choices=("sphere", "grain", "triad"), default="sphere")
    o.add_argument("--rolling-friction", type=_finite, default=None,
                   help="DEM input mu_r of the pair")
    o.add_argument("--incline-deg", type=_finite, default=15.0)
    o.add_argument("--slope-mm", type=_finite, default=20.0)

    s = sub.add_parser("slip", help="inclined-plane slip (static friction) test")
    _common(s)
    s.add_argument("--shape", choices=("sphere", "grain", "triad"), default="grain")
    s.add_argument("--static-friction", type=_finite, default=None,
                   help="DEM input mu_s of the pair")
    s.add_argument("--grains", type=int, default=5)
    s.add_argument("--slide", type=int, default=3, help="how many must slide (default 3)")
    s.add_argument("--tilt-rate-deg-s", type=_finite, default=5.0)
    s.add_argument("--seed", type=int, default=0)

    v = sub.add_parser("invert", help="DEM input that reproduces a measured bench value")
    _common(v)
    v.add_argument("bench", choices=("drop", "roll", "slip"))
    v.add_argument("value", type=_finite, help="measured value (e, mu_r or mu_s)")
    v.add_argument("--shape", choices=("sphere", "grain", "triad"), default="grain")
    v.add_argument("--bracket", type=_finite, nargs=2, default=None, metavar=("LO", "HI"))

    lv = sub.add_parser("level", help="leveling blade pushed through a poured bed")
    _common(lv, "level")
    lv.add_argument("--seed", type=int, default=None, help="(default: the study's [level])")
    lv.add_argument("--grains", type=int, default=None,
                    help="grains poured (default: enough for the bed, 20 %% struck off)")
    lv.add_argument("--out-dir", help="write force.png, bed.png, result.json here")
    lv.add_argument("--threads", type=int, default=None)
    lv.add_argument("--sample-interval", type=_finite, default=None,
                    help="force averaging interval [s] (default: the study's, 0.005)")
    lv.add_argument("--dt-fraction", type=_finite, default=None,
                    help="time step as a fraction of the Rayleigh step (default 0.2)")
    g = lv.add_argument_group("apparatus (default: the study's [level]; docs/virtual_lab.md)")
    for flag, what in LEVEL_FLAGS.items():
        g.add_argument(flag, type=_finite, default=None, help=what)
    g.add_argument("--side-walls", choices=("frictionless", "blade"), default=None,
                   help="frictionless side walls (default) or of the blade's material")

    lv.add_argument("--phi-source", default=None, metavar="heap|shear|shear_critical|DEG",
                    help="the wedge band's friction angle: the heap's slope, the direct "
                    "shear test's peak or critical-state angle (the study's [shear]) or "
                    "an angle in deg (default: the study's [level] phi_source, else heap)")
    lv.add_argument("--phi-se-deg", type=_finite, default=None,
                    help="the given angle's standard error [deg] (with --phi-source DEG)")

    sh = sub.add_parser("shear", help="direct shear box: the bed's internal friction "
                        "angle (peak and critical state)")
    _common(sh, "shear")
    sh.add_argument("--seed", type=int, default=None, help="(default: the study's [shear])")
    sh.add_argument("--normal-stress-pa", type=_finite, nargs="+", default=None,
                    metavar="S", help="the lid's normal stresses [Pa], one test each "
                    "(default: the study's [shear], else 100 250 400)")
    sh.add_argument("--out-dir", help="write shear.png, result.json here")
    sh.add_argument("--threads", type=int, default=None)
    g = sh.add_argument_group("apparatus (default: the study's [shear]; docs/virtual_lab.md)")
    for flag, what in SHEAR_FLAGS.items():
        g.add_argument(flag, type=_finite, default=None, help=what)

    q = sub.add_parser("level-uq", help="the leveling test at a calibration's posterior "
                       "samples and calibrated set")
    q.add_argument("--campaign", metavar="DIR", default=None,
                   help="a finished Bayesian campaign's output folder (posterior.csv)")
    q.add_argument("--pb", metavar="DIR", default=None,
                   help="a finished PB campaign's output folder (calibrated.json)")
    q.add_argument("--study", default=None, metavar="FILE",
                   help="the study file (default: the campaign's own study.toml)")
    q.add_argument("--samples", type=int, default=None,
                   help="posterior samples to run (default: the study's [level] "
                   "posterior_samples)")
    q.add_argument("--replicates", type=int, default=0,
                   help="more seeds at the calibrated set (--pb): the pour's own spread, "
                   "to set the posterior's beside (default 0)")
    q.add_argument("--out", metavar="DIR", required=True, help="folder for the outputs")
    q.add_argument("--store", metavar="FILE", default=None,
                   help="run store (default: OUT/level_runs.sqlite)")
    from demcal.campaign.executors import DEFAULT_WIDTH, EXECUTORS, GPU_BACKENDS

    q.add_argument("--workers", type=int, default=None,
                   help="simultaneous simulations (default 1; 0 = serial, in this process; "
                   f"with --executor gpu: the batch width, default {DEFAULT_WIDTH})")
    q.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="a Dask scheduler to run the simulations on")
    q.add_argument("--executor", choices=EXECUTORS, default=None,
                   help="where the simulations run (as demcal calibrate --executor; gpu: "
                   "all of them advanced together as one batch); default: the study "
                   "file's [run] executor, else local")
    q.add_argument("--gpu-backend", choices=GPU_BACKENDS, default=None,
                   help="with --executor gpu: cuda (default) or cpu (the batched "
                   "reference on the CPU, for testing)")
    q.add_argument("--json", action="store_true")
    q.add_argument("--quiet", action="store_true")
    return p


#: leveling apparatus flags (LevelApparatus's field, lengths in mm) -> help
LEVEL_FLAGS = {
    "--box-length-mm": "box length along the travel [mm] (default 200)",
    "--box-width-mm": "box width = blade width [mm] (45)",
    "--bed-depth-mm": "bed depth after the strike-off [mm] (30)",
    "--blade-depth-mm": "blade's lower edge below the bed surface [mm] (15)",
    "--blade-height-mm": "blade height [mm] (60)",
    "--rake-angle-deg": "blade angle from the horizontal [deg] (90: vertical)",
    "--speed": "blade speed [m/s] (0.1)",
    "--travel-mm": "blade travel [mm] (60)",
    "--start-mm": "blade's start from the back wall [mm] (15)",
}


#: shear box flags (ShearApparatus's field, lengths in mm) -> help
SHEAR_FLAGS = {
    "--box-length-mm": "box length along the shear [mm] (default 60)",
    "--box-width-mm": "box width [mm] (45); frictionless side walls",
    "--lower-depth-mm": "the lower box's depth: the shear plane's height [mm] (20)",
    "--upper-depth-mm": "the sample above the plane [mm] (20)",
    "--speed": "the ring's speed [m/s] (0.02)",
    "--travel-mm": "the ring's displacement [mm] (9)",
}


#: apparatus flags (FunnelGeometry's field without ``_mm``; lengths in mm) -> help
APPARATUS_FLAGS = {
    "--outlet-diameter-mm": "funnel's small opening [mm] (shipped study: 20)",
    "--outlet-height-mm": "its height above the base [mm] (50)",
    "--top-diameter-mm": "funnel's large opening [mm] (80)",
    "--top-height-mm": "its height [mm] (150)",
    "--plate-size-mm": "side of the square plate [mm] (200)",
    "--base-diameter-mm": "of the disc base [mm] (80)",
    "--insert-speed": "downward speed of created grains [m/s] (0.5)",
    "--rate": "grains created per second (1000)",
}


def _study(path):
    """``(system, virtual_test table, default plate)`` of a study file (None: the
    shipped one): the particle as the study's virtual test simulates it."""
    from demcal.errors import InputError
    from demcal.system import System, read_study_text

    d, base, _ = read_study_text(path)
    system, _ = System.from_study_dict(d, base)
    vt = d.get("virtual_test", {})
    if not isinstance(vt, dict):
        raise InputError("virtual_test", "expected a table")
    plates = [g.get("plate") for g in d.get("stages", {}).get("screening", [])
              if isinstance(g, dict)]
    plates = [p for p in plates if p in system.plates()] + system.plates()
    return system, vt, plates[0]


def _geometry(a, vt):
    """The funnel: the study's apparatus with the flags given replacing its fields."""
    from dataclasses import replace

    from demcal.virtual.repose import apparatus_from_dict

    geo = apparatus_from_dict(vt.get("apparatus", {}), "virtual_test.apparatus")
    kw = {"total": a.grains}
    for flag in APPARATUS_FLAGS:
        v = getattr(a, flag[2:].replace("-", "_"))
        if v is None:
            continue
        name = flag[2:].replace("-", "_").removesuffix("_mm")
        kw[name] = (v * 1e-3, v * 1e-3) if name == "plate_size" else (
            v * 1e-3 if flag.endswith("-mm") else v)
    if a.base is not None:
        kw["base"] = a.base
    return replace(geo, **kw).checked(cli=True)


def main(argv: list[str]) -> int:
    from demcal.system import parse_sets

    a = _parser().parse_args(argv)
    if a.test == "level-uq":
        from demcal.cli.level_uq import main as uq_main

        return uq_main(a)
    system, vt, plate = _study(a.study)
    if vt.get("shear_modulus") is not None:
        system = system.with_shear_modulus(vt["shear_modulus"], "virtual_test.shear_modulus")
    pairs = parse_sets(a.sets, system.pairs, system.particle)
    if a.test == "level":
        return _level(a, system, pairs)
    if a.test == "shear":
        return _shear(a, system, pairs)
    a.plate = a.plate or plate
    system.pair_with(a.plate, "--plate")
    progress = None if (a.quiet) else True
    common = {"pairs": pairs, "shear_modulus": a.shear_modulus, "dt": a.dt,
              "progress": progress, "system": system}
    if a.test == "repose":
        from demcal.virtual.repose import check_outlet, run_repose

        if a.grains is None:
            a.grains = int(vt.get("n_grains", 600))
        geo = _geometry(a, vt)
        if a.filling is None:  # the refit grain is checked by run_repose itself
            check_outlet(geo, system.grain, "--outlet-diameter-mm")
        res = run_repose(plate=a.plate, n_grains=a.grains, seed=a.seed, settle=a.settle,
                         t_end=a.t_end, ke_per_grain=a.ke_per_grain, out_dir=a.out_dir,
                         threads=a.threads, geometry=geo, filling=a.filling,
                         rolling_model=a.rolling_model, dt_fraction=a.dt_fraction, **common)
        _print(res, a.json, ["angle_of_repose_deg", "angle_sd_deg", "silhouette_angle_deg",
                             "area_angle_deg", "bulk_density_kg_m3", "packing_fraction",
                             "n_grains", "simulated_s", "wall_s"])
        return 0
    return _bench(a, common)


def _level_spec(path):
    """The study's ``[level]`` (:class:`demcal.campaign.schema.level.LevelSpec`; its
    defaults when the study has none)."""
    from demcal.campaign.schema.level import LevelSpec
    from demcal.system import read_study_text

    d, _, _ = read_study_text(path)
    return LevelSpec.from_dict(d["level"]) if "level" in d else LevelSpec()


def _shear_spec(path):
    """The study's ``[shear]`` (:class:`demcal.campaign.schema.shear.ShearSpec`; its
    defaults when the study has none)."""
    from demcal.campaign.schema.shear import ShearSpec
    from demcal.system import read_study_text

    d, _, _ = read_study_text(path)
    return ShearSpec.from_dict(d["shear"]) if "shear" in d else ShearSpec()


def _shear_apparatus(a, spec):
    """The study's shear box with the flags given replacing its fields."""
    from dataclasses import replace

    from demcal.virtual.shear import ShearApparatus

    kw = {}
    for flag in SHEAR_FLAGS:
        name = flag[2:].replace("-", "_").removesuffix("_mm")
        v = getattr(a, flag[2:].replace("-", "_"), None)
        if v is not None:  # mm to m as the study file's table converts it, to the bit
            kw[name] = ShearApparatus.to_metres(v) if name in ShearApparatus.LENGTH_FIELDS \
                else v
    if getattr(a, "plate", None) is not None and a.test == "shear":
        kw["lid_material"] = a.plate
    return replace(spec.apparatus, **kw).checked(cli=True)


def _shear(a, system, pairs) -> int:
    from demcal.virtual.shear import check_grain, check_normal_stresses, run_shear

    spec = _shear_spec(a.study)
    app = _shear_apparatus(a, spec)
    system.pair_with(app.lid_material, "--plate")
    check_grain(app, system.grain, "shear")
    stresses = check_normal_stresses(a.normal_stress_pa or spec.normal_stresses,
                                     "--normal-stress-pa")
    sm = a.shear_modulus if a.shear_modulus is not None else (
        spec.shear_modulus if spec.shear_modulus is not None else
        _level_spec(a.study).shear_modulus)
    res = run_shear(normal_stresses=stresses, seed=spec.seed if a.seed is None else a.seed,
                    pairs=pairs, shear_modulus=sm, system=system, apparatus=app,
                    progress=None if a.quiet else True, out_dir=a.out_dir, dt=a.dt,
                    threads=a.threads)
    if a.json:
        _print(res, True, [])
        return 0
    for k in ("phi_peak_deg", "phi_peak_se_deg", "phi_critical_deg", "phi_critical_se_deg"):
        print(f"{k}: {getattr(res, k):.4g}")
    for p in res.points:
        print(f"sigma_lid {p['normal_stress_pa']:g} Pa: peak {p['phi_peak_deg']:.2f} deg at "
              f"sigma {p['sigma_peak_pa']:.0f} Pa, critical {p['phi_critical_deg']:.2f} deg, "
              f"dilation {p['dilation_mm']:.2f} mm, packing {p['packing_fraction']:.3f}")
    print(f"wall_s: {res.wall_s:.4g}")
    return 0


def _phi_source(text):
    """``--phi-source``: heap, shear, shear_critical or an angle [deg]."""
    if text is None or text in ("heap", "shear", "shear_critical"):
        return text
    try:
        return float(text)
    except ValueError:
        from demcal.errors import InputError

        raise InputError("--phi-source", f"expected heap, shear, shear_critical or an "
                         f"angle [deg], got {text!r}") from None


def _level(a, system, pairs) -> int:
    from dataclasses import replace

    from demcal.virtual.level import (
        LENGTH_FIELDS,
        LevelApparatus,
        check_grain,
        check_phi_source,
        run_level,
    )

    spec = _level_spec(a.study)
    source = _phi_source(a.phi_source)
    phi_se = a.phi_se_deg
    if source is None:
        source, phi_se = spec.phi_source, (spec.phi_se if phi_se is None else phi_se)
    check_phi_source(source, phi_se, "--phi-source", "--phi-se-deg")
    shear = None
    if source in ("shear", "shear_critical"):
        sspec = _shear_spec(a.study)
        shear = {"apparatus": sspec.apparatus, "normal_stresses": sspec.normal_stresses}
    kw = {}
    for flag in LEVEL_FLAGS:
        name = flag[2:].replace("-", "_").removesuffix("_mm")
        v = getattr(a, flag[2:].replace("-", "_"))
        if v is not None:
            kw[name] = LevelApparatus.to_metres(v) if name in LENGTH_FIELDS else v
    if a.side_walls is not None:
        kw["side_walls"] = a.side_walls
    if a.plate is not None:
        kw["blade_material"] = a.plate
    app = replace(spec.apparatus, **kw).checked(cli=True)
    system.pair_with(app.blade_material, "--plate")
    sm = a.shear_modulus if a.shear_modulus is not None else spec.shear_modulus
    check_grain(app, system.grain, "level")
    res = run_level(seed=spec.seed if a.seed is None else a.seed, pairs=pairs,
                    shear_modulus=sm, system=system, apparatus=app, n_grains=a.grains,
                    progress=None if a.quiet else True, out_dir=a.out_dir, dt=a.dt,
                    dt_fraction=a.dt_fraction, threads=a.threads,
                    sample_interval=(spec.sample_interval if a.sample_interval is None
                                     else a.sample_interval),
                    phi_source=source, phi_se=phi_se, shear=shear)
    _print(res, a.json, ["draft_mean_n", "draft_sd_n", "vertical_mean_n", "stick_slip_n",
                         "wedge_draft_n", "wedge_lo_n", "wedge_hi_n", "phi_source", "phi_deg",
                         "phi_sd_deg", "heap_wedge_draft_n", "heap_wedge_lo_n",
                         "heap_wedge_hi_n", "heap_phi_deg", "phi_equivalent_deg", "delta_deg",
                         "bulk_density", "packing_fraction", "depth_mm", "heap_height_mm",
                         "heap_slope_deg", "surface_sd_mm", "n_grains", "simulated_s",
                         "wall_s"])
    return 0


def _bench(a, common) -> int:
    from demcal.virtual import bench

    if a.test == "drop":
        res = bench.run_drop(shape=a.shape, plate=a.plate, restitution=a.restitution,
                             height_mm=a.height_mm, repeats=a.repeats, seed=a.seed, **common)
        _print(res, a.json, ["rebound_height_mm", "restitution_measured", "restitution_input"])
    elif a.test == "roll":
        res = bench.run_roll(shape=a.shape, plate=a.plate, rolling_friction=a.rolling_friction,
                             incline_deg=a.incline_deg, slope_mm=a.slope_mm, **common)
        _print(res, a.json, ["rolling_distance_mm", "rolling_friction_measured",
                             "rolling_friction_input"])
    elif a.test == "slip":
        res = bench.run_slip(shape=a.shape, plate=a.plate, static_friction=a.static_friction,
                             n_grains=a.grains, n_slide=a.slide,
                             tilt_rate_deg_s=a.tilt_rate_deg_s, seed=a.seed, **common)
        _print(res, a.json, ["slip_angle_deg", "static_friction_measured",
                             "static_friction_input"])
    else:
        common.pop("progress")
        res = bench.invert_bench(a.bench, a.value, shape=a.shape, plate=a.plate,
                                 bracket=tuple(a.bracket) if a.bracket else None, **common)
        _print(res, a.json, ["property", "measured", "dem_input", "reading", "converged"])
    return 0
