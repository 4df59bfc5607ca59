"""Validation: the calibrated set simulated ``replicates`` times per plate and compared
with the measurement (one-sample t-test, Welch's test against its mean/SD/n, TOST).
Seeds: ``run_seed(seeds.validation, plate index, 0, replicate)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..runner import CampaignIncomplete, pictures, run_seed
from .point import Point


@dataclass(frozen=True)
class PlateValidation:
    """One plate's comparison with the measurement (``comparison``: what
    :func:`demcal.analysis.compare_to_measurement` returns: ``sample``, ``one_sample``,
    ``welch``, ``tost``, ``tost_welch``, ``verdict``, the reference ``ref_*``), the piles'
    pictures, the runs' responses and hashes. The Bayesian route's confirmations also
    carry the target's ``plate`` and whether it ``agrees``."""

    comparison: dict
    pictures: list[str] = field(default_factory=list)
    responses: list[dict] = field(default_factory=list)
    hashes: list[str] = field(default_factory=list)
    plate: str | None = None
    agrees: bool | None = None

    @property
    def sample(self) -> list[float]:
        return self.comparison["sample"]

    @property
    def verdict(self) -> str:
        return self.comparison["verdict"]

    def to_dict(self) -> dict:
        d = dict(self.comparison)
        if self.plate is not None:
            d["plate"] = self.plate
        if self.agrees is not None:
            d["agrees"] = self.agrees
        return {**d, "pictures": self.pictures, "responses": self.responses,
                "hashes": self.hashes}

    @classmethod
    def from_dict(cls, d: dict) -> PlateValidation:
        own = ("pictures", "responses", "hashes", "plate", "agrees")
        return cls(comparison={k: v for k, v in d.items() if k not in own},
                   **{k: d[k] for k in own if k in d})


def validate(runner, point: Point) -> dict[str, PlateValidation]:
    """The calibrated set (``point``) on every ``[stages.validation]`` plate."""
    from demcal.analysis import compare_to_measurement

    st = runner.study
    v = st.stages.validation
    n = v.replicates
    specs = [runner.spec(f"validation-{plate}", "calibrated", r,
                         run_seed(st.seeds.validation, pi, 0, r), plate, dict(point.values),
                         picture=True)
             for pi, plate in enumerate(v.plates) for r in range(n)]
    resp = runner.run_batch("validation", specs, 0)
    yall = runner.responses(resp).reshape(len(v.plates), n)
    out = {}
    for pi, plate in enumerate(v.plates):
        y = yall[pi][np.isfinite(yall[pi])]
        if len(y) < n:
            runner.decide(f"validation {plate}",
                          f"dropped {n - len(y)} replicate(s) without a "
                          "measurable response", "the virtual test returned no value (NaN)")
        if len(y) < 2:
            raise CampaignIncomplete(f"validation {plate}: fewer than 2 measurable "
                                     "replicates; no test is possible")
        cmp = compare_to_measurement(y, st.target.mean, st.target.sd, st.target.n,
                                     margin=v.equivalence_margin, alpha=st.alpha)
        rs = resp[pi * n:(pi + 1) * n]
        out[plate] = PlateValidation(cmp, [p for r in rs for p in pictures(r)], rs,
                                     [s.hash for s in specs[pi * n:(pi + 1) * n]])
        runner.decide(f"validation {plate}",
                      f"mean {np.mean(y):.3f} (n = {len(y)}) vs measured "
                      f"{st.target.mean:g} +/- {st.target.sd:g}", cmp["verdict"],
                      sample=y.tolist())
    return out


__all__ = ["PlateValidation", "validate"]
