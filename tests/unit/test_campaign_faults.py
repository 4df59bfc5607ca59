"""Faults a campaign survives: a worker killed mid-run, SIGINT/SIGTERM, SIGKILL of the
campaign, two campaigns on one store, a read-only or full disk.

Everything runs the cheap stand-in virtual test (test_campaign_standin.py); the
process-level cases drive ``demcal calibrate`` in a subprocess through that module.
"""

from __future__ import annotations

import os
import signal
from dataclasses import replace
from pathlib import Path

from test_campaign_standin import standin_repose

from demcal.campaign import tasks
from demcal.campaign.executors import LocalExecutor
from demcal.campaign.schema import load_study
from demcal.campaign.store import Store
from demcal.campaign.workflow import Campaign


def _killer(marker_dir=None, **kw):
    """The stand-in, but the worker running seed 1300 dies the first time (SIGKILL, as the
    out-of-memory killer does) and the one running seed 1500 dies every time."""
    seed = kw["seed"]
    if seed == 1300:
        mark = Path(marker_dir) / "killed-1300"
        if not mark.exists():
            mark.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
    if seed == 1500:
        os.kill(os.getpid(), signal.SIGKILL)
    return standin_repose(**kw)


def test_a_worker_killed_mid_run_is_retried_once_elsewhere_then_failed(tmp_path):
    tasks.register("killer", _killer, version="v1")
    s = load_study()
    s = replace(s, virtual_test=replace(s.virtual_test, name="killer",
                                        options={"marker_dir": str(tmp_path)}))
    store = Store(tmp_path / "s.sqlite")
    ex = LocalExecutor(workers=2)
    try:
        r = Campaign(s, store, ex, preset="quick", out_dir=tmp_path).run()  # goes on
    finally:
        ex.shutdown()
    runs = {x.seed: x for x in store.all_runs()}
    attempts = dict(store.con.execute("SELECT seed, attempts FROM runs").fetchall())
    assert runs[1300].status == "done" and attempts[1300] == 2  # retried, then fine
    assert runs[1500].status == "failed" and attempts[1500] == 2
    assert runs[1500].error.count("died (killed by SIGKILL)") == 2
    assert "run again on another worker" in runs[1500].error
    # no other run was computed twice: the other worker's run survived each kill
    assert {k: v for k, v in attempts.items() if k not in (1300, 1500)} == \
        {k: 1 for k in attempts if k not in (1300, 1500)}
    assert ex.n_lost == 3
    assert r["runs"]["failed"] == 1 and r["validation"]["steel"]["sample"]
    assert any(d["what"].startswith("1 run(s) failed") for d in r["decisions"])
