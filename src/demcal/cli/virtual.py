"""``demcal virtual``: the virtual laboratory.

    demcal virtual repose --plate steel|rubber [--grains N] [--seed S]
                          [--set PAIR.PROPERTY=VALUE ...] [--settle time|energy] [--json]
    demcal virtual drop --shape sphere|grain [--plate M] [--restitution E] [--height-mm H]
    demcal virtual roll --shape sphere|grain [--plate M] [--rolling-friction MU]
                        [--incline-deg T] [--slope-mm S]
    demcal virtual slip --shape sphere|grain|triad [--plate M] [--static-friction MU]
                        [--grains K]
    demcal virtual invert drop|roll|slip VALUE [--shape grain] [--plate M]

Values not given come from the study's defaults (wheat on the named plate, the 7-sphere
grain, wheat shear modulus 1e7 Pa for simulations). Progress goes to stderr; with
``--json`` stdout carries only the JSON result.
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


def _common(p: argparse.ArgumentParser, plate_default="steel") -> None:
    p.add_argument("--plate", default=plate_default, choices=("steel", "rubber", "wheat"),
                   help="plate material (wheat: the wheat-wheat pair)")
    p.add_argument("--set", dest="sets", action="append", default=[],
                   metavar="PAIR.PROPERTY=VALUE",
                   help="override a pair coefficient, e.g. wheat-steel.restitution=0.45")
    p.add_argument("--shear-modulus", type=_finite, default=None,
                   help="wheat shear modulus for the simulation [Pa] (default 1e7)")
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


def main(argv: list[str]) -> int:
    from demcal.defaults import parse_sets

    p = argparse.ArgumentParser(prog="demcal virtual", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="test", required=True)

    r = sub.add_parser("repose", help="funnel angle-of-repose test")
    _common(r)
    r.add_argument("--grains", type=int, default=600)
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
    r.add_argument("--filling", choices=("planar", "axial", "tapered"), default="planar",
                   help="sphere filling of the grain (default planar)")
    r.add_argument("--rolling-model", choices=("standard", "rvd", "epsd", "none"),
                   default="standard", help="rolling friction model (default standard)")
    r.add_argument("--dt-fraction", type=_finite, default=None,
                   help="time step as a fraction of the Rayleigh step (default 0.2)")
    g = r.add_argument_group("apparatus (defaults: docs/virtual_lab.md)")
    g.add_argument("--outlet-diameter-mm", type=_finite, default=20.0)
    g.add_argument("--outlet-height-mm", type=_finite, default=50.0)
    g.add_argument("--top-diameter-mm", type=_finite, default=80.0)
    g.add_argument("--top-height-mm", type=_finite, default=150.0)
    g.add_argument("--base", choices=("plate", "disc"), default="plate",
                   help="plate: an open square plate; disc: a round base the grains overflow")
    g.add_argument("--plate-size-mm", type=_finite, default=200.0)
    g.add_argument("--base-diameter-mm", type=_finite, default=80.0, help="of the disc base")
    g.add_argument("--insert-speed", type=_finite, default=0.5,
                   help="downward speed of created grains [m/s]")
    g.add_argument("--rate", type=_finite, default=1000.0, help="grains created per second")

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

    a = p.parse_args(argv)
    pairs = parse_sets(a.sets)
    progress = None if (a.quiet) else True
    common = {"pairs": pairs, "shear_modulus": a.shear_modulus, "dt": a.dt,
              "progress": progress}
    if a.test == "repose":
        from demcal.virtual.repose import FunnelGeometry, run_repose

        geo = FunnelGeometry(outlet_diameter=a.outlet_diameter_mm * 1e-3,
                             outlet_height=a.outlet_height_mm * 1e-3,
                             top_diameter=a.top_diameter_mm * 1e-3,
                             top_height=a.top_height_mm * 1e-3,
                             plate_size=(a.plate_size_mm * 1e-3, a.plate_size_mm * 1e-3),
                             base=a.base, base_diameter=a.base_diameter_mm * 1e-3,
                             insert_speed=a.insert_speed, rate=a.rate,
                             total=a.grains).checked(cli=True)
        res = run_repose(plate=a.plate, n_grains=a.grains, seed=a.seed, settle=a.settle,
                         t_end=a.t_end, ke_per_grain=a.ke_per_grain, out_dir=a.out_dir,
                         threads=a.threads, geometry=geo, filling=a.filling,
                         rolling_model=a.rolling_model, dt_fraction=a.dt_fraction, **common)
        _print(res, a.json, ["angle_of_repose_deg", "angle_sd_deg", "silhouette_angle_deg",
                             "area_angle_deg", "n_grains", "simulated_s", "wall_s"])
        return 0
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
