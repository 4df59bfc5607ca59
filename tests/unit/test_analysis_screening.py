"""Screening ANOVA against closed forms: effect = mean(+) - mean(-), SS = N effect^2 / 4."""

import numpy as np
import pytest
from scipy import stats

from demcal.analysis import screening_anova
from demcal.doe import plackett_burman
from demcal.errors import InputError


def _data():
    rng = np.random.default_rng(1)
    X = plackett_burman(12)[:, :6]
    y = 30 + X @ np.array([1.2, 2.5, 1.7, -0.3, -0.4, 0.5]) + rng.normal(0, 0.8, 12)
    return X, y


def test_effects_ss_f_p_match_hand_formulas():
    X, y = _data()
    res = screening_anova(X, y, list("ABCDEF"))
    N = len(y)
    effect = np.array([y[X[:, j] == 1].mean() - y[X[:, j] == -1].mean() for j in range(6)])
    ss = N * effect**2 / 4
    ss_total = np.sum((y - y.mean()) ** 2)
    ss_err = ss_total - ss.sum()
    df_err = N - 1 - 6
    F = ss / (ss_err / df_err)
    p = 1 - stats.f.cdf(F, 1, df_err)
    t = res.table
    np.testing.assert_allclose(t["effect"], effect, rtol=1e-10)
    np.testing.assert_allclose(t["coef"], effect / 2, rtol=1e-10)
    np.testing.assert_allclose(t["sum_sq"], ss, rtol=1e-10)
    np.testing.assert_allclose(t["F"], F, rtol=1e-8)
    np.testing.assert_allclose(t["p"], p, rtol=1e-6)
    assert res.resid["df"] == df_err
    assert np.isclose(res.resid["sum_sq"], ss_err)
    assert res.orthogonal
    assert np.isclose(res.intercept, y.mean())


def test_natural_units_give_same_anova():
    X, y = _data()
    nat = 0.4 + 0.1 * X
    a = screening_anova(X, y).table
    b = screening_anova(nat, y).table
    np.testing.assert_allclose(a.to_numpy(), b.to_numpy())


def test_significant_list_sorted_by_p():
    X, y = _data()
    res = screening_anova(X, y, list("ABCDEF"))
    sig = res.significant(0.05)
    ps = res.table.loc[sig, "p"].to_numpy()
    assert all(ps < 0.05) and list(ps) == sorted(ps)


def test_bad_inputs():
    X, y = _data()
    with pytest.raises(InputError, match="2 levels"):
        screening_anova(np.column_stack([X[:, :2], np.arange(12)]), y)
    Xc = X.copy()
    Xc[:, 1] = 1
    with pytest.raises(InputError, match="single level"):
        screening_anova(Xc, y, list("ABCDEF"))
    with pytest.raises(InputError, match="runs"):
        screening_anova(plackett_burman(8)[:4, :4], y[:4])
