"""``demcal virtual level-uq``: the leveling test at a finished Bayesian campaign's
posterior samples and a PB campaign's calibrated set (:mod:`demcal.campaign.level_uq`).

    demcal virtual level-uq --campaign BAYES_OUT [--pb PB_OUT] --out DIR [--samples N]
                            [--replicates K] [--study FILE] [--store FILE]
                            [--workers W] [--dask ADDR] [--executor local|serial|dask|gpu]
                            [--gpu-backend cuda|cpu]

Writes ``level_uq.json`` and ``level_uq.png`` in DIR; the runs go to the store (default
``DIR/level_runs.sqlite``): run the same command again and finished runs are reused.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main(a) -> int:
    from demcal.campaign.executors import check_executor, describe, make_executor
    from demcal.campaign.level_uq import draw_level_uq, level_study, run_level_uq
    from demcal.campaign.runner import Runner
    from demcal.campaign.schema import load_study
    from demcal.campaign.schema.run import executor_choice
    from demcal.campaign.store import Store
    from demcal.campaign.tasks import get_test
    from demcal.errors import InputError

    if a.campaign is None and a.pb is None:
        raise InputError("--campaign", "give a Bayesian campaign's folder (--campaign), a "
                         "calibrated campaign's folder (--pb), or both")
    if a.samples is not None and a.samples < 1:
        raise InputError("--samples", f"expected >= 1, got {a.samples}")
    if a.replicates < 0 or (a.replicates and a.pb is None):
        raise InputError("--replicates", "expected >= 0, with --pb (the seeds are run at "
                         f"the calibrated set), got {a.replicates}")
    study, _ = level_study(load_study(a.study))
    ex, gb, ex_where, gb_where = executor_choice(study.run, a.executor, a.gpu_backend)
    workers = a.workers if a.workers is not None or ex == "gpu" else 1
    # before any run: an executor that cannot run here (no GPU for cuda) stops now
    check_executor(ex, workers, a.dask, gb, ex_where, gb_where, "--dask")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    store = Store(a.store or out / "level_runs.sqlite")
    executor = make_executor(workers, a.dask, ex, gb, ex_where, gb_where, "--dask")
    stream = None if a.quiet else sys.stderr
    inv = store.begin_invocation(study.name, "level-uq", " ".join(sys.argv))
    runner = Runner(study, get_test("level"), store, executor, out, stream, 10.0, inv)
    status = "failed"
    try:
        record = run_level_uq(study, runner, a.campaign, a.pb, a.samples, a.replicates)
        status = "done"
    finally:
        executor.shutdown(cancel=status != "done")
        c = runner.counts()
        store.end_invocation(inv, status, c.computed, c.reused, c.failed,
                             {"executor": describe(executor), "runs": c.to_dict()})
        runner.close()
        store.close()
    record["runs"] = c.to_dict()
    record["executor"] = describe(executor)
    (out / "level_uq.json").write_text(json.dumps(record, indent=1))
    draw_level_uq(record, out / "level_uq.png")
    if a.json:
        json.dump(record, sys.stdout, indent=1)
        print()
        return 0
    for name in ("posterior", "pb"):
        if name in record:
            d = record[name]
            if d["n"] < 2:  # one run: no spread to give
                print(f"{name}: draft {d['mean']:.4g} N (n = {d['n']})")
                continue
            print(f"{name}: draft {d['mean']:.4g} N (SD {d['sd']:.3g}, 90 % interval "
                  f"{d['q05']:.4g} - {d['q95']:.4g} N, n = {d['n']})")
    print(f"runs: {c.computed} computed, {c.reused} reused; {out / 'level_uq.json'}")
    return 0
