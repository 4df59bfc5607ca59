"""Render a :class:`~demcal.study.reproduce.StudyReproduction` as Markdown and HTML.

Figures are drawn with matplotlib's Agg backend, imported only here and only when
figures are requested; the HTML embeds them as base64 PNG, the Markdown links PNG
files written beside it.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path


def _figure_png(kind, data):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from scipy import stats

    fig, ax = plt.subplots(figsize=(6.0, 3.6), dpi=100)
    if kind == "pareto":
        t = np.abs(np.asarray(data["t"]))
        order = np.argsort(t)
        ax.barh(np.array(data["factors"])[order], t[order], color="tab:blue")
        ax.axvline(stats.t.ppf(0.975, data["df"]), color="tab:red", ls="--", label="t crit (5 %)")
        ax.set_xlabel("|t| of the main effect")
        ax.legend(loc="lower right")
    elif kind == "path":
        n = np.arange(1, len(data["angle"]) + 1)
        ax.plot(n, data["angle"], "o-", label="simulated")
        ax.plot(n, data["pred"], "s:", label="PB first-order prediction")
        ax.axhline(data["target"], color="tab:green", label=f"measured {data['target']:.2f}")
        ax.axhline(data["inferred"], color="tab:red", ls="--",
                   label=f"target implied by the printed errors {data['inferred']:.2f}")
        ax.set_xlabel("step")
        ax.set_ylabel("angle of repose [deg]")
        ax.legend(fontsize=7)
    elif kind == "rubber":
        x = np.asarray(data["x"])
        reps = np.asarray(data["reps"])
        for j in range(reps.shape[1]):
            ax.plot(x, reps[:, j], ".", color="0.6")
        ax.errorbar(x, reps.mean(1), reps.std(1, ddof=1), fmt="o", capsize=3, label="recomputed")
        ax.errorbar(x + 0.0015, data["mean_pub"], data["sd_pub"], fmt="x", capsize=3,
                    label="published")
        ax.axhline(data["target"], color="tab:green", label="measured")
        ax.set_xlabel("wheat-wheat rolling friction x6")
        ax.set_ylabel("angle of repose [deg]")
        ax.legend(fontsize=7)
    elif kind == "bbd":
        y = np.asarray(data["y"])
        ax.plot(y, data["fit"], "o", label="full model")
        ax.plot(y, data["fit_red"], "x", label="reduced model")
        lo, hi = y.min() - 0.5, y.max() + 0.5
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
        ax.set_xlabel("observed [deg]")
        ax.set_ylabel("predicted [deg]")
        ax.legend(fontsize=7)
    elif kind == "ridge":
        r = np.asarray(data["ridge"]).reshape(-1, 3)
        sc = ax.scatter(r[:, 0], r[:, 2], c=r[:, 1], s=6, cmap="viridis", vmin=-1, vmax=1)
        fig.colorbar(sc, ax=ax, label="B (coded x2)")
        if data["nearest"]:
            ax.plot(data["nearest"][0], data["nearest"][2], "r*", ms=12, label="nearest bench")
        if data["mean"]:
            ax.plot(data["mean"][0], data["mean"][2], "kP", ms=9, label="mean of 1000")
        ax.plot(0, 0, "ks", mfc="none", label="bench values")
        ax.set_xlim(-1.05, 1.05)
        ax.set_ylim(-1.05, 1.05)
        ax.set_xlabel("A (coded x1)")
        ax.set_ylabel("C (coded x3)")
        ax.legend(fontsize=7)
    elif kind == "validation":
        m, sd = data["mean"], data["sd"]
        ax.axhspan(m - sd, m + sd, color="tab:green", alpha=0.2, label="measured mean +- SD")
        ax.axhline(m, color="tab:green")
        ax.plot(range(1, len(data["sim"]) + 1), data["sim"], "o", label="simulated")
        ax.set_xlabel("simulation")
        ax.set_ylabel("angle of repose [deg]")
        ax.legend(fontsize=7)
    elif kind == "edem":
        marks = {"06": ("o", "tab:blue"), "08": ("s", "tab:orange"), "14": ("^", "tab:green")}
        allv = []
        for t in data["tables"]:
            xs = [q["study_deg"] for q in t["points"]]
            ys = [q["demcal_deg"] for q in t["points"]]
            es = [0.0 if q["sd_deg"] != q["sd_deg"] else q["sd_deg"] for q in t["points"]]
            allv += xs + ys
            m, c = marks.get(t["table"], ("o", None))
            ax.errorbar(xs, ys, yerr=es, fmt=m, color=c, ms=4, capsize=2,
                        label=f"table {t['table']}: offset {t['offset_deg']:+.1f}, "
                              f"r {t['r']:.2f}")
        lo, hi = min(allv) - 1, max(allv) + 1
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax.set_xlabel("study's EDEM angle [deg]")
        ax.set_ylabel("demcal's angle [deg]")
        ax.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _md_cell(v):
    return str(v).replace("|", "\\|").replace("\n", " ")


def _check_rows(checks):
    rows = []
    for c in checks:
        rec = c.recomputed
        if isinstance(rec, float) and math.isfinite(rec):
            rec = f"{rec:.4g}"
        rows.append([c.section, c.quantity, c.published, rec, c.note])
    return rows


def render(result, out_dir, figures=True):
    """Write ``report.md`` (+ ``figures/*.png``) and ``report.html`` into ``out_dir``.

    Returns the dict of written paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md, ht = [], []
    title = "The 2025 wheat study, recomputed from its raw runs"
    md.append(f"# {title}\n")
    ht.append(f"<h1>{html.escape(title)}</h1>")
    intro = ("Every derived figure below is recomputed by demcal from the raw runs shipped in "
             "demcal/data/study2025 (transcribed from the study; see shared/paper). Where the "
             "data files give a published value it stands beside the recomputed one. "
             "Agreement means a difference within the published rounding.")
    md.append(intro + "\n")
    ht.append(f"<p>{html.escape(intro)}</p>")
    dis = result.disagreements
    n_cmp = sum(c.agree is not None for c in result.checks)
    head = f"Disagreements ({len(dis)} of {n_cmp} compared figures and claims)"
    md.append(f"## {head}\n")
    ht.append(f"<h2>{html.escape(head)}</h2>")
    hdr = ["section", "quantity", "published", "recomputed", "note"]
    rows = _check_rows(dis)
    md += _md_table(hdr, rows)
    ht.append(_html_table(hdr, rows))
    fnd = result.findings
    if fnd:
        head = f"Other findings ({len(fnd)}; nothing published to compare with)"
        md.append(f"## {head}\n")
        ht.append(f"<h2>{html.escape(head)}</h2>")
        hdr_f = ["section", "quantity", "recomputed", "note"]
        rows_f = [[r[0], r[1], r[3], r[4]] for r in _check_rows(fnd)]
        md += _md_table(hdr_f, rows_f)
        ht.append(_html_table(hdr_f, rows_f))
    fig_dir = out / "figures"
    n_fig = 0
    for b in result.blocks:
        if b[0] == "h":
            md.append(f"{'#' * b[1]} {b[2]}\n")
            ht.append(f"<h{b[1]}>{html.escape(b[2])}</h{b[1]}>")
        elif b[0] == "p":
            md.append(b[1] + "\n")
            ht.append(f"<p>{html.escape(b[1])}</p>")
        elif b[0] == "table":
            if b[1]:
                md.append(f"*{b[1]}*\n")
            md += _md_table(b[2], b[3])
            ht.append(_html_table(b[2], b[3]))
        elif b[0] == "fig" and figures:
            png = _figure_png(b[1], b[2])
            n_fig += 1
            fig_dir.mkdir(exist_ok=True)
            name = f"fig{n_fig:02d}_{b[1]}.png"
            (fig_dir / name).write_bytes(png)
            md.append(f"![{b[3]}](figures/{name})\n\n*{b[3]}*\n")
            enc = base64.b64encode(png).decode("ascii")
            ht.append(f'<figure><img alt="{html.escape(b[3])}" src="data:image/png;base64,{enc}">'
                      f"<figcaption>{html.escape(b[3])}</figcaption></figure>")
    md.append("## All checks\n")
    ht.append("<h2>All checks</h2>")
    hdr2 = ["section", "quantity", "published", "recomputed", "verdict"]
    rows2 = [[c.section, c.quantity, "-" if c.published is None else c.published,
              (f"{c.recomputed:.4g}" if isinstance(c.recomputed, float) else c.recomputed),
              {True: "agrees", False: "DISAGREES", None: "(not published)"}[c.agree]]
             for c in result.checks]
    md += _md_table(hdr2, rows2)
    ht.append(_html_table(hdr2, rows2))
    style = ("body{font-family:sans-serif;max-width:60em;margin:auto;padding:1em}"
             "table{border-collapse:collapse;margin:0.5em 0 1em}td,th{border:1px solid #bbb;"
             "padding:2px 6px;font-size:90%}th{background:#eee}img{max-width:100%}")
    (out / "report.md").write_text("\n".join(md), encoding="utf-8")
    (out / "report.html").write_text(
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body>" + "\n".join(ht) + "</body></html>",
        encoding="utf-8")
    return {"markdown": str(out / "report.md"), "html": str(out / "report.html"),
            "figures": n_fig}


def _md_table(headers, rows):
    lines = ["| " + " | ".join(_md_cell(h) for h in headers) + " |",
             "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(_md_cell(v) for v in r) + " |" for r in rows]
    return ["\n".join(lines) + "\n"]


def _html_table(headers, rows):
    h = "".join(f"<th>{html.escape(str(x))}</th>" for x in headers)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in r) + "</tr>"
                   for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"
