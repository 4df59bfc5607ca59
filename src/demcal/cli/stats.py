"""``demcal stats``: validation statistics (one-sample t, Welch from summary, TOST)."""

from __future__ import annotations

import argparse
import json


def build_parser():
    p = argparse.ArgumentParser(prog="demcal stats", description=__doc__.split(":", 1)[1].strip())
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    t = sub.add_parser("ttest", help="simulated replicates vs a measured mean, SD and n")
    t.add_argument("--sample", required=True, help="comma-separated simulated values")
    t.add_argument("--ref-mean", required=True, type=float, help="measured mean")
    t.add_argument("--ref-sd", required=True, type=float, help="measured standard deviation")
    t.add_argument("--ref-n", required=True, type=int, help="number of measurements")
    t.add_argument("--margin", type=float, help="equivalence margin for TOST (same unit)")
    t.add_argument("--alpha", type=float, default=0.05)
    t.add_argument("--json", action="store_true")
    w = sub.add_parser("welch", help="Welch's t-test (and TOST) from two groups' mean, SD, n")
    for g in ("1", "2"):
        w.add_argument(f"--mean{g}", required=True, type=float)
        w.add_argument(f"--sd{g}", required=True, type=float)
        w.add_argument(f"--n{g}", required=True, type=int)
    w.add_argument("--margin", type=float, help="equivalence margin for TOST")
    w.add_argument("--alpha", type=float, default=0.05)
    w.add_argument("--json", action="store_true")
    return p


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    from demcal.analysis.validation import compare_to_measurement
    from demcal.doe.io import parse_list

    if args.action == "welch":
        from demcal.analysis.validation import tost_welch_from_summary, welch_from_summary

        a = (args.mean1, args.sd1, args.n1, args.mean2, args.sd2, args.n2)
        res = {"welch": welch_from_summary(*a)}
        res["tost"] = None if args.margin is None else tost_welch_from_summary(
            *a, args.margin, args.alpha)
        if args.json:
            print(json.dumps(res, indent=2))
        else:
            w = res["welch"]
            print(f"Welch t = {w['t']:.4g}, df = {w['df']:.4g}, p = {w['p']:.4g}")
            if res["tost"]:
                print(f"TOST (+-{args.margin:g}): p = {res['tost']['p']:.4g}, equivalence "
                      f"{'shown' if res['tost']['equivalent'] else 'NOT shown'}")
        return 0
    sample = parse_list(args.sample, "--sample", float)
    res = compare_to_measurement(sample, args.ref_mean, args.ref_sd, args.ref_n,
                                 margin=args.margin, alpha=args.alpha)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    o, w = res["one_sample"], res["welch"]
    print(f"sample: mean {o['mean']:.4g}, SD {o['sd']:.4g}, n {o['n']}")
    print(f"one-sample t = {o['t']:.4g}, df = {o['df']:g}, p = {o['p']:.4g}")
    print(f"Welch t = {w['t']:.4g}, df = {w['df']:.4g}, p = {w['p']:.4g}")
    if res["tost"]:
        s = res["tost"]
        print(f"TOST (+-{s['margin']:g}): p = {s['p']:.4g}, 90 % CI of the difference "
              f"[{s['ci90'][0]:.4g}, {s['ci90'][1]:.4g}]")
    print(res["verdict"])
    return 0
