"""What a finished PB-route campaign's result must show, given the study that ran it.

Shared by the stand-in campaign (``test_campaign_workflow.py``, fast) and the real quick
preset (``tests/validation/test_campaign_quick.py``, slow): each check is recomputed
from the raw responses the result holds, not read back from the result's own verdicts.
"""

from __future__ import annotations

import math

import numpy as np

STAGE_ORDER = ("screening", "steepest ascent", "box-behnken", "inverse solve", "validation")


def check_result_against_study(res: dict, study) -> None:
    """Assert that ``res`` (the dict of ``Campaign.run()`` / ``result.json``) is what
    ``study`` (the Study as the preset ran it) implies."""
    from demcal.analysis import screening_anova

    # the stages ran in the route's order, each decision explained
    stages = [d["stage"] for d in res["decisions"]]
    first = [next(i for i, s in enumerate(stages) if s.startswith(name))
             for name in STAGE_ORDER]
    assert first == sorted(first), stages
    assert all(d["what"] and d["why"] for d in res["decisions"])

    # screening: 12 design points x the study's replicates per group; the significant
    # factors are those demcal's ANOVA of the stored responses finds at the study's alpha
    for group, sc in res["screening"].items():
        X = np.array(sc["coded"], float)
        assert X.shape == (12, len(sc["factors"])), group
        assert all(len(r) == study.replicates for r in sc["replicates"]), group
        rows = np.repeat(X, [len(r) for r in sc["replicates"]], axis=0)
        y = np.concatenate([np.asarray(r, float) for r in sc["replicates"]])
        assert np.allclose(sc["response"], [np.mean(r) for r in sc["replicates"]])
        found = screening_anova(rows, y, sc["factors"]).significant(study.alpha)
        if sc["selection"] == "significant":
            assert sorted(sc["significant"]) == sorted(found), (group, found)
        else:  # none significant: the campaign fell back to the largest effect
            assert not found and len(sc["significant"]) >= 1

    # the final table: every coefficient finite; a factor no stage moved stays at its
    # bench value; the bench values are the study file's
    bench = {(pair, prop): b.value(prop) for pair, b in study.bench.items()
             for prop in ("static_friction", "restitution", "rolling_friction")}
    for row in res["calibrated"]:
        for prop in ("static_friction", "restitution", "rolling_friction"):
            v = row[prop]
            assert math.isfinite(v), (row["pair"], prop)
            assert row[f"{prop}_bench"] == bench[(row["pair"], prop)]
            if "not significant" in row[f"{prop}_source"]:
                assert math.isclose(v, row[f"{prop}_bench"], rel_tol=1e-9), (row["pair"], prop)

    # validation: the study's replicates, the t-test and TOST recomputed from the sample
    from scipy import stats

    for plate, v in res["validation"].items():
        s = np.asarray(v["sample"], float)
        assert len(s) == study.stages.validation.replicates, plate
        t = stats.ttest_1samp(s, v["ref_mean"])
        assert math.isclose(v["one_sample"]["p"], t.pvalue, rel_tol=1e-9)
        m = study.stages.validation.equivalence_margin
        lo = stats.ttest_1samp(s, v["ref_mean"] - m, alternative="greater").pvalue
        hi = stats.ttest_1samp(s, v["ref_mean"] + m, alternative="less").pvalue
        assert math.isclose(v["tost"]["p"], max(lo, hi), rel_tol=1e-9)
        assert v["tost"]["equivalent"] == (max(lo, hi) < study.alpha)

    # every run accounted for, none failed
    runs = res["runs"]
    assert runs["computed"] + runs["reused"] == runs["total"]
    assert runs["failed"] == 0
