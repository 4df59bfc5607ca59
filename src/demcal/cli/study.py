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
    e = sub.add_parser("edem", help="run demcal's test at the study's EDEM parameter sets "
                       "(tables 06, 08, 14) and compare the angles")
    e.add_argument("--tables", nargs="+", default=["06", "08", "14"],
                   choices=["06", "08", "14"])
    e.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    e.add_argument("--workers", type=int, default=2)
    e.add_argument("--out", default="edem-reference",
                   help="folder of runs.jsonl, states/, comparison.json, edem.png")
    e.add_argument("--apparatus", help="TOML file with an [apparatus] table (lengths in mm, "
                   "as [virtual_test.apparatus] of a study file); default: the test's")
    e.add_argument("--grains", type=int, default=None)
    e.add_argument("--filling", choices=("planar", "axial", "tapered"), default=None)
    e.add_argument("--rolling-model", choices=("standard", "rvd", "epsd"), default=None)
    e.add_argument("--shear-modulus", type=float, default=None)
    e.add_argument("--report", action="store_true",
                   help="only compare what OUT/runs.jsonl holds (no simulation)")
    e.add_argument("--json", action="store_true")
    return p


def _provenance() -> str:
    """demcal's version and, in a git checkout, the commit the runs were made with."""
    import subprocess
    from pathlib import Path

    import demcal

    text = f"demcal {demcal.__version__}"
    try:
        sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5, cwd=Path(demcal.__file__).parent)
    except (OSError, subprocess.SubprocessError):
        return text
    return f"{text}, commit {sha.stdout.strip()}" if sha.returncode == 0 else text


def _edem(args) -> int:
    from demcal.study import edem

    settings = {}
    if args.apparatus:
        from demcal.virtual.repose import load_apparatus

        settings["apparatus"] = load_apparatus(args.apparatus)
    for k, v in (("n_grains", args.grains), ("filling", args.filling),
                 ("rolling_model", args.rolling_model), ("shear_modulus", args.shear_modulus)):
        if v is not None:
            settings[k] = v
    if args.report:
        from demcal.study.runlog import load_runs

        runs = load_runs(f"{args.out}/runs.jsonl")
    else:
        runs = edem.run_points(args.tables, args.seeds, settings, args.out, args.workers)
    comps = [c for c in (edem.compare(runs, t, settings) for t in args.tables) if c]
    seeds = sorted({int(r["seed"]) for r in runs.values() if r["settings"] == settings})
    out = {"settings": settings, "seeds": len(seeds),
           "note": "apparatus: " + (", ".join(f"{k} = {v}" for k, v in
                                             settings.get("apparatus", {}).items())
                                    or "the test's default"),
           # the command that made the runs (a --report call only reads them)
           "command": "demcal study " + " ".join(a for a in (sys.argv[2:] if sys.argv[1:2]
                                                            == ["study"] else sys.argv[1:])
                                                  if a != "--report"),
           "engine": _provenance(), "tables": [c.to_dict() for c in comps]}
    with open(f"{args.out}/comparison.json", "w") as fh:
        json.dump(out, fh, indent=2, default=float)
    if comps:
        edem.draw_comparison(comps, f"{args.out}/edem.png", title="demcal vs the study's EDEM")
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    else:
        for c in comps:
            sig = (f"; significant: demcal {', '.join(c.significant) or 'none'}, study "
                   f"{', '.join(c.study_significant)}" if c.study_significant else "")
            print(f"table {c.table}: {len(c.points)} points, {c.n_runs} runs, offset "
                  f"{c.offset_deg:+.2f} deg, slope {c.slope:.2f}, r {c.r:.2f}, seed SD "
                  f"{c.seed_sd_deg:.2f} deg{sig}")
    print(f"wrote {args.out}/comparison.json and edem.png", file=sys.stderr)
    return 0


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    if args.action == "edem":
        return _edem(args)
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
