"""A/B speed of the engine: the working tree against an earlier commit, in one script.

Each side runs the reference funnel case (``demcal.dem.reference.run_funnel``) in its own
process, importing ``demcal`` from its own source tree (the earlier commit is checked
out in a temporary git worktree); the runs alternate A, B, A, B ... so that slow drifts
of a shared machine fall on both sides. Prints each wall time, the medians and the ratio
B / A (B = the working tree), and the step and rebuild counts of each run (the same
counts for a change that keeps the trajectory).

    python benchmarks/bench_ab.py --ref dcd011a [--repeats 2] [--threads 1] [--t-end 2.0]

Kernel compilation is excluded (``run_funnel`` reports its load time apart); the first
run of each side compiles into Numba's cache of that source tree.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CODE = """
import json, sys
from demcal.dem.reference import run_funnel
r = run_funnel(threads={threads}, t_end={t_end}, rolling_model={rolling!r})
print(json.dumps({{k: r[k] for k in ("wall_s", "steps", "rebuilds", "spheres",
                                    "compile_s")}}))
"""


def run_side(src: Path, threads: int, t_end, rolling: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    code = _CODE.format(threads=threads, t_end=t_end, rolling=rolling)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, cwd=src.parent)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", required=True, help="git commit of side A")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--t-end", type=float, default=None, help="simulated time [s] (2.0)")
    ap.add_argument("--rolling", default="rvd")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="demcal-ab-") as tmp:
        wt = Path(tmp) / "ref"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(wt),
                        a.ref], check=True)
        try:
            sides = {"A": wt / "src", "B": ROOT / "src"}
            runs = {"A": [], "B": []}
            for k in range(a.repeats):
                for name, src in sides.items():
                    r = run_side(src, a.threads, a.t_end, a.rolling)
                    runs[name].append(r)
                    print(f"run {k + 1} {name} ({a.ref if name == 'A' else 'working tree'}): "
                          f"wall {r['wall_s']:.2f} s, steps {r['steps']}, rebuilds "
                          f"{r['rebuilds']}, spheres {r['spheres']}", file=sys.stderr)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
                           check=False)
    med = {n: statistics.median(r["wall_s"] for r in v) for n, v in runs.items()}
    ratio = med["B"] / med["A"]
    print(f"median wall: A {med['A']:.2f} s, B {med['B']:.2f} s; B / A = {ratio:.3f} "
          f"({a.threads} thread(s), {a.repeats} runs each)", file=sys.stderr)
    if a.json:
        print(json.dumps({"ref": a.ref, "threads": a.threads, "runs": runs, "median_s": med,
                          "ratio_b_over_a": ratio}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
