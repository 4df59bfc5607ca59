"""The quick preset of the wheat study, end to end on the real virtual test (long)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from _campaign_checks import check_result_against_study  # noqa: E402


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
    # the decisions, the final table and the validation are those the study file implies,
    # recomputed from the runs the result holds
    from demcal.campaign.presets import apply_preset
    from demcal.campaign.schema import load_study

    full = json.loads((out / "result.json").read_text())
    check_result_against_study(full, apply_preset(load_study(), "quick")[0])
    # a second invocation computes nothing
    r2 = subprocess.run(
        [sys.executable, "-m", "demcal", "calibrate", "--preset", "quick", "--out", str(out),
         "--json", "--quiet"],
        capture_output=True, text=True, timeout=600,
    )
    assert json.loads(r2.stdout)["runs"]["computed"] == 0
