"""The campaign report: one self-contained HTML file and a Markdown twin.

Contents: the study summary (and a QUICK PRESET banner when it applies), how many runs
were computed and how many reused from the store, every decision with its reason and
numbers, the screening ANOVA tables with a Pareto chart of effects, the steepest-ascent
paths against the target, the response surface (coefficients, fit figures, contours
with the solution ridge), the inverse solve, the validation replicates against the
measured mean +/- SD with the t-test/TOST verdict, a picture of a pile, and the final
parameter table. Figures are drawn with matplotlib's Agg backend (imported here, never
at package import) and embedded as base64 PNG in the HTML; the Markdown links the same
PNG files in ``figures/``.

The report is built from the typed result (:class:`~demcal.campaign.results.
CampaignResult`, read back from the result file): one function per section, each a list
of blocks (:mod:`demcal.campaign.render`).
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np

from .executors import executor_text
from .files import atomic_write
from .render import fmt, html_table, md_table, nan, plt, save_png
from .results import CampaignResult, StudySummary, result_json
from .stages import InverseOutcome, PathOutcome, PlateValidation, ScreeningOutcome, SurfaceOutcome

PROPS = ("static_friction", "restitution", "rolling_friction")


# ----------------------------------------------------------------------------- figures
def fig_pareto(study: StudySummary, scr: ScreeningOutcome, path):
    rows = sorted(scr.anova["factors"], key=lambda r: abs(r["effect"] or 0))
    fig, ax = plt().subplots(figsize=(6, 0.45 * len(rows) + 1.2))
    sig = set(scr.significant)
    ax.barh([study.label(r["factor"]) for r in rows], [abs(r["effect"]) for r in rows],
            color=["tab:red" if r["factor"] in sig else "tab:gray" for r in rows])
    for i, r in enumerate(rows):
        p = r["p"]
        ax.text(abs(r["effect"]), i, f"  {'+' if r['effect'] >= 0 else '-'} p={p:.3g}"
                if p is not None else "", va="center", fontsize=8)
    ax.set_xlabel("|effect| on the response (high - low level)")
    ax.set_title(f"Screening, {scr.group} group (red: carried on)")
    return save_png(fig, path)


def fig_path(study: StudySummary, p: PathOutcome, path):
    tgt = study.target
    fig, ax = plt().subplots(figsize=(6, 3.6))
    x = [s.step for s in p.steps]
    for s in p.steps:
        ax.plot([s.step] * len(s.replicates), nan(s.replicates), ".", color="0.6")
    ax.plot(x, [nan(s.mean) for s in p.steps], "o-", label="mean response")
    ax.axhspan(tgt.mean - tgt.sd, tgt.mean + tgt.sd, color="tab:green", alpha=0.2)
    ax.axhline(tgt.mean, color="tab:green", label=f"target {tgt.mean:g} +/- {tgt.sd:g}")
    b = p.best_index
    ax.plot([x[b]], [nan(p.steps[b].mean)], "r*", ms=14, label="best step")
    ax.set_xlabel("step along the path (0 = the starting point)")
    ax.set_ylabel(tgt.response)
    ax.set_title(f"Steepest {'ascent' if p.direction > 0 else 'descent'}, {p.group} group")
    ax.legend(fontsize=8)
    return save_png(fig, path)


def _surface(bbd: SurfaceOutcome):
    """The surface the inverse solve used, fitted again from the design's responses."""
    from demcal.analysis import ResponseSurface

    y = np.array(nan(bbd.response), dtype=float)
    ok = np.isfinite(y)
    return ResponseSurface(terms=bbd.used_terms).fit(np.array(bbd.coded)[ok], y[ok],
                                                     bbd.factors)


def fig_contours(study: StudySummary, bbd: SurfaceOutcome, inv: InverseOutcome | None, path):
    surf = _surface(bbd)
    k = len(bbd.factors)
    tgt = study.target.mean
    x0 = np.array(inv.chosen_coded) if inv else np.zeros(k)
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)][:3] if k >= 2 else []
    ridge = np.array(inv.ridge) if inv and inv.ridge else np.empty((0, k))
    if not pairs:  # one factor: the curve
        fig, ax = plt().subplots(figsize=(5, 3.5))
        g = np.linspace(-1, 1, 101)[:, None]
        ax.plot(g[:, 0], surf.predict(g))
        ax.axhline(tgt, color="tab:green")
        ax.plot(np.array(bbd.coded)[:, 0], nan(bbd.response), "k.")
        ax.set_xlabel(study.label(bbd.factors[0]) + " (coded)")
        return save_png(fig, path)
    fig, axes = plt().subplots(1, len(pairs), figsize=(4.6 * len(pairs), 4.0), squeeze=False)
    ref = inv.solution.get("reference") if inv else None
    for ax, (i, j) in zip(axes[0], pairs, strict=True):
        _contour_panel(fig, ax, surf, x0, i, j, tgt)
        if len(ridge):
            ax.plot(ridge[:, i], ridge[:, j], ".", color="white", ms=2, alpha=0.5)
        ax.plot([x0[i]], [x0[j]], "r*", ms=14)
        if ref:
            ax.plot([np.clip(ref[i], -1, 1)], [np.clip(ref[j], -1, 1)], "ws", ms=7,
                    markeredgecolor="k")
        ax.set_xlabel(study.label(bbd.factors[i]) + " (coded)")
        ax.set_ylabel(study.label(bbd.factors[j]) + " (coded)")
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
    fig.suptitle(f"Response surface ({bbd.used} model), other factors at the chosen "
                 f"solution; red line: {tgt:g}; white dots: solution ridge; star: chosen; "
                 "square: bench values (clipped to the box)", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path)


def _contour_panel(fig, ax, surf, x0, i, j, tgt):
    """Factors i and j over the box, the others at ``x0``; the target's contour in red."""
    g = np.linspace(-1, 1, 61)
    A, B = np.meshgrid(g, g)
    P = np.tile(x0, (A.size, 1))
    P[:, i], P[:, j] = A.ravel(), B.ravel()
    Z = surf.predict(P).reshape(A.shape)
    if np.ptp(Z) <= 1e-9 * max(1.0, float(np.abs(Z).max())):
        ax.text(0, 0, f"flat: {float(Z.mean()):.3f}\n(the model has no term\nin these "
                "factors)", ha="center", va="center")
    else:
        cs = ax.contourf(A, B, Z, levels=14, cmap="viridis")
        fig.colorbar(cs, ax=ax, shrink=0.8)
        if Z.min() <= tgt <= Z.max():
            ax.contour(A, B, Z, levels=[tgt], colors="red", linewidths=2)


def fig_validation(study: StudySummary, plate: str, v: PlateValidation, path):
    c = v.comparison
    tgt = {**study.target.to_dict(),  # the measurement this plate's sample is tested on
           **{k: c[f"ref_{k}"] for k in ("mean", "sd", "n") if c.get(f"ref_{k}") is not None}}
    fig, ax = plt().subplots(figsize=(5, 3.4))
    s = v.sample
    ax.axhspan(tgt["mean"] - tgt["sd"], tgt["mean"] + tgt["sd"], color="tab:green", alpha=0.25,
               label=f"measured {tgt['mean']:g} +/- {tgt['sd']:g} (n={tgt['n']})")
    if c.get("tost"):
        m = c["tost"]["margin"]
        ax.axhline(tgt["mean"] - m, color="tab:green", ls=":", label=f"equivalence +/- {m:g}")
        ax.axhline(tgt["mean"] + m, color="tab:green", ls=":")
    ax.plot(range(1, len(s) + 1), s, "o", ms=8, label="simulated replicates")
    ax.axhline(float(np.mean(s)), color="tab:blue", ls="--", label="simulated mean")
    ax.set_xticks(range(1, len(s) + 1))
    ax.set_xlabel("validation replicate")
    ax.set_ylabel(c.get("response", tgt["response"]))  # a bulk density's, if it is one
    ax.set_title(f"Validation on {plate}")
    ax.legend(fontsize=7)
    return save_png(fig, path)


# ----------------------------------------------------------------------------- sections
def _particle_text(st) -> str:
    """The particle as simulated, in a line: name, spheres, mean sizes, volume, mass."""
    p = st.particle_model
    if not p:
        return st.particle
    mats = st.materials_simulated.get(st.particle, {})
    return (f"{st.particle}: {p.get('kind', '')} grain of {p['n_spheres']} sphere(s), "
            f"{p['length_mm']:.2f} x {p['width_mm']:.2f} x {p['thickness_mm']:.2f} mm "
            f"(means over {p.get('n_templates', 1)} grains drawn), {p['volume_mm3']:.2f} mm3, "
            f"{1e3 * p['mass_g']:.2f} mg at {mats.get('density', float('nan')):g} kg/m3")


def _materials_rows(st) -> list:
    sim, meas = st.materials_simulated or st.materials, st.materials
    return [[m, f"{d['shear_modulus']:.3g}" + (
        f" (the study file: {meas[m]['shear_modulus']:.3g})"
        if m in meas and meas[m]["shear_modulus"] != d["shear_modulus"] else ""),
        f"{d['poisson_ratio']:g}", f"{d['density']:g}"] for m, d in sim.items()]


def _head(r: CampaignResult) -> list:
    st, pre, runs, vt = r.study, r.preset, r.runs, r.study.virtual_test
    S = [("h1", f"demcal calibration report: {st.title}")]
    if pre["name"] == "quick":
        lab = pre.get("label", "")
        lab = lab if lab.startswith("QUICK PRESET") else f"QUICK PRESET. {lab}"
        S.append(("banner", f"{lab} Piles of {vt['n_grains']} grains."))
    elif pre.get("label"):
        S.append(("p", pre["label"]))
    tgt = st.target
    S.append(("h2", "Study"))
    S.append(("table", (["item", "value"], [
        ["study", st.name],
        ["particle", _particle_text(st)],
        ["virtual test", f"{vt['name']} ({vt['n_grains']} grains, {st.particle} shear modulus "
                         f"{fmt(vt.get('shear_modulus'), '.3g') or 'default'} Pa, "
                         f"options {vt.get('options') or {}})"],
        ["target", f"{tgt.response} = {tgt.mean:g} +/- {tgt.sd:g} (n = {tgt.n})"],
        ["preset", pre["name"]],
        ["route", {"bayes": "sequential Bayesian (--method bayes)"}.get(
            r.method, "Plackett-Burman, steepest ascent, Box-Behnken (--method pb)")],
        ["replicates per design point", st.replicates],
        ["significance level", st.alpha],
        ["engine", r.engine_version],
        ["executor", f"{executor_text(r.executor)} x {r.executor['workers']}"],
        ["simulations", f"{runs.total} used: {runs.computed} computed in this invocation, "
                        f"{runs.reused} reused from the store"],
        ["wall time of this invocation", f"{r.wall_s:.1f} s"],
    ])))
    S.append(("h3", "Materials as simulated"))
    S.append(("table", (["material", "shear modulus [Pa]", "Poisson's ratio",
                         "density [kg/m3]"], _materials_rows(st))))
    S.append(("h2", "Calibrated parameters"))
    S.append(("table", (["pair", *PROPS, "bench (sf, e, rf)", "chosen by"], [
        [row.pair, *(f"{row.values[p]:.4g}" + (" *" if row.outside.get(p) else "")
                     for p in PROPS),
         ", ".join(f"{row.bench[p]:.4g}" for p in PROPS),
         "; ".join(sorted({row.source[p] for p in PROPS}))]
        for row in r.calibrated
    ])))
    if any(any(row.outside.values()) for row in r.calibrated):
        S.append(("p", "* outside the study's range of that factor ([[factors]] low-high): "
                       "a widened range or a path step beyond it."))
    S.append(("h2", "Decisions"))
    S.append(("table", (["stage", "decision", "why"],
                        [[d.stage, d.what, d.why] for d in r.decisions])))
    return S


def _screening(r: CampaignResult) -> list:
    S = [("h2", "Screening (Plackett-Burman)")] if r.screening else []
    for group, scr in r.screening.items():
        a = scr.anova
        S.append(("h3", f"{group} group (plate: {scr.plate})"))
        S.append(("table", (["factor", "effect", "coef", "sum_sq", "F", "p", "carried on"], [
            [r.study.label(t["factor"]), fmt(t["effect"]), fmt(t["coef"]), fmt(t["sum_sq"]),
             fmt(t["F"]), fmt(t["p"], ".3g"), "yes" if t["factor"] in scr.significant else ""]
            for t in a["factors"]
        ])))
        S.append(("p", f"R2 = {fmt(a['r2'], '.3f')}, model p = {fmt(a['p'], '.3g')}, error df "
                       f"= {a['resid']['df']}; selection: {scr.selection}."))
        S.append(("fig", (f"pareto_{group}", fig_pareto, (r.study, scr))))
    return S


def _paths(r: CampaignResult) -> list:
    tgt = r.study.target
    S = [("h2", "Steepest ascent")] if r.steepest_ascent else []
    for group, p in r.steepest_ascent.items():
        S.append(("h3", f"{group} group"))
        if not p.walked:
            S.append(("p", "No path was walked (see the decisions)."))
            continue
        S.append(("table", (["step", *p.keys, "replicates", "mean", "deviation"], [
            [s.step, *(f"{s.values[k]:.4g}" for k in p.keys),
             ", ".join(fmt(v, ".2f") for v in s.replicates), fmt(s.mean, ".3f"),
             "" if s.mean is None else f"{s.mean - tgt.mean:+.3f}"]
            for s in p.steps
        ])))
        S.append(("fig", (f"path_{group}", fig_path, (r.study, p))))
    return S


def _surface_sections(r: CampaignResult) -> list:
    bbd = r.box_behnken
    if not bbd:
        return []
    S = [("h2", f"Response surface ({bbd.kind})")]
    S.append(("table", (["run", *bbd.keys, "response"], [
        [j + 1, *(f"{v:.4g}" for v in row), fmt(y, ".3f") or "not measurable"]
        for j, (row, y) in enumerate(zip(bbd.natural, bbd.response, strict=True))
    ])))
    for which in ("full", "reduced"):
        m = getattr(bbd, which)
        S.append(("h3", f"{which} model: R2 = {fmt(m['r2'], '.3f')}, adj R2 = "
                        f"{fmt(m['adj_r2'], '.3f')}, pred R2 = {fmt(m['pred_r2'], '.3f')}, "
                        f"F = {fmt(m['F'], '.3g')}, p = {fmt(m['p'], '.3g')}"))
        S.append(("table", (["term", "coef", "std_err", "t", "p", "sum_sq", "F"], [
            [t["term"], fmt(t["coef"]), fmt(t["std_err"]), fmt(t["t"], ".3g"),
             fmt(t["p"], ".3g"), fmt(t["sum_sq"]), fmt(t["F"], ".3g")] for t in m["terms"]
        ])))
        if m.get("lack_of_fit"):
            lof = m["lack_of_fit"]
            S.append(("p", f"lack of fit: F = {fmt(lof.get('F'), '.3g')}, p = "
                           f"{fmt(lof.get('p'), '.3g')}"))
    S.append(("fig", ("contours", fig_contours, (r.study, bbd, r.inverse_solve))))
    return S


def _inverse(r: CampaignResult) -> list:
    inv = r.inverse_solve
    if not inv:
        return []
    sol = inv.solution
    rows = [["chosen (" + inv.choice + ")", *(f"{inv.chosen[k]:.4g}" for k in inv.keys),
             f"{inv.predicted:.3f}"]]
    if inv.nearest_natural:
        rows.append(["nearest to bench", *(f"{inv.nearest_natural[k]:.4g}" for k in inv.keys),
                     fmt(sol.get("nearest_response"), ".3f")])
    if inv.mean_random_natural:
        rows.append([f"mean of {sol['n_random']} random solutions",
                     *(f"{inv.mean_random_natural[k]:.4g}" for k in inv.keys),
                     fmt(sol.get("mean_random_response"), ".3f")])
    rr = inv.reachable_range
    from .reach import report_blocks

    return [("h2", "Inverse solve"),
            ("table", (["solution", *inv.keys, "predicted"], rows)),
            ("p", f"{sol['n_ridge_points']} ridge points inside the design box; "
                  f"reachable range {rr[0]:.3f} to {rr[1]:.3f}; extrapolated: "
                  f"{'YES - not to be trusted' if inv.extrapolated else 'no'}.")
            ] + report_blocks(inv.reach, title="Where the surface would reach the target")


def _validation(r: CampaignResult) -> list:
    S = [("h2", "Validation")]
    for plate, v in r.validation.items():
        c = v.comparison
        one, w, t = c["one_sample"], c["welch"], c.get("tost")
        tw = c.get("tost_welch")
        S.append(("h3", f"{plate} plate" if v.plate in (None, plate)
                  else f"{plate} (on {v.plate})"))  # a further target on a plate
        S.append(("table", (["test", "statistic", "df", "p"], [
            ["one-sample t", fmt(one["t"], ".3f"), fmt(one["df"], ".3g"), fmt(one["p"], ".3g")],
            ["Welch (vs measured mean/SD/n)", fmt(w["t"], ".3f"), fmt(w["df"], ".3g"),
             fmt(w["p"], ".3g")],
            *([[f"TOST +/- {t['margin']:g}", f"{t['t_lower']:.3f} / {t['t_upper']:.3f}",
                fmt(t["df"], ".3g"), fmt(t["p"], ".3g")]] if t else []),
            *([[f"Welch TOST +/- {tw['margin']:g} (measurement uncertainty counts)",
                f"{tw['t_lower']:.3f} / {tw['t_upper']:.3f}", fmt(tw["df"], ".3g"),
                fmt(tw["p"], ".3g")]] if tw else []),
        ])))
        S.append(("p", "Replicates: " + ", ".join(f"{x:.3f}" for x in v.sample)
                  + ". " + v.verdict))
        # a target's name may hold spaces ("bulk density"): not in a file name
        S.append(("fig", (f"validation_{plate}".replace(" ", "_"), fig_validation,
                          (r.study, plate, v))))
        pics = [p for p in v.pictures if Path(p).is_file()]
        if pics:
            S.append(("img", ("pile", Path(pics[0]))))
        else:
            S.append(("p", "The virtual test provided no picture of the pile."))
    return S


def _typed(result: CampaignResult | dict) -> CampaignResult:
    # through the result file's JSON, so that a typed result and one read back from a
    # file give the same report (NaN as None)
    return CampaignResult.from_dict(json.loads(result_json(result)))


def build_sections(result: CampaignResult | dict, figdir: Path | None = None) -> list:
    """The report's blocks (:mod:`demcal.campaign.render`), from the result (typed, or
    as the result file holds it)."""
    r = _typed(result)
    S = _head(r)
    if r.method == "bayes":
        from .bayes_report import bayes_sections

        S += bayes_sections(r.bayes)
    S += _screening(r) + _paths(r) + _surface_sections(r) + _inverse(r) + _validation(r)
    if r.routes:
        from .routes import route_sections

        S += route_sections(r.routes)
    return S


def _render(kind, payload, figdir: Path) -> tuple[list[str], str]:
    """One block: its Markdown lines and its HTML."""
    if kind in ("h1", "h2", "h3"):
        return ["#" * int(kind[1]) + " " + payload, ""], \
            f"<{kind}>{html.escape(payload)}</{kind}>"
    if kind == "banner":
        return [f"> **{payload}**", ""], f'<p class="banner">{html.escape(payload)}</p>'
    if kind == "p":
        return [payload, ""], f"<p>{html.escape(payload)}</p>"
    if kind == "table":
        return [md_table(*payload), ""], html_table(*payload)
    name, src = payload[0], payload[1]
    if kind == "fig":
        try:
            data = src(*payload[2], figdir / f"{name}.png")
        except Exception as exc:  # a figure must never sink the report
            return ([f"(figure {name} could not be drawn: {exc})"],
                    f"<p>(figure {html.escape(name)} could not be drawn: "
                    f"{html.escape(str(exc))})</p>")
    else:  # "img"
        data = src.read_bytes()
        atomic_write(figdir / f"{name}.png", data)
    return ([f"![{name}](figures/{name}.png)", ""],
            f'<img alt="{name}" src="data:image/png;base64,{base64.b64encode(data).decode()}">')


def write_report(result: CampaignResult | dict, out: str | Path) -> dict[str, Path]:
    """Write ``report.html`` (self-contained) and ``report.md`` (+ ``figures/``)."""
    out = Path(out)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    r = _typed(result)
    md, body = [], []
    for kind, payload in build_sections(r, figdir):
        m, h = _render(kind, payload, figdir)
        md += m
        body.append(h)
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;"
             "padding:2px 6px;font-size:90%}th{background:#eee}img{max-width:100%}"
             ".banner{background:#ffd54f;padding:.6em;font-weight:bold;font-size:120%}")
    title = html.escape(r.study.title)
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{title}</title>"
           f"<style>{style}</style></head><body>{''.join(body)}</body></html>")
    ph, pm = out / "report.html", out / "report.md"
    atomic_write(ph, doc)
    atomic_write(pm, "\n".join(md))
    return {"html": ph, "markdown": pm}
