"""The study, recomputed: key figures against hand computations from the raw CSVs,
and the list of disagreements with the published tables (a regression record)."""

import json
import math

import numpy as np
import pytest
from scipy import stats

from demcal.study import load_grain, load_table, reproduce


@pytest.fixture(scope="module")
def result():
    return reproduce(random_state=0)


def _check(result, quantity_part):
    hits = [c for c in result.checks if quantity_part in c.quantity]
    assert hits, quantity_part
    return hits[0]


def test_pb_steel_effects_by_hand(result):
    d = load_table("pb_steel_runs")
    y = d["angle_of_repose_deg"].to_numpy()
    eff = {f: y[d[f] == 1].mean() - y[d[f] == -1].mean() for f in ["x1", "x2", "x3", "x4",
                                                                    "x5", "x6"]}
    ss = {f: 12 * e**2 / 4 for f, e in eff.items()}
    sse = np.sum((y - y.mean()) ** 2) - sum(ss.values())
    F_x1 = ss["x1"] / (sse / 5)
    p_x1 = stats.f.sf(F_x1, 1, 5)
    assert 0.05 < p_x1 < 0.051  # x1 just misses 5 %: the study called it significant
    assert sorted(result.summary["pb_steel_significant"]) == ["x2", "x3"]
    assert result.summary["pb_rubber_significant"] == ["x6"]


def test_table11_target_inferred(result):
    d = load_table("sa_steel")
    a = d["angle_of_repose_deg"].to_numpy()
    r = d["relative_error_percent_as_published"].to_numpy() / 100
    T_hand = np.mean(a / (1 + r))
    assert abs(result.summary["steel_path_inferred_target_deg"] - T_hand) < 0.002
    assert abs(T_hand - 27.37) < 0.005


def test_table12_sds_by_hand(result):
    d = load_table("sa_rubber")
    reps = d[["aor_rep1_deg", "aor_rep2_deg", "aor_rep3_deg"]].to_numpy()
    sd = np.sqrt(((reps - reps.mean(1, keepdims=True)) ** 2).sum(1) / 2)
    bad = np.flatnonzero(np.abs(sd - d["sd_as_published"]) > 0.005) + 1
    assert list(bad) == [3, 6, 7]
    assert result.summary["rubber_path_selected_run"] == 2


def test_bbd_fit_by_hand(result):
    d = load_table("bbd_runs")
    A, B, C = (d[c].to_numpy(float) for c in ("A_x1", "B_x2", "C_x3"))
    y = d["angle_of_repose_deg"].to_numpy()
    M = np.column_stack([np.ones(15), A, B, C, A * B, A * C, B * C, A**2, B**2, C**2])
    b, *_ = np.linalg.lstsq(M, y, rcond=None)
    e = y - M @ b
    r2 = 1 - e @ e / np.sum((y - y.mean()) ** 2)
    assert math.isclose(result.summary["bbd_full"]["r2"], r2, rel_tol=1e-10)
    assert math.isclose(b[5], -1.7225, abs_tol=1e-9)  # A:C, the strongest term


def test_inverse_solutions_on_target_inside_box(result):
    inv = result.summary["inverse_full"]
    assert not inv["extrapolated"]
    assert abs(inv["nearest_response"] - 28.30) < 1e-6
    assert all(-1 - 1e-9 <= v <= 1 + 1e-9 for v in inv["nearest"])
    assert inv["n_random"] == 1000


def test_validation_by_hand(result):
    x = np.array(load_grain()["validation"]["simulated_deg"])
    t = (x.mean() - 28.30) / (x.std(ddof=1) / math.sqrt(3))
    v = result.summary["validation"]
    assert math.isclose(v["one_sample"]["t"], t, rel_tol=1e-10)
    assert math.isclose(v["one_sample"]["p"], 2 * stats.t.sf(abs(t), 2), rel_tol=1e-8)
    assert v["one_sample"]["p"] < 0.05 and not v["tost"]["equivalent"]


def test_disagreement_list_is_stable(result):
    got = sorted(c.quantity for c in result.disagreements)
    expected = sorted([
        "wheat particle density for DEM [kg/m3]",
        "restitution formula as printed: e = sqrt(h_drop / h_rebound)",
        "steel: significant factors (alpha = 0.05)",
        "target of the published relative errors [deg]",
        "path steps proportional to b_i h_i (steepest ascent)",
        "run 3 SD [deg]", "run 6 SD [deg]", "run 7 SD [deg]",
        "validation: the calibrated set reproduces the measured 28.30 deg "
        "(no significant difference by t-test)",
    ])
    assert got == expected
    for q in ("wheat-wheat static friction", "wheat-steel static friction",
              "wheat-rubber static friction"):
        assert _check(result, q).agree is True


def test_cli_reproduce_writes_reports(tmp_path, capsys):
    from demcal.cli.main import main

    rc = main(["study", "reproduce", "--out", str(tmp_path), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert len(out["disagreements"]) == 9
    html = (tmp_path / "report.html").read_text()
    md = (tmp_path / "report.md").read_text()
    assert "data:image/png;base64," in html and "DISAGREES" in md
    assert (tmp_path / "figures").is_dir()
