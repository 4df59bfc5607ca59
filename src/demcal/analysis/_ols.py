"""Ordinary least squares with a Type III ANOVA, on statsmodels.

Each term is one column of the model matrix (one degree of freedom), so Type III
sum of squares of a term equals ``t^2 * MS_resid`` (the extra sum of squares of
adding it last). statsmodels ``anova_lm(typ=3)`` computes it; we only rename rows.
"""

from __future__ import annotations

import numpy as np

from demcal.errors import InputError


def ols_fit(M, y, term_names):
    """Fit ``y = M b`` (M's first column the intercept) and return a dict of figures.

    Returns keys: ``params, bse, tvalues, pvalues`` (arrays over the p columns),
    ``anova`` (DataFrame index Intercept/terms/Residual, columns sum_sq, df, F, PR(>F)),
    ``fitted``, ``resid``, ``df_resid``, ``ms_resid``, ``hat`` (leverages h_ii).
    """
    import pandas as pd
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    n, p = M.shape
    if n <= p:
        raise InputError(
            "design",
            f"{n} runs for a model with {p} coefficients (intercept included): "
            "need more runs than terms",
        )
    rank = np.linalg.matrix_rank(M)
    if rank < p:
        raise InputError(
            "design", f"model terms are aliased (rank {rank} < {p} coefficients); drop terms"
        )
    safe = [f"t{j}" for j in range(1, p)]
    data = pd.DataFrame(M[:, 1:], columns=safe)
    data["y"] = y
    formula = "y ~ " + (" + ".join(safe) if safe else "1")
    res = smf.ols(formula, data=data).fit()
    aov = anova_lm(res, typ=3)
    aov.index = ["Intercept", *term_names[1:], "Residual"]
    # leverages h_ii = diag(M (M'M)^-1 M') by hand (needed for PRESS)
    q, _ = np.linalg.qr(M)
    hat = np.sum(q * q, axis=1)
    return {
        "params": np.asarray(res.params),
        "bse": np.asarray(res.bse),
        "tvalues": np.asarray(res.tvalues),
        "pvalues": np.asarray(res.pvalues),
        "anova": aov,
        "fitted": np.asarray(res.fittedvalues),
        "resid": np.asarray(res.resid),
        "df_resid": float(res.df_resid),
        "ms_resid": float(res.mse_resid),
        "ss_model": float(res.ess),
        "df_model": float(res.df_model),
        "F": float(res.fvalue) if p > 1 else float("nan"),
        "p": float(res.f_pvalue) if p > 1 else float("nan"),
        "r2": float(res.rsquared),
        "adj_r2": float(res.rsquared_adj),
        "hat": hat,
    }
