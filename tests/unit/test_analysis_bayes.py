"""Surrogates, acquisition and posterior of the Bayesian route (demcal.analysis.bayes)."""

from __future__ import annotations

import numpy as np
import pytest

from demcal.analysis.bayes import (
    BayesianCalibrator,
    TargetSurrogate,
    expected_feasibility,
    probability_within,
    space_filling,
)
from demcal.errors import InputError


def test_space_filling_designs_fill_the_box_and_repeat():
    for design in ("lhs", "sobol"):
        x = space_filling(12, 3, design, random_state=4)
        assert x.shape == (12, 3) and np.all(np.abs(x) <= 1)
        assert np.array_equal(x, space_filling(12, 3, design, random_state=4))
        assert not np.array_equal(x, space_filling(12, 3, design, random_state=5))
    lhs = space_filling(10, 2, "lhs", random_state=0)
    for j in range(2):  # a Latin hypercube: one point in each of the 10 strata per factor
        assert sorted(np.floor((lhs[:, j] + 1) / 2 * 10).astype(int)) == list(range(10))
    with pytest.raises(InputError, match="design"):
        space_filling(4, 2, "grid")


def test_expected_feasibility_and_probability_match_monte_carlo():
    rng = np.random.default_rng(0)
    for mean, sd, level in ((27.0, 0.8, 28.3), (28.3, 0.2, 28.3), (20.0, 1.0, 28.3)):
        f = rng.normal(mean, sd, 400000)
        eff = np.mean(np.maximum(0.0, 2 * sd - np.abs(level - f)))
        assert expected_feasibility(mean, sd, level) == pytest.approx(eff, abs=3e-3)
        p = np.mean(np.abs(f - level) < 1.0)
        assert probability_within(mean, sd, level, 1.0) == pytest.approx(p, abs=3e-3)
    # aimed at the level, not at a maximum: it peaks where the mean is at the level
    m = np.linspace(25, 32, 141)
    assert m[np.argmax(expected_feasibility(m, 0.5, 28.3))] == pytest.approx(28.3, abs=0.05)


def test_surrogate_learns_the_noise_from_replicates_and_predicts_the_latent_mean():
    rng = np.random.default_rng(1)
    X = np.repeat(space_filling(10, 2, random_state=1), 3, axis=0)
    f = lambda x: 25 + 3 * x[:, 0] - 1.5 * x[:, 1] + x[:, 0] * x[:, 1]
    y = f(X) + 0.4 * rng.standard_normal(len(X))
    s = TargetSurrogate(random_state=0).fit(X, y)
    assert 0.25 < s.noise_sd_ < 0.6
    grid = space_filling(200, 2, "sobol", random_state=3)
    mu, sd = s.predict(grid, return_std=True)
    assert np.sqrt(np.mean((mu - f(grid)) ** 2)) < 0.3
    # the latent SD, noise excluded: at a point run 3 times it is below the noise SD
    assert np.all(s.predict(X[:3], return_std=True)[1] < s.noise_sd_)
    assert np.median(sd) < 0.45
    # the kriging believer: a fantasised observation shrinks the SD there, not the mean
    x0 = np.array([[0.9, -0.9]])
    s2 = s.fantasize(x0)
    assert s2.predict(x0, return_std=True)[1][0] < s.predict(x0, return_std=True)[1][0]
    assert s2.predict(x0)[0] == pytest.approx(s.predict(x0)[0], abs=1e-6)
    with pytest.raises(InputError):
        TargetSurrogate().fit(X[:2], y[:2])


def test_calibrator_proposes_near_the_level_and_its_posterior_sits_on_the_ridge():
    f = lambda x: 25 + 4 * x[:, 0] + 2 * x[:, 1]   # ridge: 4 x0 + 2 x1 = 3
    X = space_filling(8, 2, random_state=2)
    rng = np.random.default_rng(2)
    Y = (f(X) + 0.2 * rng.standard_normal(len(X)))[:, None]
    cal = BayesianCalibrator([28.0], [1.0], [0.05], random_state=0).fit(X, Y)
    assert cal.surrogates_[0].n_samples_ == 8 and cal.X_.shape == (8, 2)
    batch = cal.propose(3)
    assert batch.shape == (3, 2) and np.all(np.abs(batch) <= 1)
    assert np.all(np.abs(f(batch) - 28.0) < 2.0)       # aimed at the level
    assert np.min(np.linalg.norm(batch[0] - batch[1:], axis=1)) > 0.05  # and spread
    ch = cal.choose()
    assert abs(f(ch.x[None, :])[0] - 28.0) < 0.5 and ch.probability > 0.5
    post = cal.posterior(500)
    assert post.samples.shape == (500, 2) and post.ess > 50
    assert np.mean(np.abs(f(post.samples) - 28.0) < 1.0) > 0.8
    lo, hi = cal.reachable()[0]
    assert lo < 20 and hi > 30


def test_a_bench_prior_narrows_the_posterior_along_the_ridge():
    f = lambda x: 25 + 4 * x[:, 0] - 4 * x[:, 1]   # ridge x0 = x1 + 0.5 (a diagonal)
    X = space_filling(10, 2, random_state=3)
    Y = f(X)[:, None] + 0.1 * np.random.default_rng(3).standard_normal((10, 1))
    flat = BayesianCalibrator([27.0], [1.0], [0.05], random_state=0).fit(X, Y)
    bench = BayesianCalibrator([27.0], [1.0], [0.05], prior=[(0.5, 0.1), None],
                               random_state=0).fit(X, Y)
    pf, pb = flat.posterior(800).samples, bench.posterior(800).samples
    assert pb[:, 0].std() < 0.5 * pf[:, 0].std()
    assert abs(pb[:, 0].mean() - 0.5) < 0.1 and abs(pb[:, 1].mean()) < 0.15


def test_bad_inputs_are_named():
    X = space_filling(6, 2, random_state=0)
    Y = np.ones((6, 1)) + X[:, :1]
    with pytest.raises(InputError, match="levels"):
        BayesianCalibrator([1.0, 2.0], [1.0, 1.0]).fit(X, Y)
    with pytest.raises(InputError, match="tolerances"):
        BayesianCalibrator([1.0], [0.0]).fit(X, Y)
    with pytest.raises(InputError, match=r"prior\[0\]"):
        BayesianCalibrator([1.0], [1.0], prior=[(0.0, -1.0), None]).fit(X, Y)
    with pytest.raises(InputError, match="coded"):
        BayesianCalibrator([1.0], [1.0]).fit(X * 3, Y)


def test_a_noise_floor_keeps_one_run_from_being_taken_as_exact():
    """Without replicates the likelihood may explain every run exactly; the floor (the
    simulation's measured seed SD) bounds the learned noise from below."""
    from demcal.analysis.bayes import TargetSurrogate

    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (10, 2))
    y = 25 + 3 * X[:, 0] - 2 * X[:, 1] ** 2 + rng.normal(0, 0.01, 10)
    free = TargetSurrogate(random_state=0).fit(X, y)
    floored = TargetSurrogate(random_state=0, noise_sd_min=1.0).fit(X, y)
    assert free.noise_sd_ < 0.5
    assert floored.noise_sd_ >= 1.0 - 1e-9
    # at a training point the floored surrogate is unsure of the latent mean
    _, s_free = free.predict(X[:1], return_std=True)
    _, s_floor = floored.predict(X[:1], return_std=True)
    assert s_floor[0] > s_free[0]
