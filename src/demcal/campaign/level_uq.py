"""What a calibration leaves uncertain in a blade's load: the leveling test
(:mod:`demcal.virtual.level`) run at N samples of a finished Bayesian campaign's
posterior and at a PB campaign's calibrated set, through the campaign's own
:class:`~demcal.campaign.runner.Runner` (so its runs are stored by input hash, resume,
are reused by a later invocation, and go to local processes or Dask).

The parameter set of each run: the Bayesian campaign's calibrated table (every
``PAIR.PROPERTY``), with the sampled factors replaced by one posterior sample
(``result.json``'s ``bayes.posterior.samples``, N of them drawn without replacement
with the ``[level]`` seed); the PB set is its ``calibrated.json`` parameters. Every run
uses the same bed seed (``[level] seed``): the spread is the parameters', with the
pour's own seed-to-seed spread measured apart (replicates at the calibrated set).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from demcal.errors import InputError

#: the response of the leveling test that the distribution is taken of
RESPONSE = "draft_mean_n"


def read_posterior(folder: str | Path) -> tuple[list[str], np.ndarray, dict[str, float], str]:
    """``(keys, samples (n, k), calibrated {PAIR.PROPERTY: value}, study name)`` of a
    finished Bayesian campaign's output folder (its ``result.json``)."""
    path = Path(folder) / "result.json"
    try:
        r = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError("--campaign", f"cannot read {path}: {exc}") from None
    post = (r.get("bayes") or {}).get("posterior")
    if not post or not post.get("samples"):
        raise InputError("--campaign", f"{path} is not a finished Bayesian campaign's "
                         "result (no bayes.posterior.samples): run demcal calibrate "
                         "--method bayes first")
    return (list(post["keys"]), np.asarray(post["samples"], float), _table(r["calibrated"]),
            str(r.get("study", {}).get("name", "")))


def read_calibrated(folder: str | Path, where: str = "--pb") -> tuple[dict[str, float], str]:
    """``({PAIR.PROPERTY: value}, method)`` of a finished campaign's
    ``calibrated.json``."""
    path = Path(folder) / "calibrated.json"
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(where, f"cannot read {path}: {exc}") from None
    params = {f"{pair}.{prop}": float(v) for pair, props in d["parameters"].items()
              for prop, v in props.items()}
    return params, str(d.get("method", "pb"))


def _table(rows) -> dict[str, float]:
    return {f"{r['pair']}.{p}": float(r[p]) for r in rows
            for p in ("restitution", "static_friction", "rolling_friction")}


def level_study(study):
    """The study with the leveling test as its virtual test: ``[level]``'s apparatus
    (every key, lengths in mm), the grains its bed needs, its shear modulus (default the
    ``[virtual_test]`` one) and sample interval; the response checked is the draft."""
    from demcal.virtual.level import apparatus_to_dict, grains_for_bed

    from .schema.level import LevelSpec
    from .schema.virtual_test import VirtualTestSpec

    spec = study.level or LevelSpec()
    sm = spec.shear_modulus if spec.shear_modulus is not None else \
        study.virtual_test.shear_modulus
    # the band's angle is left at the run's default (the heap's): the draft is the only
    # response here, and "shear" would add three shear tests (about 6 min) to every run
    opts = {"sample_interval": spec.sample_interval}
    vt = VirtualTestSpec(name="level", n_grains=grains_for_bed(spec.apparatus, study.system.grain),
                         shear_modulus=sm, options=opts,
                         apparatus=apparatus_to_dict(spec.apparatus))
    # the draft is the only response checked: a bulk density target is the funnel's
    target = replace(study.target, response=RESPONSE, bulk_density=None)
    return replace(study, virtual_test=vt, target=target), spec


def summarise(values) -> dict:
    """Mean, SD, the 90 % interval (5th and 95th percentiles) and n of ``values`` (NaN
    left out)."""
    v = np.asarray([x for x in values if isinstance(x, int | float) and math.isfinite(x)])
    if v.size == 0:
        return {"n": 0, "mean": math.nan, "sd": math.nan, "q05": math.nan, "q95": math.nan}
    q = np.percentile(v, [5, 95])
    return {"n": int(v.size), "mean": float(v.mean()),
            "sd": float(v.std(ddof=1)) if v.size > 1 else math.nan,
            "q05": float(q[0]), "q95": float(q[1])}


def run_level_uq(study, runner, campaign: str | Path | None, pb: str | Path | None,
                 samples: int | None = None, replicates: int = 0) -> dict:
    """The leveling test at ``samples`` posterior samples of the Bayesian campaign in
    folder ``campaign`` and at the calibrated set of the campaign in folder ``pb``
    (either may be None), on ``runner`` (built for :func:`level_study`'s study).
    ``replicates`` > 0 adds that many more seeds at the PB set: the pour's own spread.
    Returns the record (``posterior``/``pb``: their runs and :func:`summarise`)."""
    from .runner import run_seed

    spec = study.level
    plate = study.virtual_test.apparatus["blade_material"]
    out: dict = {"response": RESPONSE, "study": study.name,
                 "apparatus": study.virtual_test.apparatus,
                 "shear_modulus": study.virtual_test.shear_modulus}
    if campaign is not None:
        keys, post, calibrated, name = read_posterior(campaign)
        if name and name != study.name:
            raise InputError("--study", f"the campaign in {campaign} calibrated study "
                             f"{name!r}, not {study.name!r}: give its study file")
        n = samples or spec.posterior_samples
        if n > len(post):
            raise InputError("--samples", f"{n} is above the {len(post)} posterior samples")
        pick = np.sort(np.random.default_rng(spec.seed).choice(len(post), n, replace=False))
        specs = []
        for j, i in enumerate(pick):
            params = {**calibrated, **dict(zip(keys, map(float, post[i]), strict=True))}
            specs.append(runner.spec("level-posterior", f"s{i}", 0, run_seed(spec.seed),
                                     plate, params, picture=j == 0))
        resp = runner.run_batch("level at the posterior", specs)
        vals = [r.get(RESPONSE) for r in resp]
        out["posterior"] = {"keys": keys, "indices": pick.tolist(),
                            "samples": post[pick].tolist(), "draft_n": vals,
                            "hashes": [s.hash for s in specs], **summarise(vals)}
    if pb is not None:
        params, method = read_calibrated(pb)
        specs = [runner.spec("level-calibrated", "calibrated", k, run_seed(spec.seed, 1, 0, k),
                             plate, params, picture=k == 0) for k in range(1 + replicates)]
        resp = runner.run_batch(f"level at the {method} calibrated set", specs)
        vals = [r.get(RESPONSE) for r in resp]
        out["pb"] = {"method": method, "parameters": params, "draft_n": vals,
                     "hashes": [s.hash for s in specs], **summarise(vals)}
    return out


def draw_level_uq(record: dict, path: str | Path) -> Path:
    """The draft's distribution: each posterior run as a point, its mean and 90 %
    interval, and the calibrated set's run(s) beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    rows = []
    if "posterior" in record:
        rows.append(("Bayesian posterior", record["posterior"], "C0"))
    if "pb" in record:
        rows.append((f"{record['pb']['method']} calibrated set", record["pb"], "C3"))
    for k, (label, d, c) in enumerate(rows):
        v = np.asarray([x for x in d["draft_n"] if isinstance(x, int | float)], float)
        ax.scatter(v, np.full(len(v), k) + np.linspace(-0.12, 0.12, len(v)), color=c, s=18,
                   label=f"{label}: {d['n']} run(s)")
        if d["n"] > 1:
            ax.plot([d["q05"], d["q95"]], [k + 0.25, k + 0.25], color=c, lw=3,
                    label=f"90 % interval {d['q05']:.3g} - {d['q95']:.3g} N")
        ax.plot([d["mean"]], [k + 0.25], marker="|", ms=16, color="k")
    ax.set_yticks(range(len(rows)), [r[0] for r in rows])
    ax.set_ylim(-0.6, len(rows) + 0.3)  # room above the last row for the legend
    ax.set_xlabel("draft on the blade, mean over the steady part [N]")
    ax.set_title("leveling test: the draft the calibration leaves uncertain", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")  # the top left holds no run: the PB row is one
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
