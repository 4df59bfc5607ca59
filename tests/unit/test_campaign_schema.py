"""Study file: typed objects, TOML round trip, and every bad field named before any run."""

from __future__ import annotations

import copy
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from demcal.campaign.presets import apply_preset, resolve_preset
from demcal.campaign.schema import Study, dump_study, load_study
from demcal.errors import InputError

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def base() -> dict:
    return load_study().to_dict()


def test_shipped_study_round_trips_through_toml():
    s = load_study()
    again = Study.from_dict(tomllib.loads(dump_study(s)))
    assert again == s
    assert again.to_dict() == s.to_dict()
    assert len(s.factors) == 9 and [g.group for g in s.stages.screening] == ["steel", "rubber"]
    assert s.target.mean == 28.30 and s.target.sd == 0.25 and s.target.n == 10


def test_example_copy_is_the_shipped_study():
    assert load_study(ROOT / "examples" / "wheat_study.toml") == load_study()


def test_presets_quick_and_faithful():
    s = load_study()
    q, p = apply_preset(s, "quick")
    assert p.name == "quick" and "QUICK PRESET" in p.label
    assert q.replicates == 1 and q.virtual_test.shear_modulus < 1e7
    assert q.stages.validation.replicates >= 2
    assert all(x.steps_back + x.steps_forward <= 3 for x in q.stages.steepest_ascent)
    assert q.stages.box_behnken.center_points == 2
    assert q.virtual_test.options["settle"] == "energy"
    f, _ = apply_preset(s, "faithful")
    assert f.replicates == 3 and f.virtual_test.n_grains == 600
    with pytest.raises(InputError) as e:
        resolve_preset(s, "turbo")
    assert e.value.field == "--preset"


def _bad(base, mutate):
    d = copy.deepcopy(base)
    mutate(d)
    with pytest.raises(InputError) as e:
        Study.from_dict(d)
    return e.value


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d["factors"][2].update(pair="wheat-glass"), "factors[2].pair"),
        (lambda d: d["factors"][2].update(property="stickiness"), "factors[2].property"),
        (lambda d: d["factors"][2].update(low=0.2, high=0.1), "factors[2].low"),
        (lambda d: d["factors"][2].update(low=0.2, high=0.2), "factors[2].low"),
        (lambda d: d["factors"][0].update(high=1.2), "factors[0].high"),
        (lambda d: d["factors"][0].update(low=0.0), "factors[0].low"),
        (lambda d: d["factors"][1].update(low=-0.1), "factors[1].low"),
        (lambda d: d["factors"][1].pop("high"), "factors[1].high"),
        (lambda d: d["factors"][1].update(id="x1"), "factors[1].id"),
        (lambda d: d["bench"]["wheat-steel"].update(restitution=1.5),
         "bench.wheat-steel.restitution"),
        (lambda d: d["bench"]["wheat-steel"].update(restitution=0.0),
         "bench.wheat-steel.restitution"),
        (lambda d: d["bench"].update({"glass-steel": d["bench"]["wheat-steel"]}),
         "bench.glass-steel"),
        (lambda d: d.pop("target"), "target"),
        (lambda d: d["target"].pop("mean"), "target.mean"),
        (lambda d: d["target"].update(sd=0), "target.sd"),
        (lambda d: d["target"].update(n=1), "target.n"),
        (lambda d: d["design"].update(alpha=1.5), "design.alpha"),
        (lambda d: d["design"].update(replicates=0), "design.replicates"),
        (lambda d: d["stages"]["screening"][1].update(plate="glass"),
         "stages.screening[1].plate"),
        (lambda d: d["stages"]["screening"][0]["factors"].append("x42"),
         "stages.screening[0].factors[6]"),
        (lambda d: d["stages"]["screening"][0].update(runs=11), "stages.screening[0].runs"),
        (lambda d: d["stages"]["steepest_ascent"][0].update(group="sand"),
         "stages.steepest_ascent[0].group"),
        (lambda d: d["stages"]["steepest_ascent"][0].update(step=-1),
         "stages.steepest_ascent[0].step"),
        (lambda d: d["stages"]["box_behnken"].update(model="cubic"),
         "stages.box_behnken.model"),
        (lambda d: d["stages"]["validation"].update(replicates=1),
         "stages.validation.replicates"),
        (lambda d: d["stages"]["inverse_solve"].update(choice="best"),
         "stages.inverse_solve.choice"),
        (lambda d: d["materials"]["steel"].update(poisson_ratio=0.7),
         "materials.steel.poisson_ratio"),
        (lambda d: d["grain"]["length_mm"].update(mean=-1), "grain.length_mm.mean"),
        (lambda d: d["virtual_test"].update(n_grains=0), "virtual_test.n_grains"),
        (lambda d: d["study"].update(preset="turbo"), "study.preset"),
        (lambda d: d.update(colour="blue"), "colour"),
        (lambda d: d["factors"][3].update(lo=0.1), "factors[3].lo"),
    ],
)
def test_bad_field_is_named(base, mutate, field):
    err = _bad(base, mutate)
    assert err.field == field, str(err)
    assert field in str(err)


def test_bad_study_fails_before_any_simulation(tmp_path):
    text = (ROOT / "examples" / "wheat_study.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("low = 0.394", "low = 0.694", 1))
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "demcal", "calibrate", str(bad), "--out", str(out)],
        capture_output=True, text=True,
    )
    assert r.returncode == 2
    assert "factors[1].low" in r.stderr
    assert not (out / "campaign.sqlite").exists()


def test_not_toml_and_missing_file(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text("[study\nname=")
    with pytest.raises(InputError, match="not valid TOML"):
        load_study(p)
    with pytest.raises(InputError, match="no such study file"):
        load_study(tmp_path / "nope.toml")


def test_engine_version_follows_the_engine_source():
    from demcal.campaign.tasks import get_test, source_digest

    v = get_test("repose").engine_version()
    assert v.startswith("demcal ") and source_digest() in v
    assert source_digest(("campaign",)) != source_digest()


def test_plan_counts_runs_without_running_any(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "demcal", "calibrate", "--plan", "--preset", "quick",
         "--per-run", "60", "--workers", "2", "--json"],
        capture_output=True, text=True, check=True, cwd=tmp_path,
    )
    import json

    pl = json.loads(r.stdout)
    assert pl["preset"] == "quick" and pl["total"] == sum(s["runs"] for s in pl["stages"])
    assert pl["projected_s"] == pl["total"] * 60 / 2 < 1800
    assert not (tmp_path / "demcal-out").exists()
