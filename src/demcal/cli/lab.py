"""``demcal lab``: reduce bench-test readings (slip, drop, roll) and grain figures."""

from __future__ import annotations

import argparse
import json
import sys


def build_parser():
    p = argparse.ArgumentParser(prog="demcal lab", description=__doc__.split(":", 1)[1].strip())
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    s = sub.add_parser("slip", aliases=["static-friction"],
                       help="static friction mu_s = tan(slip angle)")
    s.add_argument("--angles", required=True, help="slip angles [deg], comma-separated")
    d = sub.add_parser("drop", aliases=["restitution"],
                       help="restitution e = sqrt(h_rebound / h_drop)")
    d.add_argument("--drop", required=True, help="drop height (one, or one per reading)")
    d.add_argument("--rebound", required=True, help="rebound heights, same unit")
    r = sub.add_parser("roll", aliases=["rolling-friction"],
                       help="rolling friction S sin(theta) / (S cos(theta) + L)")
    r.add_argument("--theta", required=True, help="incline angle(s) [deg]")
    r.add_argument("--slope", required=True, help="slope length(s) S")
    r.add_argument("--distance", required=True, help="horizontal roll distances L, same unit")
    g = sub.add_parser("grain", help="true density from 1000-grain mass and sizes")
    g.add_argument("--mass-1000", required=True, help="1000-grain mass(es) [g]")
    g.add_argument("--length", required=True, help="[mm]")
    g.add_argument("--width", required=True, help="[mm]")
    g.add_argument("--thickness", required=True, help="[mm]")
    g.add_argument("--particle-density", help="a density to check [kg/m3]")
    g.add_argument("--bulk-density", help="bulk density [kg/m3] (for porosity)")
    g.add_argument("--volume", help="measured kernel volume [mm3] (else ellipsoid)")
    for q, kind in ((s, "slip"), (d, "drop"), (r, "roll"), (g, "grain")):
        q.add_argument("--json", action="store_true")
        q.set_defaults(kind=kind)
    return p


#: a reduction's field -> the flag that gave it, so that an error names what was typed
FLAGS = {"angles_deg": "--angles", "h_drop": "--drop", "h_rebound": "--rebound",
         "theta_deg": "--theta", "S": "--slope", "L": "--distance",
         "thousand_grain_mass_g": "--mass-1000", "length_mm": "--length",
         "width_mm": "--width", "thickness_mm": "--thickness", "volume_mm3": "--volume",
         "particle_density": "--particle-density", "bulk_density": "--bulk-density"}


def main(argv: list[str]) -> int:
    from demcal.errors import InputError

    try:
        return _main(argv)
    except InputError as exc:
        raise exc.renamed(FLAGS.get(exc.field, exc.field)) from None


def _main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    from demcal import lab
    from demcal.doe.io import parse_list

    # numbers parsed by the reductions, whose errors give each field's accepted range
    nums = lambda text, field: parse_list(text, field, str)
    if args.kind == "slip":
        res = lab.static_friction(nums(args.angles, "--angles")).to_dict()
        label = "static friction"
    elif args.kind == "drop":
        res = lab.restitution(nums(args.drop, "--drop"), nums(args.rebound, "--rebound")).to_dict()
        label = "restitution"
    elif args.kind == "roll":
        res = lab.rolling_friction(nums(args.theta, "--theta"), nums(args.slope, "--slope"),
                                   nums(args.distance, "--distance")).to_dict()
        label = "rolling friction"
    else:
        g = lab.grain_figures(nums(args.mass_1000, "--mass-1000"), args.length, args.width,
                              args.thickness, particle_density=args.particle_density,
                              bulk_density=args.bulk_density, warn=False,
                              volume_mm3=args.volume)
        res = g.to_dict()
        if args.json:
            print(json.dumps(res, indent=2))
        else:
            t = g.true_density
            print(f"grain mass {g.grain_mass_kg * 1e6:.4g} mg, ellipsoid volume "
                  f"{g.volume_m3 * 1e9:.4g} mm3, true density {t.mean:.0f} kg/m3")
            if g.porosity is not None:
                print(f"bed porosity {g.porosity:.3f}")
        for w in g.warnings:
            print(f"warning: {w}", file=sys.stderr)
        return 0
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        ci = res["ci95"]
        sd = "n/a" if res["sd"] is None else f"{res['sd']:.4g}"
        ci_s = "n/a (one reading)" if ci is None else f"[{ci[0]:.4g}, {ci[1]:.4g}]"
        print(f"{label}: mean {res['mean']:.4g}, SD {sd}, n {res['n']}, 95 % CI {ci_s}")
    return 0
