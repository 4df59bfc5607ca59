"""The quick preset of the wheat study, end to end on the real virtual test (long)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_quick_preset_end_to_end(tmp_path):
    out = tmp_path / "quick"
    r = subprocess.run(
        [sys.executable, "-m", "demcal", "calibrate", "--preset", "quick", "--out", str(out),
         "--json", "--quiet"],
        capture_output=True, text=True, timeout=3600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout)
    assert res["preset"] == "quick"
    assert set(res["parameters"]) == {"wheat-wheat", "wheat-steel", "wheat-rubber"}
    assert "verdict" in res["validation"]["steel"]
    assert "QUICK PRESET" in (out / "report.html").read_text()
    # a second invocation computes nothing
    r2 = subprocess.run(
        [sys.executable, "-m", "demcal", "calibrate", "--preset", "quick", "--out", str(out),
         "--json", "--quiet"],
        capture_output=True, text=True, timeout=600,
    )
    assert json.loads(r2.stdout)["runs"]["computed"] == 0
