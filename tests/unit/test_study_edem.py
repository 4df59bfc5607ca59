"""The study's EDEM runs as demcal's reference case: the parameter sets read from the
tables, and the comparison (offset, line, r, demcal's own screening) on known inputs."""

from __future__ import annotations

import numpy as np
import pytest

from demcal.study import edem


def test_points_are_the_tables_parameter_sets():
    steel = edem.study_points("06")
    assert len(steel) == 12 and all(p["plate"] == "steel" for p in steel)
    p1 = steel[0]  # table06 run 1: x1..x6 = + + - + + +
    assert p1["pairs"] == {
        "wheat-steel.restitution": 0.572, "wheat-steel.static_friction": 0.594,
        "wheat-steel.rolling_friction": 0.063, "wheat-wheat.restitution": 0.62,
        "wheat-wheat.static_friction": 0.58, "wheat-wheat.rolling_friction": 0.1}
    assert p1["study_deg"] == 31.26
    rubber = edem.study_points("08")
    assert rubber[11]["pairs"]["wheat-rubber.static_friction"] == 0.522  # run 12: all low
    assert rubber[0]["plate"] == "rubber"
    bbd = edem.study_points("14")
    assert len(bbd) == 15
    assert bbd[0]["pairs"] == {"wheat-steel.restitution": 0.470,
                               "wheat-steel.static_friction": 0.492,
                               "wheat-steel.rolling_friction": 0.113}
    assert [p["study_deg"] for p in bbd[-3:]] == [31.93, 33.91, 32.30]


def _fake_runs(table, fn, seeds=(0, 1), noise=0.3):
    rng = np.random.default_rng(0)
    runs = {}
    for p in edem.study_points(table):
        for s in seeds:
            rec = {"key": edem.run_key(p, s, {}), "point": p, "seed": s, "settings": {},
                   "result": {"angle_of_repose_deg": fn(p) + noise * rng.standard_normal()}}
            runs[rec["key"]] = rec
    return runs


def test_the_comparison_recovers_a_known_offset_line_and_effects(tmp_path):
    # demcal = 5 + 0.8 x study: offset, slope and r follow, and a strong x2 effect of
    # demcal's own is named by its screening while the study's are not
    runs = _fake_runs("06", lambda p: 5.0 + 0.8 * p["study_deg"] + 3.0 * p["coded"]["x2"])
    c = edem.compare(runs, "06")
    study = np.array([p["study_deg"] for p in edem.study_points("06")])
    dem = np.array([q["demcal_deg"] for q in c.points])
    assert c.offset_deg == pytest.approx(np.mean(dem - study))
    assert c.n_runs == 24 and c.seed_sd_deg == pytest.approx(0.3, rel=0.5)
    assert "x2" in c.significant and c.study_significant == ["x1", "x2", "x3"]
    flat = edem.compare(_fake_runs("06", lambda p: 5.0 + 0.8 * p["study_deg"], noise=0.05),
                        "06")
    assert flat.slope == pytest.approx(0.8, abs=0.02) and flat.r > 0.99
    assert flat.intercept == pytest.approx(5.0, abs=0.6)
    png = edem.draw_comparison([c, flat], str(tmp_path / "e.png"))
    assert open(png, "rb").read(4) == b"\x89PNG"


def test_a_table_with_no_runs_has_no_comparison():
    assert edem.compare({}, "14") is None
