"""The 2025 wheat study's data, shipped with the package (``demcal/data/study2025``).

Facts from the study's paper as transcribed in ``shared/paper`` (see its README): raw
runs, levels and the published derived values (columns ``*_as_published`` and the
coefficients of ``table02_04``). Loaded through ``importlib.resources`` so they work
from an installed wheel.
"""

from __future__ import annotations

import tomllib
from importlib.resources import files

TABLES = {
    "materials": "table01_materials.csv",
    "bench": "table02_04_bench_tests.csv",
    "pb_steel_levels": "table05_pb_steel_levels.csv",
    "pb_steel_runs": "table06_pb_steel_runs.csv",
    "pb_rubber_levels": "table07_pb_rubber_levels.csv",
    "pb_rubber_runs": "table08_pb_rubber_runs.csv",
    "sa_steel": "table11_steepest_ascent_steel.csv",
    "sa_rubber": "table12_steepest_ascent_rubber.csv",
    "bbd_levels": "table13_bbd_levels.csv",
    "bbd_runs": "table14_bbd_runs.csv",
}


def _resource(name):
    return files("demcal") / "data" / "study2025" / name


def load_table(key):
    """One of the study's tables as a DataFrame (``key`` in :data:`TABLES` or a file name)."""
    import pandas as pd

    from demcal.errors import InputError

    name = TABLES.get(key, key)
    res = _resource(name)
    if not res.is_file():
        raise InputError("table", f"unknown study table {key!r}; known: {', '.join(TABLES)}")
    with res.open("r", encoding="utf-8") as fh:
        return pd.read_csv(fh)


def load_grain():
    """``grain_and_repose.toml`` as a dict."""
    with _resource("grain_and_repose.toml").open("rb") as fh:
        return tomllib.load(fh)
