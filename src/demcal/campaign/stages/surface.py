"""Response surface: a Box-Behnken design around a group's best path step.

On the chosen group's significant factors (face-centred CCD for 2 factors, a 5-level
design for 1; at most the 7 strongest), centred on the best step, +/- ``half_width_steps``
path steps of the leading factor in each factor's coded units, shifted (never shrunk)
to stay physical; the full quadratic surface, then the hierarchically reduced one.
Seeds: ``run_seed(seeds.box_behnken, group index, design point, replicate)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..runner import run_seed
from .point import Point
from .steepest import PathOutcome


@dataclass(frozen=True)
class SurfaceOutcome:
    """The design (its kind, box ``low``/``high`` around ``centre``, coded and natural
    points), the replicates and their means (NaN: not measurable), the full and reduced
    fits (``full``/``reduced``, as :meth:`ResponseSurface.to_dict` writes them), which
    one the inverse solve uses and its terms, and the runs' hashes. ``surface`` is the
    fitted :class:`~demcal.analysis.ResponseSurface` used (not serialised: ``None`` when
    read back from a result file)."""

    group: str
    plate: str
    factors: list[str]
    keys: list[str]
    kind: str
    low: list[float]
    high: list[float]
    centre: list[float]
    coded: list
    natural: list
    replicates: list
    response: list
    full: dict
    reduced: dict
    used: str
    used_terms: list[str]
    hashes: list[str]
    surface: Any = field(default=None, compare=False, repr=False)

    FIELDS = ("group", "plate", "factors", "keys", "kind", "low", "high", "centre", "coded",
              "natural", "replicates", "response", "full", "reduced", "used", "used_terms",
              "hashes")

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.FIELDS}

    @classmethod
    def from_dict(cls, d: dict) -> SurfaceOutcome:
        return cls(**{k: d[k] for k in cls.FIELDS})


def box_behnken(runner, path: PathOutcome, point: Point,
                planned_left: int = 0) -> SurfaceOutcome | None:
    """The surface of ``[stages.box_behnken]``'s group, centred at ``point`` (the group's
    best step); ``None`` (and the decision why) when its path moved no factor."""
    st = runner.study
    bb = st.stages.box_behnken
    label = f"box-behnken {bb.group}"
    names = _factors(runner, path, label)
    if not names:
        return None
    facs = [st.factor(i) for i in names]
    centre = np.array([point[f.key] for f in facs])
    lo, hi = _box(bb, path, facs, centre)
    D, kind = _design(len(facs), bb.center_points)
    from demcal.doe import to_natural

    X = to_natural(D, lo, hi)
    runner.decide(
        label, f"{kind}: {len(D)} runs on {', '.join(names)}",
        f"centred on the best path step, +/- {bb.half_width_steps:g} x the path's step "
        f"of the leading factor (in each factor's coded units)",
        centre={f.key: float(c) for f, c in zip(facs, centre, strict=True)},
        low={f.key: float(v) for f, v in zip(facs, lo, strict=True)},
        high={f.key: float(v) for f, v in zip(facs, hi, strict=True)},
    )
    R = st.replicates
    gi = [x.group for x in st.stages.screening].index(bb.group)
    g = st.group(bb.group)
    specs = []
    for j, row in enumerate(X):
        params = {**point.values, **{f.key: float(v) for f, v in zip(facs, row, strict=True)}}
        for r in range(R):
            specs.append(runner.spec(f"bbd-{bb.group}", f"bbd{j + 1}", r,
                                     run_seed(st.seeds.box_behnken, gi, j, r), g.plate, params))
    y = runner.responses(runner.run_batch(label, specs, planned_left)).reshape(-1, R)
    k = len(facs)
    ym, keep = runner.means(label, y, [f"bbd{j + 1}" for j in range(len(D))],
                            1 + 2 * k + k * (k - 1) // 2 + 1)
    full, reduced, use = _fit(runner, label, D[keep], ym[keep], names)
    return SurfaceOutcome(
        group=bb.group, plate=g.plate, factors=names, keys=[f.key for f in facs], kind=kind,
        low=lo.tolist(), high=hi.tolist(), centre=centre.tolist(), coded=D.tolist(),
        natural=X.tolist(), replicates=y.tolist(), response=ym.tolist(), full=full.to_dict(),
        reduced=reduced.to_dict(), used="reduced" if use is reduced else "full",
        used_terms=list(use.terms_["term"][1:]), hashes=[s.hash for s in specs], surface=use)


def _factors(runner, path: PathOutcome, label: str) -> list[str]:
    """The group's factors the path moved (the 7 strongest, if more)."""
    st = runner.study
    g = st.group(st.stages.box_behnken.group)
    names = [i for i in g.factors if i in path.factors]
    if not names:
        runner.decide(label, "skipped", "the group's path moved no factor; nothing to model")
        return []
    if len(names) > 7:  # Box-Behnken designs exist for 3-7 factors
        coef = dict(zip(path.factors, np.abs(path.delta) / [
            st.factor(i).half_range for i in path.factors], strict=True))
        keep = sorted(names, key=lambda i: -coef[i])[:7]
        runner.decide(label, f"modelling the 7 strongest of {len(names)} factors: "
                      f"{', '.join(keep)}", "Box-Behnken designs exist for 3 to 7 factors; "
                      "the others stay at their best path step")
        names = [i for i in names if i in keep]
    return names


def _box(bb, path: PathOutcome, facs, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The design's box: +/- the half width around ``centre``, shifted to stay physical."""
    hw = np.array([bb.half_width_steps * path.rate * f.half_range for f in facs])
    lo, hi = centre - hw, centre + hw
    for j, f in enumerate(facs):  # keep the box physical: shift it, do not shrink it
        if f.property == "restitution" and hi[j] > 1.0:
            lo[j], hi[j] = lo[j] - (hi[j] - 1.0), 1.0
        if lo[j] < 0.0:
            lo[j], hi[j] = 1e-6, hi[j] - lo[j] + 1e-6
    return lo, hi


def _design(k: int, center_points: int) -> tuple[np.ndarray, str]:
    """The coded design for ``k`` factors and its description."""
    from demcal.doe import box_behnken as bbd
    from demcal.doe import central_composite

    if k >= 3:
        return (bbd(k, center_points=center_points),
                f"Box-Behnken, {k} factors, {center_points} centre points")
    if k == 2:
        return (central_composite(2, center_points=center_points, alpha="face"),
                f"face-centred central composite (a Box-Behnken needs 3 factors), "
                f"{center_points} centre points")
    return (np.array([[-1.0], [1.0]] + [[0.0]] * max(center_points, 1) + [[-0.5], [0.5]]),
            "5-level one-factor design (a Box-Behnken needs 3 factors)")


def _fit(runner, label: str, D, y, names):
    """The full and reduced quadratic surfaces, and the one the inverse solve uses."""
    from demcal.analysis import ResponseSurface

    st = runner.study
    full = ResponseSurface(model="quadratic").fit(D, y, names)
    reduced = full.reduce(st.alpha)
    use, why = (reduced, "reduced by hierarchical backward elimination at alpha") \
        if st.stages.box_behnken.model == "reduced" else (full, "the study file asks for the "
                                                               "full model")
    if len(use.terms_) <= 1:
        use, why = full, "the reduced model kept no factor term; the full model is used"
    runner.decide(
        label,
        f"surface for the inverse solve: {'reduced' if use is reduced else 'full'} "
        f"({len(use.terms_) - 1} terms): {use.equation()}",
        why + f"; full model R2 = {full.r2_:.3f}, adj R2 = {full.adj_r2_:.3f}, p = "
        f"{full.p_:.3g}",
        full_r2=full.r2_, full_adj_r2=full.adj_r2_, full_p=full.p_,
        reduced_terms=list(reduced.terms_["term"]),
    )
    return full, reduced, use


__all__ = ["SurfaceOutcome", "box_behnken"]
