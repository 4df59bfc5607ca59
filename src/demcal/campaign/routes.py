"""Routes compared: what each calibration route cost and what its validation found.

Each invocation of ``demcal calibrate`` leaves its summary (``exports.summary``: method,
runs, wall time, validation) in the store's ``invocations`` table. When a store holds
finished invocations of more than one route for the same study and preset, the latest
of each is compared in the report: simulations (computed and reused), wall time, and
per plate the validation mean, the one-sample t-test p, TOST p and whether
equivalence within the margin was shown.
"""

from __future__ import annotations

import json


def _row(s: dict) -> dict:
    val = {}
    for name, v in (s.get("validation") or {}).items():
        one, tost = v.get("one_sample") or {}, v.get("tost") or {}
        val[name] = {"mean": one.get("mean"), "n": one.get("n"), "t_p": one.get("p"),
                     "tost_p": tost.get("p"), "equivalent": tost.get("equivalent")}
    runs = s.get("runs") or {}
    return {"method": s.get("method", "pb"), "simulations": runs.get("total"),
            "computed": runs.get("computed"), "reused": runs.get("reused"),
            "wall_s": s.get("wall_s"), "validation": val,
            "parameters": s.get("parameters")}


def compare_routes(store, study: str, preset: str, current: dict | None = None) -> list | None:
    """The latest finished invocation of each route for ``study``/``preset`` (``current``,
    this invocation's summary, replaces its route's entry); None when only one route ran.
    """
    rows = store.con.execute(
        "SELECT summary FROM invocations WHERE status = 'done' AND study = ? AND preset = ? "
        "AND summary IS NOT NULL ORDER BY id", (study, preset)).fetchall()
    latest: dict[str, dict] = {}
    for (text,) in rows:
        try:
            s = json.loads(text)
        except ValueError:
            continue
        latest[s.get("method", "pb")] = s  # summaries written before routes existed: pb
    if current is not None:
        latest[current.get("method", "pb")] = current
    if len(latest) < 2:
        return None
    return [_row(latest[m]) for m in sorted(latest, key=lambda m: (m != "pb", m))]


def route_sections(routes: list) -> list:
    """Report blocks (:mod:`demcal.campaign.render`) comparing the routes (``routes``: what
    :func:`compare_routes` returned)."""
    names = {"pb": "Plackett-Burman route (--method pb)",
             "bayes": "sequential Bayesian route (--method bayes)"}
    rows = []
    for r in routes:
        for name, v in (r["validation"] or {}).items():
            rows.append([names.get(r["method"], r["method"]), r["simulations"],
                         f"{r['computed']} / {r['reused']}",
                         "" if r["wall_s"] is None else f"{r['wall_s']:.1f}", name,
                         "" if v["mean"] is None else f"{v['mean']:.3f}",
                         "" if v["t_p"] is None else f"{v['t_p']:.3g}",
                         "" if v["tost_p"] is None else f"{v['tost_p']:.3g}",
                         {True: "yes", False: "no"}.get(v["equivalent"], "")])
    return [("h2", "Routes compared (the latest finished run of each in this store)"),
            ("table", (["route", "simulations", "computed / reused", "wall s", "validation",
                        "mean", "t-test p", "TOST p", "equivalent"], rows)),
            ("p", "Simulations are those the route used, whether computed in its invocation "
                  "or reused from the store; the wall time is that of its last invocation.")]
