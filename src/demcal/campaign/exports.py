"""Exports of a calibrated parameter set: CSV/JSON, an EDEM-style table, a LIGGGHTS snippet.

All take the campaign result (``Campaign.run()``'s dict, or the ``result.json`` it is
written to). The LIGGGHTS snippet follows ``fix property/global`` syntax: per-type
properties are ``peratomtype`` lists in material-type order; pair properties are
``peratomtypepair N`` matrices, row by row (``m11 m12 ... m1N m21 ...``), symmetric.
Pairs the calibration does not concern (wall against wall) never come into contact in
a grain simulation; they are filled with placeholders and say so.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from .files import atomic_open, atomic_write

PROPS = ("static_friction", "restitution", "rolling_friction")
PLACEHOLDER = {"restitution": 0.5, "static_friction": 0.5, "rolling_friction": 0.0}


def _materials(result: dict) -> tuple[list[str], dict]:
    st = result["study"]
    particle = st["particle"]["name"] if isinstance(st["particle"], dict) else st["particle"]
    mats = dict(st.get("materials_measured", st["materials"]))
    sm = st["virtual_test"].get("shear_modulus")
    order = [particle] + [m for m in mats if m != particle]
    out = {}
    for m in order:
        d = dict(mats[m])
        if m == particle and sm:
            d["shear_modulus_measured"] = d["shear_modulus"]
            d["shear_modulus"] = sm
        d["youngs_modulus"] = 2.0 * d["shear_modulus"] * (1.0 + d["poisson_ratio"])
        out[m] = d
    return order, out


def _pair_table(result: dict) -> dict[tuple[str, str], dict]:
    tab = {}
    for row in result["calibrated"]:
        a, b = row["pair"].split("-")
        tab[(a, b)] = tab[(b, a)] = {p: row[p] for p in PROPS}
    return tab


def write_calibrated_csv(result: dict, path: Path) -> Path:
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["pair", *PROPS, *(f"{p}_bench" for p in PROPS),
                    *(f"{p}_source" for p in PROPS),
                    *(f"{p}_outside_range" for p in PROPS)])
        for r in result["calibrated"]:
            w.writerow([r["pair"], *(f"{r[p]:.6g}" for p in PROPS),
                        *(f"{r[p + '_bench']:.6g}" for p in PROPS),
                        *(r[p + "_source"] for p in PROPS),
                        *("yes" if r.get(p + "_outside_range") else "" for p in PROPS)])
    return path


def write_calibrated_json(result: dict, path: Path) -> Path:
    atomic_write(path, json.dumps(summary(result), indent=1))
    return path


def summary(result: dict) -> dict:
    """The final parameter table and the validation result (what ``--json`` prints)."""
    val = {
        plate: {k: v.get(k) for k in ("sample", "ref_mean", "ref_sd", "ref_n", "alpha",
                                      "one_sample", "welch", "tost", "tost_welch", "verdict")}
        for plate, v in (result.get("validation") or {}).items()
    }
    out = {
        "study": result["study"]["name"],
        "method": result.get("method", "pb"),
        "preset": result["preset"]["name"],
        "preset_label": result["preset"].get("label", ""),
        "parameters": {
            r["pair"]: {p: r[p] for p in PROPS} for r in result["calibrated"]
        },
        "table": result["calibrated"],
        "validation": val,
        "runs": result["runs"],
        "wall_s": result.get("wall_s"),
        "executor": result.get("executor"),
    }
    # where the target would be when a route did not reach it (demcal.campaign.reach)
    reach = ((result.get("bayes") or {}).get("reach")
             or (result.get("inverse_solve") or {}).get("reach"))
    if reach:
        out["reach"] = reach
    if result.get("bayes"):  # the Bayesian route: its chosen point, stop and posterior
        b = result["bayes"]
        out["bayes"] = {"chosen": b["chosen"], "stop": b["stop"],
                        "simulations": b["simulations"],
                        "posterior": {k: b["posterior"][k] for k in ("ess", "pool", "summary")}}
    return out


def write_edem(result: dict, out: Path) -> list[Path]:
    """EDEM-style material table and interaction table (CSV each, plus one Markdown)."""
    order, mats = _materials(result)
    pairs = _pair_table(result)
    pm = out / "edem_materials.csv"
    with atomic_open(pm, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["material", "poisson_ratio", "shear_modulus_pa", "density_kg_m3"])
        for m in order:
            d = mats[m]
            w.writerow([m, d["poisson_ratio"], f"{d['shear_modulus']:.4g}", d["density"]])
    pi = out / "edem_interactions.csv"
    rows = []
    particle = order[0]
    for m in order:
        if (particle, m) in pairs:
            rows.append((particle, m, pairs[(particle, m)]))
    with atomic_open(pi, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["material_1", "material_2", "coefficient_of_restitution",
                    "coefficient_of_static_friction", "coefficient_of_rolling_friction"])
        for a, b, d in rows:
            w.writerow([a, b, f"{d['restitution']:.4g}", f"{d['static_friction']:.4g}",
                        f"{d['rolling_friction']:.4g}"])
    md = out / "edem_table.md"
    lines = ["# EDEM material and interaction table", "",
             "| material | Poisson's ratio | shear modulus [Pa] | density [kg/m3] |",
             "|---|---|---|---|"]
    for m in order:
        d = mats[m]
        note = ""
        if "shear_modulus_measured" in d:
            note = f" (simulation value; measured {d['shear_modulus_measured']:.3g})"
        lines.append(f"| {m} | {d['poisson_ratio']:g} | {d['shear_modulus']:.3g}{note} | "
                     f"{d['density']:g} |")
    lines += ["", "| interaction | restitution | static friction | rolling friction |",
              "|---|---|---|---|"]
    for a, b, d in rows:
        lines.append(f"| {a}-{b} | {d['restitution']:.4g} | {d['static_friction']:.4g} | "
                     f"{d['rolling_friction']:.4g} |")
    atomic_write(md, "\n".join(lines) + "\n")
    return [pm, pi, md]


def liggghts_snippet(result: dict) -> str:
    order, mats = _materials(result)
    pairs = _pair_table(result)
    n = len(order)
    lines = [
        f"# demcal calibration of study {result['study']['name']!r} "
        f"(preset {result['preset']['name']})",
        "# material types: " + ", ".join(f"{i + 1} = {m}" for i, m in enumerate(order)),
        f"# {order[0]} Young's modulus E = 2 G (1 + nu) from the simulation shear modulus",
        "# pairs without a calibrated value (wall-wall) never touch in a grain simulation: "
        "placeholders",
        "fix m1 all property/global youngsModulus peratomtype "
        + " ".join(f"{mats[m]['youngs_modulus']:.4g}" for m in order),
        "fix m2 all property/global poissonsRatio peratomtype "
        + " ".join(f"{mats[m]['poisson_ratio']:g}" for m in order),
    ]
    names = {"restitution": "coefficientRestitution", "static_friction": "coefficientFriction",
             "rolling_friction": "coefficientRollingFriction"}
    for k, (prop, kw) in enumerate(names.items()):
        vals = []
        for a in order:
            for b in order:
                d = pairs.get((a, b))
                vals.append(f"{(d[prop] if d else PLACEHOLDER[prop]):.4g}")
        rows = [" ".join(vals[i * n:(i + 1) * n]) for i in range(n)]
        lines.append(f"fix m{k + 3} all property/global {kw} peratomtypepair {n} &")
        lines += [f"    {r} &" for r in rows[:-1]] + [f"    {rows[-1]}"]
    return "\n".join(lines) + "\n"


def write_liggghts(result: dict, path: Path) -> Path:
    atomic_write(path, liggghts_snippet(result))
    return path


def write_exports(result: dict, out: str | Path) -> dict[str, Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "calibrated_csv": write_calibrated_csv(result, out / "calibrated.csv"),
        "calibrated_json": write_calibrated_json(result, out / "calibrated.json"),
        "liggghts": write_liggghts(result, out / "liggghts_property_global.txt"),
    }
    pm, pi, md = write_edem(result, out)
    paths.update(edem_materials=pm, edem_interactions=pi, edem_markdown=md)
    return paths
