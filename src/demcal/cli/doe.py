"""``demcal doe``: designs (pb, bbd, ccd, path), path steps (select), analyses (analyze, screen)."""

from __future__ import annotations

import argparse
import json
import sys

from demcal.errors import InputError


def build_parser():
    p = argparse.ArgumentParser(prog="demcal doe", description=__doc__.split(":", 1)[1].strip())
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)

    a = sub.add_parser("analyze", help="fit a response surface, Type III ANOVA, R2 etc.")
    a.add_argument("file", metavar="FILE.csv")
    a.add_argument("--factors", required=True, help="comma-separated factor columns")
    a.add_argument("--response", required=True, help="response column")
    a.add_argument("--model", default="quadratic", choices=["linear", "interaction", "quadratic"])
    a.add_argument("--code", action="store_true",
                   help="code each factor column from its own min/max to -1..+1 first")
    a.add_argument("--reduce", type=float, metavar="ALPHA",
                   help="then drop non-significant terms hierarchically at this alpha")
    a.add_argument("--json", action="store_true", help="print one JSON object")

    s = sub.add_parser("screen", help="main-effects ANOVA of a two-level screening design")
    s.add_argument("file", metavar="FILE.csv")
    s.add_argument("--factors", required=True)
    s.add_argument("--response", required=True)
    s.add_argument("--alpha", type=float, default=0.05)
    s.add_argument("--json", action="store_true")

    for name, help_ in (("pb", "Plackett-Burman design"), ("bbd", "Box-Behnken design"),
                        ("ccd", "central composite design")):
        d = sub.add_parser(name, help=help_ + " as CSV")
        d.add_argument("--factors", required=True,
                       help="number of factors or comma-separated names")
        d.add_argument("--low", help="comma-separated low levels (natural units)")
        d.add_argument("--high", help="comma-separated high levels (natural units)")
        d.add_argument("--out", help="write the CSV here instead of stdout")
        if name == "pb":
            d.add_argument("--runs", type=int, default=12, choices=[8, 12, 16, 20, 24])
            d.add_argument("--dummies", action="store_true",
                           help="also write the spare columns as dummy factors")
        else:
            d.add_argument("--center", type=int, default=3, help="centre points")
        if name == "ccd":
            d.add_argument("--alpha", default="rotatable", help="rotatable, face or a number")

    t = sub.add_parser("path", help="steepest-ascent path as CSV")
    t.add_argument("--coefs", required=True, help="coded first-order coefficients")
    t.add_argument("--center", required=True, help="natural-unit centre")
    t.add_argument("--half-range", required=True, help="natural units per coded unit")
    t.add_argument("--steps", type=int, default=5)
    t.add_argument("--rate", type=float, default=1.0,
                   help="coded step of the factor with the largest coefficient")
    t.add_argument("--start", type=int, default=0)
    t.add_argument("--descent", action="store_true")
    t.add_argument("--names", help="comma-separated factor names")
    t.add_argument("--out")
    q = sub.add_parser("select", help="the path step to keep: nearest the target, stop rule")
    q.add_argument("--responses", required=True, help="responses along the path, in order")
    q.add_argument("--target", required=True, type=float)
    q.add_argument("--tol", type=float, help="stop at the first step within this distance")
    q.add_argument("--patience", type=int, default=1,
                   help="stop after the distance grew this many steps in a row")
    q.add_argument("--json", action="store_true")
    return p


def _dumps(obj):
    """JSON text; refuses NaN/inf (the results write them as null)."""
    return json.dumps(obj, indent=2, allow_nan=False)


def _emit(text, out):
    if out:
        with open(out, "w", encoding="utf-8") as fh:
            fh.write(text)
        print(f"wrote {out}", file=sys.stderr)
    else:
        sys.stdout.write(text)


def _names(spec):
    from demcal.doe.io import parse_list

    try:
        return [f"x{i + 1}" for i in range(int(spec))]
    except ValueError:
        return parse_list(spec, "--factors")


def _design_csv(args):
    import numpy as np
    import pandas as pd

    from demcal.doe import box_behnken, central_composite, plackett_burman, to_natural
    from demcal.doe.io import parse_list

    names = _names(args.factors)
    k = len(names)
    if args.action == "pb":
        D = plackett_burman(args.runs)
        if k > D.shape[1]:
            raise InputError("--factors", f"a {args.runs}-run design holds at most {D.shape[1]}")
        if args.dummies:
            names = names + [f"dummy{i + 1}" for i in range(D.shape[1] - k)]
        D = D[:, : len(names)]
    elif args.action == "bbd":
        D = box_behnken(k, args.center)
    else:
        alpha = args.alpha
        try:
            alpha = float(alpha)
        except ValueError:
            pass
        D = central_composite(k, args.center, alpha)
    if (args.low is None) != (args.high is None):
        raise InputError("--low/--high", "give both or neither")
    df = pd.DataFrame(D, columns=names)
    if args.low is not None:
        lo, hi = parse_list(args.low, "--low", float), parse_list(args.high, "--high", float)
        if len(lo) != k or len(hi) != k:
            raise InputError("--low/--high", f"expected {k} values each")
        nat = to_natural(D[:, :k], np.array(lo), np.array(hi))
        for j in range(k):
            df[names[j]] = nat[:, j]
    df.insert(0, "run", np.arange(1, len(df) + 1))
    return df.to_csv(index=False, float_format="%.6g")


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    from demcal.doe.io import parse_list, read_runs

    if args.action in ("pb", "bbd", "ccd"):
        _emit(_design_csv(args), args.out)
        return 0
    if args.action == "path":
        import numpy as np

        from demcal.doe import steepest_ascent_path

        b = parse_list(args.coefs, "--coefs", float)
        c = parse_list(args.center, "--center", float)
        h = parse_list(args.half_range, "--half-range", float)
        names = parse_list(args.names, "--names") if args.names else None
        if not len(b) == len(c) == len(h) or (names and len(names) != len(b)):
            raise InputError("--coefs/--center/--half-range", "need the same number of values")
        df = steepest_ascent_path(np.array(b), np.array(c), np.array(h), args.steps,
                                  -1 if args.descent else 1, rate=args.rate, start=args.start,
                                  names=names)
        _emit(df.to_csv(index=False, float_format="%.6g"), args.out)
        return 0

    if args.action == "select":
        from demcal.doe import select_step, stop_index

        r = parse_list(args.responses, "--responses", float)
        stop = stop_index(r, args.target, args.tol, args.patience)
        best = select_step(r, args.target)
        out = {"nearest": best, "stop": stop, "distance": abs(r[best] - args.target),
               "go_on": stop is None}
        if args.json:
            print(_dumps(out))
        else:
            print(f"nearest step: {best} (response {r[best]:g}, distance "
                  f"{out['distance']:.4g}); " + ("the stop rule says go on" if stop is None
                                                  else f"the stop rule stops, keeping step {stop}"))
        return 0

    factors = parse_list(args.factors, "--factors")
    X, y = read_runs(args.file, factors, args.response)
    if args.action == "screen":
        from demcal.analysis import screening_anova

        res = screening_anova(X, y, factors)
        out = res.to_dict()
        out["significant"] = res.significant(args.alpha)
        out["alpha"] = args.alpha
        if args.json:
            print(_dumps(out))
        else:
            print(res.table.to_string(float_format=lambda v: f"{v:.4g}"))
            r = res.resid
            print(f"error: SS {r['sum_sq']:.4g} on {r['df']:g} df, MS {r['ms']:.4g}")
            print(f"significant at alpha={args.alpha:g}: {', '.join(out['significant']) or 'none'}")
        return 0

    from demcal.analysis import ResponseSurface

    if args.code:
        lo, hi = X.min(axis=0), X.max(axis=0)
        for j, f in enumerate(factors):
            if hi[j] == lo[j]:
                raise InputError(f, "factor has a single level; it cannot be estimated")
        X = (X - (lo + hi) / 2) / ((hi - lo) / 2)
    rs = ResponseSurface(model=args.model).fit(X, y, factors)
    if args.reduce is not None:
        rs = rs.reduce(args.reduce)
    out = rs.to_dict()
    if args.json:
        print(_dumps(out))
        return 0
    print(rs.terms_.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print()
    print(rs.anova_table().to_string(index=False, float_format=lambda v: f"{v:.4g}",
                                     na_rep=""))
    print()
    f = lambda v: "n/a" if v is None else f"{v:.4g}"
    print(f"model F = {f(out['F'])}, p = {f(out['p'])}, df_resid = {f(out['df_resid'])}, "
          f"MS_resid = {f(out['ms_resid'])}")
    print(f"R2 = {f(out['r2'])}, adj R2 = {f(out['adj_r2'])}, pred R2 = {f(out['pred_r2'])}, "
          f"adeq precision = {f(out['adeq_precision'])}, C.V. % = {f(out['cv_percent'])}")
    if out["lack_of_fit"]:
        lof = out["lack_of_fit"]
        print(f"lack of fit: F = {f(lof['F'])}, p = {f(lof['p'])} "
              f"({f(lof['df_lof'])} and {f(lof['df_pe'])} df)")
    print(rs.equation())
    return 0
