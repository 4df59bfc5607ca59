"""Main-effects ANOVA of two-level screening designs (Plackett-Burman, fractional factorials).

For a factor coded -1/+1 in an orthogonal N-run design (Montgomery 2013, sections 6.2,
8.7):

- effect = mean(y at +1) - mean(y at -1);
- coefficient = effect / 2 (the slope per coded unit);
- sum of squares SS = N effect^2 / 4, one degree of freedom;
- the error is what the main effects leave (the spare, "dummy", columns of the design):
  SS_E = SS_total - sum SS_factors, df_E = N - 1 - k; F = SS / MS_E, p = P(F_{1,df_E} > F).

The fit itself is statsmodels OLS with a Type III ANOVA, which equals the closed form
above when the design is orthogonal and stays correct when it is not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from demcal.analysis._checks import check_xy
from demcal.errors import InputError


@dataclass
class ScreeningResult:
    """Main-effects ANOVA.

    ``table``: DataFrame indexed by factor name with columns effect, coef, sum_sq, df,
    F, p. ``resid``: dict sum_sq, df, ms of the error. Fit figures r2, adj_r2, intercept.
    """

    table: object
    resid: dict
    r2: float
    adj_r2: float
    intercept: float
    model_F: float
    model_p: float
    orthogonal: bool
    extra: dict = field(default_factory=dict)

    def significant(self, alpha=0.05) -> list[str]:
        """Factors with p < ``alpha``, strongest first."""
        t = self.table
        return list(t[t["p"] < alpha].sort_values("p").index)

    def to_dict(self):
        from demcal.analysis.surface import _num

        return {
            "factors": [
                {"factor": name, **{c: _num(row[c]) for c in self.table.columns}}
                for name, row in self.table.iterrows()
            ],
            "resid": {k: _num(v) for k, v in self.resid.items()},
            "r2": _num(self.r2),
            "adj_r2": _num(self.adj_r2),
            "intercept": _num(self.intercept),
            "F": _num(self.model_F),
            "p": _num(self.model_p),
            "orthogonal": bool(self.orthogonal),
        }


def screening_anova(X, y, names=None) -> ScreeningResult:
    """Main-effects ANOVA of a two-level design.

    Parameters
    ----------
    X : (N, k) factor settings, each column with exactly two levels (any units; effects
        are reported per change from low to high level, coefficients per coded unit).
    y : (N,) responses.
    names : k factor names.
    """
    import pandas as pd

    from demcal.analysis._ols import ols_fit

    X, y, names = check_xy(X, y, names)
    C = np.empty_like(X)
    for j, name in enumerate(names):
        levels = np.unique(X[:, j])
        if levels.size != 2:
            raise InputError(name, f"a screening factor needs exactly 2 levels, got {levels.size}")
        lo, hi = levels
        C[:, j] = (X[:, j] - (lo + hi) / 2) / ((hi - lo) / 2)
    M = np.column_stack([np.ones(len(y)), C])
    r = ols_fit(M, y, ["Intercept", *names])
    aov = r["anova"]
    effect = np.array([y[C[:, j] > 0].mean() - y[C[:, j] < 0].mean() for j in range(len(names))])
    table = pd.DataFrame(
        {
            "effect": effect,
            "coef": r["params"][1:],
            "sum_sq": aov.loc[names, "sum_sq"].to_numpy(),
            "df": aov.loc[names, "df"].to_numpy(),
            "F": aov.loc[names, "F"].to_numpy(),
            "p": aov.loc[names, "PR(>F)"].to_numpy(),
        },
        index=pd.Index(names, name="factor"),
    )
    n = len(y)
    orth = bool(np.allclose(C.T @ C, n * np.eye(len(names))) and np.allclose(C.sum(0), 0))
    return ScreeningResult(
        table=table,
        resid={"sum_sq": r["ms_resid"] * r["df_resid"], "df": r["df_resid"], "ms": r["ms_resid"]},
        r2=r["r2"],
        adj_r2=r["adj_r2"],
        intercept=float(r["params"][0]),
        model_F=r["F"],
        model_p=r["p"],
        orthogonal=orth,
    )
