"""``demcal study``: recompute the 2025 wheat study from its raw runs and report it."""

from __future__ import annotations

import argparse
import json
import sys
import time


def build_parser():
    p = argparse.ArgumentParser(prog="demcal study", description=__doc__.split(":", 1)[1].strip())
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = sub.add_parser("reproduce", help="recompute every derived table; write report.md/.html")
    r.add_argument("--out", default="study-report", help="output folder (default study-report)")
    r.add_argument("--json", action="store_true", help="print the checks as one JSON object")
    r.add_argument("--no-figures", action="store_true", help="skip the matplotlib figures")
    r.add_argument("--seed", type=int, default=0, help="seed of the random inverse solutions")
    r.add_argument("--margin", type=float, default=0.5,
                   help="TOST equivalence margin for the validation [deg] (default 0.5)")
    return p


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    from demcal.errors import InputError
    from demcal.study.report import render
    from demcal.study.reproduce import reproduce

    if not args.margin > 0:
        raise InputError("--margin", "must be > 0")
    t0 = time.perf_counter()
    res = reproduce(random_state=args.seed, margin=args.margin)
    paths = render(res, args.out, figures=not args.no_figures)
    wall = time.perf_counter() - t0
    if args.json:
        d = res.to_dict()
        d["report"] = paths
        d["wall_s"] = wall
        print(json.dumps(d, indent=2, default=str))
    else:
        n_cmp = sum(c.agree is not None for c in res.checks)
        print(f"{len(res.disagreements)} disagreements in {n_cmp} compared figures and claims:")
        g = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)
        for c in res.disagreements:
            print(f"  - {c.section}: {c.quantity}: published {g(c.published)}, "
                  f"recomputed {g(c.recomputed)}")
        print(f"{len(res.findings)} other findings (see the report)")
    print(f"wrote {paths['markdown']} and {paths['html']} in {wall:.1f} s", file=sys.stderr)
    return 0
