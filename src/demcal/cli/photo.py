"""``demcal photo angle IMAGE``: angle of repose from a photograph of a pile taken level
with the platform (Otsu foreground, largest region, top boundary, robust flank fits).

    demcal photo angle pile.jpg [--json] [--out annotated.png] [--polarity dark|light]
                                [--grain-px 22]
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="demcal photo", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="action", required=True)
    a = sub.add_parser("angle", help="angle of repose of the pile in IMAGE")
    a.add_argument("image")
    a.add_argument("--json", action="store_true", help="print the result as JSON")
    a.add_argument("--out", help="write the image with boundary and fits drawn (PNG)")
    a.add_argument("--polarity", choices=("auto", "dark", "light"), default="auto",
                   help="pile darker or lighter than the background (default: auto)")
    a.add_argument("--base-row", type=float, default=None,
                   help="image row of the platform's top edge [px] (default: lowest "
                   "point of the top boundary)")
    a.add_argument("--method", choices=("lsq", "huber", "theilsen", "ransac"), default="lsq")
    a.add_argument("--grain-px", type=float, default=None,
                   help="thickness of one grain lying on the platform [px]: the flank then "
                   "ends --skirt grain thicknesses above the platform (recommended)")
    a.add_argument("--skirt", type=float, default=2.0,
                   help="toe cut in grain thicknesses, with --grain-px (default 2)")
    a.add_argument("--toe", type=float, default=0.15,
                   help="toe cut as a fraction of the height, without --grain-px")
    a.add_argument("--cap", type=float, default=0.20, help="height fraction cut at the top")
    args = p.parse_args(argv)
    from demcal.imaging.photo import draw_photo, photo_angle

    res = photo_angle(args.image, polarity=args.polarity, base_row=args.base_row,
                      toe=args.toe, cap=args.cap, method=args.method, grain_px=args.grain_px,
                      skirt=args.skirt)
    if args.out:
        draw_photo(args.image, res, args.out)
    if args.json:
        d = res.to_dict()
        d["image"] = args.image
        if args.out:
            d["annotated"] = args.out
        json.dump(d, sys.stdout, indent=2)
        print()
    else:
        for f in res.flanks:
            print(f"{f.label:>5} flank: {f.angle_deg:.2f} deg ({f.n_points} boundary points)")
        print(f"angle of repose: {res.angle_deg:.2f} deg")
        if args.out:
            print(f"annotated image: {args.out}")
    return 0
