"""Kill a campaign with SIGKILL mid-way, run it again: nothing finished is recomputed and
the result equals an uninterrupted run's."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from test_campaign_standin import standin_toml

HELPER = Path(__file__).with_name("test_campaign_standin.py")


def _cli(study, out, *extra, **kw):
    cmd = [sys.executable, str(HELPER), str(study), "--preset", "quick", "--out", str(out),
           "--workers", "2", "--json", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kw)


def _done(db: Path) -> dict[str, float]:
    if not db.exists():
        return {}
    con = sqlite3.connect(db, timeout=10)
    try:
        rows = con.execute("SELECT input_hash, finished_at FROM runs WHERE status = 'done'")
        return dict(rows.fetchall())
    except sqlite3.OperationalError:  # schema not created yet
        return {}
    finally:
        con.close()


def test_sigkill_then_resume(tmp_path):
    study = standin_toml(tmp_path, delay=0.08)
    out = tmp_path / "killed"
    db = out / "campaign.sqlite"
    p = _cli(study, out, start_new_session=True)
    t0 = time.time()
    while len(_done(db)) < 12 and time.time() - t0 < 600:  # a hang guard only
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)  # the campaign and its workers, at once
    p.wait()
    before = _done(db)
    assert 12 <= len(before)
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()

    p2 = _cli(study, out)
    so, se = p2.communicate(timeout=600)
    assert p2.returncode == 0, se
    res = json.loads(so)
    after = _done(db)
    # finished runs were not recomputed: same rows, same finish time
    assert all(after[h] == t for h, t in before.items())
    assert res["runs"]["reused"] >= len(before)
    assert res["runs"]["computed"] == res["runs"]["total"] - res["runs"]["reused"]
    assert f"{res['runs']['reused']} reused" in (out / "report.md").read_text()

    p3 = _cli(study, tmp_path / "clean")
    so3, se3 = p3.communicate(timeout=600)
    assert p3.returncode == 0, se3
    clean = json.loads(so3)
    assert clean["parameters"] == res["parameters"]
    assert clean["validation"] == res["validation"]
