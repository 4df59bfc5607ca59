"""Both calibration routes on the same study and the same store: simulations, wall time
and validation of each.

    python benchmarks/bench_routes.py [STUDY.toml] [--preset quick] [--workers N]
                                      [--out DIR] [--standin] [--keep-store] [--json F]

Runs ``demcal calibrate --method pb`` and then ``--method bayes`` (in this process,
through the CLI, so each writes its report, exports and invocation row) with one store,
``OUT/campaign.sqlite``, emptied first unless ``--keep-store``: the PB route computes
all its runs, the Bayesian route reuses any whose inputs match and computes the rest.
Prints one line per route and plate (simulations used, computed and reused, wall time,
validation mean, t-test and TOST p, equivalence) and the Bayesian route's stop; the
second report (``OUT/bayes/report.html``) has the routes side by side.

``--standin`` runs the campaign's cheap stand-in virtual test
(``tests/unit/test_campaign_standin.py``: an analytic angle plus noise) instead of
real piles: the whole benchmark then takes seconds (``--delay S`` makes each stand-in
simulation sleep S seconds, so that wall times weigh the simulations as real piles
do), and shows the routes' logic, not a calibration.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _standin_study(study: str | None, out: Path, delay: float) -> Path:
    sys.path.insert(0, str(ROOT / "tests" / "unit"))
    import test_campaign_standin as mod  # by module name, so that workers unpickle it

    from demcal.campaign import tasks

    tasks.register("standin", mod.standin_repose, version="standin-1")
    if study is None:
        from importlib.resources import files

        text = files("demcal").joinpath("data/studies/wheat2025.toml").read_text("utf-8")
    else:
        text = Path(study).read_text("utf-8")
    if 'name = "repose"' not in text:
        raise SystemExit("--standin: the study's [virtual_test] must name \"repose\"")
    text = text.replace('name = "repose"', 'name = "standin"', 1)
    if delay:  # seconds per simulation, so that wall times weigh the simulations
        text = text.replace('name = "standin"', f'name = "standin"\noptions = {{ delay = '
                            f'{delay:g} }}', 1)
    path = out / "study-standin.toml"
    path.write_text(text, "utf-8")
    return path


def _calibrate(args: list[str]) -> tuple[dict, float]:
    from demcal.cli.main import main as demcal

    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        rc = demcal(["calibrate", *args, "--json"])
    wall = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"demcal calibrate {' '.join(args)} exited with {rc}")
    return json.loads(buf.getvalue()), wall


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("study", nargs="?", help="study file (default: the shipped wheat study)")
    p.add_argument("--preset", default="quick")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--out", default="demcal-out/bench-routes")
    p.add_argument("--standin", action="store_true",
                   help="the cheap stand-in virtual test instead of real piles")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="with --standin: wall seconds each stand-in simulation sleeps")
    p.add_argument("--keep-store", action="store_true",
                   help="keep OUT/campaign.sqlite (default: start from an empty store)")
    p.add_argument("--quiet", action="store_true", help="no campaign progress on stderr")
    p.add_argument("--json", help="write the figures here as JSON")
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "campaign.sqlite"
    if not a.keep_store:
        for suffix in ("", "-wal", "-shm"):
            Path(f"{store}{suffix}").unlink(missing_ok=True)
    study = str(_standin_study(a.study, out, a.delay)) if a.standin else a.study
    common = [*([study] if study else []), "--preset", a.preset, "--store", str(store)]
    common += ["--workers", str(a.workers)] if a.workers is not None else []
    common += ["--quiet"] if a.quiet else []
    rows, figures = [], {}
    for method in ("pb", "bayes"):
        res, wall = _calibrate([*common, "--method", method, "--out", str(out / method)])
        r = res["runs"]
        figures[method] = {"simulations": r["total"], "computed": r["computed"],
                           "reused": r["reused"], "wall_s": wall,
                           "validation": res["validation"], "parameters": res["parameters"]}
        if method == "bayes":
            figures[method]["stop"] = res["bayes"]["stop"]
        for plate, v in res["validation"].items():
            one, tost = v["one_sample"], v["tost"] or {}
            rows.append(f"{method:<6} {r['total']:>4} sims ({r['computed']:>3} computed, "
                        f"{r['reused']:>3} reused) {wall:8.1f} s  {plate:<7} mean "
                        f"{one['mean']:7.3f} (target {v['ref_mean']:g}, n = {one['n']}) "
                        f"t-test p {one['p']:.3g}, TOST p {tost.get('p', float('nan')):.3g}: "
                        f"{'equivalent' if tost.get('equivalent') else 'NOT equivalent'}")
    label = "stand-in virtual test" if a.standin else "virtual test of the study"
    print(f"routes on {study or 'the shipped study'} ({label}), preset {a.preset}, "
          f"store {store}:")
    print("\n".join(rows))
    print(f"bayes stopped: {figures['bayes']['stop']['reason']} "
          f"({figures['bayes']['stop']['why']})")
    print(f"reports: {out / 'pb' / 'report.html'}, {out / 'bayes' / 'report.html'} "
          "(the second compares the routes)")
    if a.json:
        Path(a.json).write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
