"""Screening: a Plackett-Burman design per group, a main-effects ANOVA, the factors
carried on.

Each group's piles stand on its plate; the group's factors take the design's first
columns, every other coefficient stays at the current point. Factors with p < alpha are
significant; if none is, the factor with the largest |effect| is carried on, and the
decision log says so. Seeds: ``run_seed(seeds.screening, group index, design point,
replicate)``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..runner import RunSpec, run_seed
from .point import Point


@dataclass(frozen=True)
class ScreeningOutcome:
    """One group's screening: the design (coded and natural), the replicates and their
    means per design point (NaN: not measurable), the ANOVA (``anova``, as
    :meth:`demcal.analysis.ScreeningResult.to_dict` writes it), the factors carried on
    and why (``selection``), and the runs' hashes."""

    group: str
    plate: str
    factors: list[str]
    keys: list[str]
    coded: list
    natural: list
    replicates: list
    response: list
    anova: dict
    significant: list[str]
    selection: str
    hashes: list[str]

    @property
    def fallback(self) -> bool:
        """No factor was significant: the largest effect was carried on."""
        return self.selection.startswith("fallback")

    @property
    def terms(self) -> dict[str, dict]:
        """The ANOVA's row of each factor (effect, coef, sum_sq, df, F, p) by factor id."""
        return {r["factor"]: r for r in self.anova["factors"]}

    def to_dict(self) -> dict:
        return {"plate": self.plate, "factors": list(self.factors), "keys": list(self.keys),
                "coded": self.coded, "natural": self.natural, "replicates": self.replicates,
                "response": self.response, "anova": self.anova,
                "significant": list(self.significant), "selection": self.selection,
                "hashes": list(self.hashes)}

    @classmethod
    def from_dict(cls, group: str, d: dict) -> ScreeningOutcome:
        return cls(group=group, **{k: d[k] for k in (
            "plate", "factors", "keys", "coded", "natural", "replicates", "response",
            "anova", "significant", "selection", "hashes")})


def screen(runner, point: Point, planned_left: int = 0) -> dict[str, ScreeningOutcome]:
    """Every group's screening (one batch of runs for all groups), by group name."""
    from demcal.doe import plackett_burman, to_natural

    st = runner.study
    specs: list[RunSpec] = []
    plan = {}
    for gi, g in enumerate(st.stages.screening):
        facs = [st.factor(i) for i in g.factors]
        D = plackett_burman(g.runs)[:, : len(facs)]
        X = to_natural(D, [f.low for f in facs], [f.high for f in facs])
        idx = []
        for j, row in enumerate(X):
            params = dict(point.values)
            params.update({f.key: float(v) for f, v in zip(facs, row, strict=True)})
            for r in range(st.replicates):
                idx.append(len(specs))
                specs.append(runner.spec(f"screening-{g.group}", f"pb{j + 1}", r,
                                         run_seed(st.seeds.screening, gi, j, r), g.plate,
                                         params))
        plan[g.group] = (facs, D, X, idx)
    yall = runner.responses(runner.run_batch("screening", specs, planned_left))
    out = {}
    for g in st.stages.screening:
        facs, D, X, idx = plan[g.group]
        out[g.group] = _analyse(runner, g, facs, D, X, yall[idx].reshape(len(D), st.replicates),
                                [specs[i].hash for i in idx])
    return out


def _analyse(runner, g, facs, D, X, reps, hashes) -> ScreeningOutcome:
    """The ANOVA of one group and the factors it carries on."""
    from demcal.analysis import screening_anova

    st = runner.study
    names = [f.id for f in facs]
    label = f"screening {g.group}"
    y, keep = runner.means(label, reps, [f"pb{j + 1}" for j in range(len(D))], len(facs) + 2)
    sr = screening_anova(D[keep], y[keep], names)
    sig = sr.significant(st.alpha)
    tab = sr.table
    numbers = {"p": {n: float(tab.loc[n, "p"]) for n in names},
               "effect": {n: float(tab.loc[n, "effect"]) for n in names}}
    if sig:
        runner.decide(label, f"significant factors: {', '.join(sig)}",
                      f"p < alpha = {st.alpha:g} in the main-effects ANOVA", **numbers)
        reason = "significant"
    else:
        best = str(tab["effect"].abs().idxmax())
        sig = [best]
        runner.decide(
            label, f"no factor significant; carrying on with {best} (largest |effect|)",
            f"every p >= alpha = {st.alpha:g}; the steepest ascent needs a direction, "
            f"and the largest effect is the best available one", **numbers)
        reason = "fallback: largest |effect|"
    return ScreeningOutcome(
        group=g.group, plate=g.plate, factors=names, keys=[f.key for f in facs],
        coded=D.tolist(), natural=X.tolist(), replicates=reps.tolist(), response=y.tolist(),
        anova=sr.to_dict(), significant=sig, selection=reason, hashes=hashes)


__all__ = ["ScreeningOutcome", "screen"]
