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
"""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np

from .files import atomic_write

PROPS = ("static_friction", "restitution", "rolling_friction")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    _plt().close(fig)
    data = buf.getvalue()
    atomic_write(path, data)
    return data


def _nan(v):
    """None (JSON's NaN) back to NaN, elementwise for lists."""
    if isinstance(v, list):
        return [_nan(x) for x in v]
    return float("nan") if v is None else v


def _label(result: dict, fid: str) -> str:
    for f in result["study"]["factors"]:
        if f["id"] == fid:
            return f"{fid} {f['pair']}.{f['property']}"
    return fid


# ----------------------------------------------------------------------------- figures
def fig_pareto(result, group, scr, path):
    plt = _plt()
    rows = sorted(scr["anova"]["factors"], key=lambda r: abs(r["effect"] or 0))
    fig, ax = plt.subplots(figsize=(6, 0.45 * len(rows) + 1.2))
    sig = set(scr["significant"])
    ax.barh([_label(result, r["factor"]) for r in rows], [abs(r["effect"]) for r in rows],
            color=["tab:red" if r["factor"] in sig else "tab:gray" for r in rows])
    for i, r in enumerate(rows):
        p = r["p"]
        ax.text(abs(r["effect"]), i, f"  {'+' if r['effect'] >= 0 else '-'} p={p:.3g}"
                if p is not None else "", va="center", fontsize=8)
    ax.set_xlabel("|effect| on the response (high - low level)")
    ax.set_title(f"Screening, {group} group (red: carried on)")
    return _save(fig, path)


def fig_path(result, group, path_d, path):
    plt = _plt()
    tgt = result["study"]["target"]
    steps = path_d["steps"]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    x = [s["step"] for s in steps]
    for s in steps:
        ax.plot([s["step"]] * len(s["replicates"]), _nan(s["replicates"]), ".", color="0.6")
    ax.plot(x, [_nan(s["mean"]) for s in steps], "o-", label="mean response")
    ax.axhspan(tgt["mean"] - tgt["sd"], tgt["mean"] + tgt["sd"], color="tab:green", alpha=0.2)
    ax.axhline(tgt["mean"], color="tab:green", label=f"target {tgt['mean']:g} +/- {tgt['sd']:g}")
    b = path_d["best_index"]
    ax.plot([x[b]], [_nan(steps[b]["mean"])], "r*", ms=14, label="best step")
    ax.set_xlabel("step along the path (0 = the starting point)")
    ax.set_ylabel(tgt["response"])
    ax.set_title(f"Steepest {'ascent' if path_d['direction'] > 0 else 'descent'}, {group} group")
    ax.legend(fontsize=8)
    return _save(fig, path)


def _surface(bbd):
    from demcal.analysis import ResponseSurface

    y = np.array(_nan(bbd["response"]), dtype=float)
    ok = np.isfinite(y)
    return ResponseSurface(terms=bbd["used_terms"]).fit(
        np.array(bbd["coded"])[ok], y[ok], bbd["factors"]
    )


def fig_contours(result, bbd, inv, path):
    plt = _plt()
    surf = _surface(bbd)
    k = len(bbd["factors"])
    tgt = result["study"]["target"]["mean"]
    x0 = np.array(inv["chosen_coded"]) if inv else np.zeros(k)
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)][:3] if k >= 2 else []
    ridge = np.array(inv["ridge"]) if inv and inv.get("ridge") else np.empty((0, k))
    if not pairs:  # one factor: the curve
        fig, ax = plt.subplots(figsize=(5, 3.5))
        g = np.linspace(-1, 1, 101)[:, None]
        ax.plot(g[:, 0], surf.predict(g))
        ax.axhline(tgt, color="tab:green")
        ax.plot(np.array(bbd["coded"])[:, 0], _nan(bbd["response"]), "k.")
        ax.set_xlabel(_label(result, bbd["factors"][0]) + " (coded)")
        return _save(fig, path)
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.6 * len(pairs), 4.0), squeeze=False)
    g = np.linspace(-1, 1, 61)
    for ax, (i, j) in zip(axes[0], pairs, strict=True):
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
        if len(ridge):
            ax.plot(ridge[:, i], ridge[:, j], ".", color="white", ms=2, alpha=0.5)
        ax.plot([x0[i]], [x0[j]], "r*", ms=14)
        if inv and inv.get("reference"):
            ref = inv["reference"]
            ax.plot([np.clip(ref[i], -1, 1)], [np.clip(ref[j], -1, 1)], "ws", ms=7,
                    markeredgecolor="k")
        ax.set_xlabel(_label(result, bbd["factors"][i]) + " (coded)")
        ax.set_ylabel(_label(result, bbd["factors"][j]) + " (coded)")
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
    fig.suptitle(f"Response surface ({bbd['used']} model), other factors at the chosen "
                 f"solution; red line: {tgt:g}; white dots: solution ridge; star: chosen; "
                 "square: bench values (clipped to the box)", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def fig_validation(result, plate, v, path):
    plt = _plt()
    tgt = {**result["study"]["target"],  # the measurement this plate's sample is tested on
           **{k: v[f"ref_{k}"] for k in ("mean", "sd", "n") if v.get(f"ref_{k}") is not None}}
    fig, ax = plt.subplots(figsize=(5, 3.4))
    s = v["sample"]
    ax.axhspan(tgt["mean"] - tgt["sd"], tgt["mean"] + tgt["sd"], color="tab:green", alpha=0.25,
               label=f"measured {tgt['mean']:g} +/- {tgt['sd']:g} (n={tgt['n']})")
    if v.get("tost"):
        m = v["tost"]["margin"]
        ax.axhline(tgt["mean"] - m, color="tab:green", ls=":", label=f"equivalence +/- {m:g}")
        ax.axhline(tgt["mean"] + m, color="tab:green", ls=":")
    ax.plot(range(1, len(s) + 1), s, "o", ms=8, label="simulated replicates")
    ax.axhline(float(np.mean(s)), color="tab:blue", ls="--", label="simulated mean")
    ax.set_xticks(range(1, len(s) + 1))
    ax.set_xlabel("validation replicate")
    ax.set_ylabel(tgt["response"])
    ax.set_title(f"Validation on {plate}")
    ax.legend(fontsize=7)
    return _save(fig, path)


# ----------------------------------------------------------------------------- text
def _md_table(head, rows):
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _html_table(head, rows):
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in head)
    b = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>"


def _g(v, fmt=".4g"):
    return "" if v is None else format(v, fmt)


def build_sections(result, figdir: Path):
    """A list of (kind, payload) blocks both writers render: h2/p/table/fig/pre."""
    st = result["study"]
    tgt = st["target"]
    pre = result["preset"]
    runs = result["runs"]
    S = []
    S.append(("h1", f"demcal calibration report: {st['title']}"))
    if pre["name"] == "quick":
        lab = pre.get("label", "")
        S.append(("banner", lab if lab.startswith("QUICK PRESET") else f"QUICK PRESET. {lab}"))
    elif pre.get("label"):
        S.append(("p", pre["label"]))
    S.append(("h2", "Study"))
    S.append(("table", (["item", "value"], [
        ["study", st["name"]],
        ["particle", st["particle"]],
        ["virtual test", f"{st['virtual_test']['name']} ({st['virtual_test']['n_grains']} "
                         f"grains, {st['particle']} shear modulus "
                         f"{_g(st['virtual_test'].get('shear_modulus'), '.3g') or 'default'} Pa, "
                         f"options {st['virtual_test'].get('options') or {}})"],
        ["target", f"{tgt['response']} = {tgt['mean']:g} +/- {tgt['sd']:g} (n = {tgt['n']})"],
        ["preset", pre["name"]],
        ["route", {"bayes": "sequential Bayesian (--method bayes)"}.get(
            result.get("method"), "Plackett-Burman, steepest ascent, Box-Behnken (--method pb)")],
        ["replicates per design point", st["replicates"]],
        ["significance level", st["alpha"]],
        ["engine", result["engine_version"]],
        ["executor", f"{result['executor']['name']} x {result['executor']['workers']}"],
        ["simulations", f"{runs['total']} used: {runs['computed']} computed in this invocation, "
                        f"{runs['reused']} reused from the store"],
        ["wall time of this invocation", f"{result['wall_s']:.1f} s"],
    ])))
    S.append(("h2", "Calibrated parameters"))
    S.append(("table", (["pair", *PROPS, "bench (sf, e, rf)", "chosen by"], [
        [r["pair"], *(f"{r[p]:.4g}" for p in PROPS),
         ", ".join(f"{r[p + '_bench']:.4g}" for p in PROPS),
         "; ".join(sorted({r[p + "_source"] for p in PROPS}))]
        for r in result["calibrated"]
    ])))
    S.append(("h2", "Decisions"))
    S.append(("table", (["stage", "decision", "why"], [
        [d["stage"], d["what"], d["why"]] for d in result["decisions"]
    ])))
    if result.get("method") == "bayes":
        from .bayes_report import bayes_sections

        S += bayes_sections(result)
    if result.get("screening"):
        S.append(("h2", "Screening (Plackett-Burman)"))
    for group, scr in (result.get("screening") or {}).items():
        S.append(("h3", f"{group} group (plate: {scr['plate']})"))
        a = scr["anova"]
        S.append(("table", (["factor", "effect", "coef", "sum_sq", "F", "p", "carried on"], [
            [_label(result, r["factor"]), _g(r["effect"]), _g(r["coef"]), _g(r["sum_sq"]),
             _g(r["F"]), _g(r["p"], ".3g"), "yes" if r["factor"] in scr["significant"] else ""]
            for r in a["factors"]
        ])))
        S.append(("p", f"R2 = {_g(a['r2'], '.3f')}, model p = {_g(a['p'], '.3g')}, error df "
                       f"= {a['resid']['df']}; selection: {scr['selection']}."))
        S.append(("fig", (f"pareto_{group}", fig_pareto, (result, group, scr))))
    if result.get("steepest_ascent"):
        S.append(("h2", "Steepest ascent"))
    for group, p in (result.get("steepest_ascent") or {}).items():
        S.append(("h3", f"{group} group"))
        if not p.get("steps"):
            S.append(("p", "No path was walked (see the decisions)."))
            continue
        S.append(("table", (["step", *p["keys"], "replicates", "mean", "deviation"], [
            [s["step"], *(f"{s['values'][k]:.4g}" for k in p["keys"]),
             ", ".join(_g(v, ".2f") for v in s["replicates"]), _g(s["mean"], ".3f"),
             "" if s["mean"] is None else f"{s['mean'] - tgt['mean']:+.3f}"]
            for s in p["steps"]
        ])))
        S.append(("fig", (f"path_{group}", fig_path, (result, group, p))))
    bbd = result.get("box_behnken")
    inv = result.get("inverse_solve")
    if bbd:
        S.append(("h2", f"Response surface ({bbd['kind']})"))
        S.append(("table", (["run", *bbd["keys"], "response"], [
            [j + 1, *(f"{v:.4g}" for v in row), _g(y, ".3f") or "not measurable"]
            for j, (row, y) in enumerate(zip(bbd["natural"], bbd["response"], strict=True))
        ])))
        for which in ("full", "reduced"):
            m = bbd[which]
            S.append(("h3", f"{which} model: R2 = {_g(m['r2'], '.3f')}, adj R2 = "
                            f"{_g(m['adj_r2'], '.3f')}, pred R2 = {_g(m['pred_r2'], '.3f')}, "
                            f"F = {_g(m['F'], '.3g')}, p = {_g(m['p'], '.3g')}"))
            S.append(("table", (["term", "coef", "std_err", "t", "p", "sum_sq", "F"], [
                [t["term"], _g(t["coef"]), _g(t["std_err"]), _g(t["t"], ".3g"),
                 _g(t["p"], ".3g"), _g(t["sum_sq"]), _g(t["F"], ".3g")] for t in m["terms"]
            ])))
            if m.get("lack_of_fit"):
                lof = m["lack_of_fit"]
                S.append(("p", f"lack of fit: F = {_g(lof.get('F'), '.3g')}, p = "
                               f"{_g(lof.get('p'), '.3g')}"))
        S.append(("fig", ("contours", fig_contours, (result, bbd, inv))))
    if inv:
        S.append(("h2", "Inverse solve"))
        rows = [["chosen (" + inv["choice"] + ")", *(f"{inv['chosen'][k]:.4g}"
                                                     for k in inv["keys"]),
                 f"{inv['predicted']:.3f}"]]
        if inv.get("nearest_natural"):
            rows.append(["nearest to bench", *(f"{inv['nearest_natural'][k]:.4g}"
                                               for k in inv["keys"]),
                         _g(inv.get("nearest_response"), ".3f")])
        if inv.get("mean_random_natural"):
            rows.append([f"mean of {inv['n_random']} random solutions",
                         *(f"{inv['mean_random_natural'][k]:.4g}" for k in inv["keys"]),
                         _g(inv.get("mean_random_response"), ".3f")])
        S.append(("table", (["solution", *inv["keys"], "predicted"], rows)))
        S.append(("p", f"{inv['n_ridge_points']} ridge points inside the design box; "
                       f"reachable range {inv['reachable_range'][0]:.3f} to "
                       f"{inv['reachable_range'][1]:.3f}; extrapolated: "
                       f"{'YES - not to be trusted' if inv['extrapolated'] else 'no'}."))
    S.append(("h2", "Validation"))
    for plate, v in (result.get("validation") or {}).items():
        one, w, t = v["one_sample"], v["welch"], v.get("tost")
        S.append(("h3", f"{plate} plate"))
        S.append(("table", (["test", "statistic", "df", "p"], [
            ["one-sample t", _g(one["t"], ".3f"), _g(one["df"], ".3g"), _g(one["p"], ".3g")],
            ["Welch (vs measured mean/SD/n)", _g(w["t"], ".3f"), _g(w["df"], ".3g"),
             _g(w["p"], ".3g")],
            *([[f"TOST +/- {t['margin']:g}", f"{t['t_lower']:.3f} / {t['t_upper']:.3f}",
                _g(t["df"], ".3g"), _g(t["p"], ".3g")]] if t else []),
            *([[f"Welch TOST +/- {tw['margin']:g} (measurement uncertainty counts)",
                f"{tw['t_lower']:.3f} / {tw['t_upper']:.3f}", _g(tw["df"], ".3g"),
                _g(tw["p"], ".3g")]] if (tw := v.get("tost_welch")) else []),
        ])))
        S.append(("p", "Replicates: " + ", ".join(f"{x:.3f}" for x in v["sample"])
                  + ". " + v["verdict"]))
        S.append(("fig", (f"validation_{plate}", fig_validation, (result, plate, v))))
        pics = [p for p in v.get("pictures", []) if Path(p).is_file()]
        if pics:
            S.append(("img", ("pile", Path(pics[0]))))
        else:
            S.append(("p", "The virtual test provided no picture of the pile."))
    if result.get("routes"):
        from .routes import route_sections

        S += route_sections(result)
    return S


def write_report(result: dict, out: str | Path) -> dict[str, Path]:
    """Write ``report.html`` (self-contained) and ``report.md`` (+ ``figures/``)."""
    out = Path(out)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    md, body = [], []
    for kind, payload in build_sections(result, figdir):
        if kind in ("h1", "h2", "h3"):
            n = int(kind[1])
            md.append("#" * n + " " + payload)
            body.append(f"<{kind}>{html.escape(payload)}</{kind}>")
        elif kind == "banner":
            md.append(f"> **{payload}**")
            body.append(f'<p class="banner">{html.escape(payload)}</p>')
        elif kind == "p":
            md.append(payload)
            body.append(f"<p>{html.escape(payload)}</p>")
        elif kind == "table":
            md.append(_md_table(*payload))
            body.append(_html_table(*payload))
        elif kind == "fig":
            name, fn, args = payload
            try:
                data = fn(*args, figdir / f"{name}.png")
            except Exception as exc:  # a figure must never sink the report
                md.append(f"(figure {name} could not be drawn: {exc})")
                body.append(f"<p>(figure {html.escape(name)} could not be drawn: "
                            f"{html.escape(str(exc))})</p>")
                continue
            md.append(f"![{name}](figures/{name}.png)")
            body.append(f'<img alt="{name}" src="data:image/png;base64,'
                        f'{base64.b64encode(data).decode()}">')
        elif kind == "img":
            name, src = payload
            data = src.read_bytes()
            atomic_write(figdir / f"{name}.png", data)
            md.append(f"![{name}](figures/{name}.png)")
            body.append(f'<img alt="{name}" src="data:image/png;base64,'
                        f'{base64.b64encode(data).decode()}">')
        md.append("")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;"
             "padding:2px 6px;font-size:90%}th{background:#eee}img{max-width:100%}"
             ".banner{background:#ffd54f;padding:.6em;font-weight:bold;font-size:120%}")
    title = html.escape(result["study"]["title"])
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{title}</title>"
           f"<style>{style}</style></head><body>{''.join(body)}</body></html>")
    ph, pm = out / "report.html", out / "report.md"
    atomic_write(ph, doc)
    atomic_write(pm, "\n".join(md))
    return {"html": ph, "markdown": pm}
