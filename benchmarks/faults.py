"""Faults injected into real `demcal calibrate` processes, and what they cost.

    python benchmarks/faults.py [--trials 5] [--delay 0.3] [--seed 0] [--json out.json]

Runs the quick campaign of the shipped study on the stand-in virtual test of the test
suite (tests/unit/test_campaign_standin.py: the same workflow, store, executors and
workers, each run sleeping ``--delay`` seconds instead of a DEM pile), 2 local workers,
and per trial, at a random moment while runs are in flight:

- ``SIGKILL``: the campaign process alone (what the OOM killer does), then the same
  command again;
- ``SIGTERM``: the campaign process alone (systemd, kill), then the same command again;
- ``SIGINT``: the whole process group (Ctrl-C in a terminal), then the same command;
- ``worker``: one worker process SIGKILLed; the campaign goes on to the end;
- ``second``: a second campaign on the same store while the first runs.

For each: the workers still alive 10 s after the campaign ended (goal 0), finished runs
lost (done before the fault, not done after the rerun; goal 0), finished runs computed
again after the fault (goal 0), runs retried, and whether the final result (calibrated
table and validation sample) equals an undisturbed campaign's. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
UNIT = ROOT / "tests" / "unit"
HELPER = UNIT / "test_campaign_standin.py"
sys.path.insert(0, str(UNIT))


def campaign(study, out, delay, *extra, group=True):
    env = {**os.environ, "STANDIN_DELAY": str(delay)}
    cmd = [sys.executable, str(HELPER), str(study), "--preset", "quick", "--out", str(out),
           "--workers", "2", "--json", "--quiet", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=group)


def rows(db: Path) -> dict:
    if not db.exists():
        return {}
    con = sqlite3.connect(db, timeout=30)
    try:
        return {h: (s, a, f) for h, s, a, f in con.execute(
            "SELECT input_hash, status, attempts, finished_at FROM runs")}
    except sqlite3.OperationalError:
        return {}
    finally:
        con.close()


def busy(out: Path) -> int:
    return len(list((out / "progress").glob("*.json")))


def result_of(stdout: str) -> dict:
    r = json.loads(stdout)
    return {"parameters": r["parameters"], "validation": r["validation"]}


def signal_trial(study, work, delay, sig, to_group, rng, reference) -> dict:
    from _procs import descendants, kill_all, wait_gone

    out = work / "out"
    db = out / "campaign.sqlite"
    p = campaign(study, out, delay)
    t0 = time.monotonic()
    while busy(out) < 2 and time.monotonic() - t0 < 300:
        time.sleep(0.02)
    time.sleep(rng.uniform(0.0, 8.0))
    workers = descendants(p.pid)
    (os.killpg if to_group else os.kill)(p.pid, sig)
    p.wait(timeout=300)
    left = wait_gone(workers, 10.0)
    kill_all(left)  # orphans would hold the pipes open for good
    _, err = p.communicate(timeout=300)
    before = rows(db)
    q = campaign(study, out, 0.0)
    so, se = q.communicate(timeout=600)
    after = rows(db)
    done = {h: r for h, r in before.items() if r[0] == "done"}
    return {
        "exit": p.returncode, "message": "To resume, run the same command again" in err,
        "workers_left": len(left), "done_at_fault": len(done),
        "unfinished_at_fault": sum(r[0] != "done" for r in before.values()),
        "lost": sum(h not in after or after[h][0] != "done" for h in done),
        "recomputed": sum(after.get(h, r) != r for h, r in done.items()),
        "rerun_exit": q.returncode, "same_result": q.returncode == 0
        and result_of(so) == reference,
    }


def worker_trial(study, work, delay, rng, reference) -> dict:
    from _procs import descendants

    out = work / "out"
    p = campaign(study, out, delay)
    t0 = time.monotonic()
    while busy(out) < 2 and time.monotonic() - t0 < 300:
        time.sleep(0.02)
    time.sleep(rng.uniform(0.0, 8.0))
    victim = rng.choice(descendants(p.pid))
    os.kill(victim, signal.SIGKILL)
    so, se = p.communicate(timeout=600)
    after = rows(out / "campaign.sqlite")
    return {
        "exit": p.returncode, "failed": sum(r[0] == "failed" for r in after.values()),
        "retried": sum(r[1] > 1 for r in after.values()),
        "same_result": p.returncode == 0 and result_of(so) == reference,
    }


def second_trial(study, work, delay, rng) -> dict:
    out = work / "out"
    a = campaign(study, out, delay)
    t0 = time.monotonic()
    while busy(out) < 2 and time.monotonic() - t0 < 300:
        time.sleep(0.02)
    time.sleep(rng.uniform(0.0, 2.0))
    b = campaign(study, out, 0.0)
    _, eb = b.communicate(timeout=300)
    a.communicate(timeout=600)
    after = rows(out / "campaign.sqlite")
    return {"refused": b.returncode == 2 and "in use by another campaign" in eb,
            "exit": a.returncode, "started_twice": sum(r[1] > 1 for r in after.values())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--delay", type=float, default=0.3, help="seconds per stand-in run")
    ap.add_argument("--seed", type=int, default=0, help="seeds the moments of the faults")
    ap.add_argument("--json", help="write every trial here")
    a = ap.parse_args(argv)
    from test_campaign_standin import standin_toml

    rng = random.Random(a.seed)
    base = Path(tempfile.mkdtemp(prefix="demcal-faults-"))
    study = standin_toml(base)
    ref = campaign(study, base / "reference", 0.0)
    so, se = ref.communicate(timeout=600)
    assert ref.returncode == 0, se
    reference = result_of(so)
    trials: dict[str, list] = {k: [] for k in ("SIGKILL", "SIGTERM", "SIGINT", "worker",
                                               "second")}
    for i in range(a.trials):
        for name, sig, group in (("SIGKILL", signal.SIGKILL, False),
                                 ("SIGTERM", signal.SIGTERM, False),
                                 ("SIGINT", signal.SIGINT, True)):
            work = Path(tempfile.mkdtemp(dir=base))
            trials[name].append(signal_trial(study, work, a.delay, sig, group, rng,
                                             reference))
            print(name, i, trials[name][-1], file=sys.stderr, flush=True)
        work = Path(tempfile.mkdtemp(dir=base))
        trials["worker"].append(worker_trial(study, work, a.delay, rng, reference))
        print("worker", i, trials["worker"][-1], file=sys.stderr, flush=True)
        work = Path(tempfile.mkdtemp(dir=base))
        trials["second"].append(second_trial(study, work, a.delay, rng))
        print("second", i, trials["second"][-1], file=sys.stderr, flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(trials, indent=1))
    n = a.trials
    print("| fault | trials | workers left | finished runs at the fault | lost | "
          "recomputed | result as undisturbed |")
    print("|---|---|---|---|---|---|---|")
    for name in ("SIGKILL", "SIGTERM", "SIGINT"):
        t = trials[name]
        print(f"| {name} | {n} | {sum(x['workers_left'] for x in t)} | "
              f"{sum(x['done_at_fault'] for x in t)} | {sum(x['lost'] for x in t)} | "
              f"{sum(x['recomputed'] for x in t)} | "
              f"{sum(x['same_result'] for x in t)}/{n} |")
    t = trials["worker"]
    print(f"| worker SIGKILL | {n} | - | - | {sum(x['failed'] for x in t)} failed | "
          f"{sum(x['retried'] for x in t)} retried | {sum(x['same_result'] for x in t)}/{n} |")
    t = trials["second"]
    print(f"| second campaign | {n} | - | - | refused {sum(x['refused'] for x in t)}/{n} | "
          f"{sum(x['started_twice'] for x in t)} started twice | - |")
    codes = {name: sorted({x["exit"] for x in trials[name]}) for name in trials}
    print(f"\nexit statuses: {codes}; resume message printed: "
          f"{sum(x['message'] for k in ('SIGTERM', 'SIGINT') for x in trials[k])}/{2 * n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
