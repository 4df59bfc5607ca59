"""Response surfaces against hand computations with numpy (not statsmodels)."""

import numpy as np
import pytest
from scipy import stats

from demcal.analysis import ResponseSurface
from demcal.doe import box_behnken
from demcal.errors import InputError


def _quad_matrix(D):
    k = D.shape[1]
    cols = [np.ones(len(D))] + [D[:, i] for i in range(k)]
    cols += [D[:, i] * D[:, j] for i in range(k) for j in range(i + 1, k)]
    cols += [D[:, i] ** 2 for i in range(k)]
    return np.column_stack(cols)


TRUE = np.array([32.0, 0.5, -0.4, 0.2, 1.0, -1.7, -0.3, -1.0, -0.5, -1.1])


def test_bbd_exact_recovery_of_known_coefficients():
    D = box_behnken(3, center_points=3)
    y = _quad_matrix(D) @ TRUE
    # exact data: residuals vanish; add replicate noise only at the centre so MS_E > 0
    y[-3:] += [0.3, -0.2, -0.1]
    rs = ResponseSurface("quadratic").fit(D, y, ["A", "B", "C"])
    got = dict(zip(rs.terms_["term"], rs.terms_["coef"], strict=True))
    # centre noise has mean zero: all coefficients but intercept and squares are untouched
    for name, v in zip(["A", "B", "C", "A:B", "A:C", "B:C"], TRUE[1:7], strict=True):
        assert np.isclose(got[name], v, atol=1e-12)
    assert list(rs.terms_["term"]) == ["Intercept", "A", "B", "C", "A:B", "A:C", "B:C",
                                       "A^2", "B^2", "C^2"]
    y2 = _quad_matrix(D) @ TRUE
    rs2 = ResponseSurface("quadratic").fit(D, y2 + 1e-9 * np.arange(len(y2)) ** 0, list("ABC"))
    np.testing.assert_allclose(rs2.coef_, TRUE + np.r_[1e-9, np.zeros(9)], atol=1e-9)


def _noisy():
    D = box_behnken(3, center_points=3)
    rng = np.random.default_rng(7)
    y = _quad_matrix(D) @ TRUE + rng.normal(0, 0.5, len(D))
    return D, y


def test_statistics_against_hand_least_squares():
    D, y = _noisy()
    rs = ResponseSurface("quadratic").fit(D, y, list("ABC"))
    M = _quad_matrix(D)
    n, p = M.shape
    b, *_ = np.linalg.lstsq(M, y, rcond=None)
    e = y - M @ b
    sse = e @ e
    mse = sse / (n - p)
    cov = mse * np.linalg.inv(M.T @ M)
    se = np.sqrt(np.diag(cov))
    t = b / se
    pv = 2 * stats.t.sf(np.abs(t), n - p)
    np.testing.assert_allclose(rs.coef_, b, rtol=1e-10)
    np.testing.assert_allclose(rs.terms_["std_err"], se, rtol=1e-10)
    np.testing.assert_allclose(rs.terms_["t"], t, rtol=1e-10)
    np.testing.assert_allclose(rs.terms_["p"], pv, rtol=1e-8)
    # Type III SS of a one-df term = extra SS of adding it last (refit without it)
    for j in (1, 4, 7):
        Mj = np.delete(M, j, axis=1)
        bj, *_ = np.linalg.lstsq(Mj, y, rcond=None)
        ej = y - Mj @ bj
        extra = ej @ ej - sse
        assert np.isclose(rs.terms_["sum_sq"].iloc[j], extra, rtol=1e-9)
        assert np.isclose(rs.terms_["F"].iloc[j], extra / mse, rtol=1e-9)
    sst = np.sum((y - y.mean()) ** 2)
    assert np.isclose(rs.r2_, 1 - sse / sst)
    assert np.isclose(rs.adj_r2_, 1 - (sse / (n - p)) / (sst / (n - 1)))
    Fm = ((sst - sse) / (p - 1)) / mse
    assert np.isclose(rs.F_, Fm) and np.isclose(rs.p_, stats.f.sf(Fm, p - 1, n - p))
    assert rs.df_resid_ == n - p and np.isclose(rs.ms_resid_, mse)
    # PRESS by literally leaving each run out
    press = 0.0
    for i in range(n):
        keep = np.arange(n) != i
        bi, *_ = np.linalg.lstsq(M[keep], y[keep], rcond=None)
        press += (y[i] - M[i] @ bi) ** 2
    assert np.isclose(rs.pred_r2_, 1 - press / sst)
    yhat = M @ b
    assert np.isclose(rs.adeq_precision_, (yhat.max() - yhat.min()) / np.sqrt(p * mse / n))
    assert np.isclose(rs.cv_percent_, 100 * np.sqrt(mse) / y.mean())
    # lack of fit: only the 3 centre runs are replicates
    ss_pe = np.sum((y[-3:] - y[-3:].mean()) ** 2)
    lof = rs.lack_of_fit_
    assert lof["df_pe"] == 2 and lof["df_lof"] == n - p - 2
    assert np.isclose(lof["ss_pe"], ss_pe)
    Fl = ((sse - ss_pe) / (n - p - 2)) / (ss_pe / 2)
    assert np.isclose(lof["F"], Fl) and np.isclose(lof["p"], stats.f.sf(Fl, n - p - 2, 2))


def test_predict_and_linear_model():
    D, y = _noisy()
    rs = ResponseSurface("linear").fit(D, y, list("ABC"))
    assert list(rs.terms_["term"]) == ["Intercept", "A", "B", "C"]
    M = np.column_stack([np.ones(len(D)), D])
    b, *_ = np.linalg.lstsq(M, y, rcond=None)
    np.testing.assert_allclose(rs.predict(D), M @ b)
    assert rs.lack_of_fit_ is not None


def test_reduce_keeps_hierarchy():
    D, y = _noisy()
    red = ResponseSurface("quadratic").fit(D, y, list("ABC")).reduce(0.05)
    terms = set(red.terms_["term"][1:])
    for t in terms:
        parents = t[:-2].split(":") if t.endswith("^2") else t.split(":")
        assert set(parents) <= terms | {t}
    # dropped terms were non-significant; every kept non-parent term is significant
    for _, row in red.terms_.iloc[1:].iterrows():
        needed = any(row["term"] in (o[:-2] if o.endswith("^2") else o).split(":")
                     for o in terms if o != row["term"])
        assert row["p"] <= 0.05 or needed


def test_bad_designs_raise():
    D, y = _noisy()
    with pytest.raises(InputError, match="more runs than terms"):
        ResponseSurface("quadratic").fit(D[:8], y[:8], list("ABC"))
    D1 = D.copy()
    D1[:, 2] = 0.5
    with pytest.raises(InputError, match="C: factor has a single level"):
        ResponseSurface("linear").fit(D1, y, list("ABC"))
    with pytest.raises(InputError, match="3 levels"):
        ResponseSurface("quadratic").fit(np.sign(D + 0.1), y, list("ABC"))
    with pytest.raises(InputError, match="model"):
        ResponseSurface("cubic").fit(D, y, list("ABC"))


def test_natural_coefficients_reproduce_predictions():
    D, y = _noisy()
    rs = ResponseSurface("quadratic").fit(D, y, list("ABC"))
    low, high = np.array([0.47, 0.492, 0.111]), np.array([0.474, 0.496, 0.115])
    nat = rs.natural_coefficients(low, high)
    rng = np.random.default_rng(3)
    Xn = low + (high - low) * rng.random((20, 3))
    Xc = (Xn - (low + high) / 2) / ((high - low) / 2)
    A, B, C = Xn.T
    by_hand = (nat["Intercept"] + nat["A"] * A + nat["B"] * B + nat["C"] * C
               + nat["A:B"] * A * B + nat["A:C"] * A * C + nat["B:C"] * B * C
               + nat["A^2"] * A**2 + nat["B^2"] * B**2 + nat["C^2"] * C**2)
    np.testing.assert_allclose(by_hand, rs.predict(Xc), rtol=1e-9)


def test_anova_table_sums():
    D, y = _noisy()
    rs = ResponseSurface("quadratic").fit(D, y, list("ABC"))
    t = rs.anova_table().set_index("source")
    sst = np.sum((y - y.mean()) ** 2)
    assert np.isclose(t.loc["Cor Total", "sum_sq"], sst)
    assert np.isclose(t.loc["Model", "sum_sq"] + t.loc["Residual", "sum_sq"], sst)
    assert np.isclose(t.loc["Lack of Fit", "sum_sq"] + t.loc["Pure Error", "sum_sq"],
                      t.loc["Residual", "sum_sq"])
    assert t.loc["Model", "df"] == 9 and t.loc["Cor Total", "df"] == 14


def test_constant_response_is_refused():
    D, _ = _noisy()
    with pytest.raises(InputError, match="all responses are equal"):
        ResponseSurface("linear").fit(D, np.ones(len(D)), list("ABC"))
