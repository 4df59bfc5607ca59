"""Replicates per design point from the response's seed SD (demcal.doe.replicates) and the
study file's ``replicates = "auto"``."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from demcal.campaign.schema import Study, load_study
from demcal.doe import plackett_burman, replicates_for_effect
from demcal.errors import InputError


def test_the_rule_on_known_cases():
    # SD 1 deg, 12-run design: 1.5 deg effects need 2 replicates, 1 deg ones 3; a quiet
    # response (SD 0.3, the study's replicate SD) needs one
    assert replicates_for_effect(1.0, 1.5, 12) == 2
    assert replicates_for_effect(1.0, 1.0, 12) == 3
    assert replicates_for_effect(0.3, 1.0, 12) == 1
    assert replicates_for_effect(2.3, 1.5, 12) == 7
    with pytest.raises(InputError, match="seed_sd"):
        replicates_for_effect(0.0, 1.0, 12)


def test_the_rule_gives_the_power_it_promises():
    """Monte Carlo: a 12-run PB (6 factors, 5 spare columns), one real effect of 1.5 SD,
    r = the rule's replicates: the main-effects F test (closed form of an orthogonal
    design, as demcal.analysis.screening_anova computes) finds it at p < 0.05 in at least
    78 % of 2000 trials; with one replicate fewer, less often."""
    from scipy import stats

    rng = np.random.default_rng(0)
    X = plackett_burman(12)[:, :6]
    r = replicates_for_effect(1.0, 1.5, 12)

    def hit_rate(reps, trials=2000):
        Xr = np.repeat(X, reps, axis=0)
        n = len(Xr)
        y = 0.75 * Xr[:, 0][None, :] + rng.standard_normal((trials, n))
        b = y @ Xr / n  # coefficients (orthogonal +-1 columns)
        ss_model = n * (b**2).sum(1)
        ss_res = ((y - y.mean(1, keepdims=True)) ** 2).sum(1) - ss_model
        df = n - 1 - X.shape[1]
        p = stats.f.sf(n * b[:, 0] ** 2 / (ss_res / df), 1, df)
        return float((p < 0.05).mean())

    assert hit_rate(r) >= 0.78
    assert hit_rate(r - 1) < hit_rate(r) - 0.1


def test_auto_replicates_in_a_study_file():
    d = load_study().to_dict()
    d["design"] = {"replicates": "auto", "seed_sd": 1.0, "detect_effect": 1.0, "alpha": 0.05}
    s = Study.from_dict(copy.deepcopy(d))
    assert s.replicates == 3
    again = Study.from_dict(s.to_dict())
    assert again == s and again.to_dict()["design"]["replicates"] == "auto"
    bad = copy.deepcopy(d)
    del bad["design"]["seed_sd"]
    with pytest.raises(InputError, match="design.seed_sd: missing"):
        Study.from_dict(bad)
    fixed = copy.deepcopy(d)
    fixed["design"]["replicates"] = 2
    with pytest.raises(InputError, match=r'design.seed_sd: only with replicates = "auto"'):
        Study.from_dict(fixed)
