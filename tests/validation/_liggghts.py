"""Loads the LIGGGHTS driver for the validation tier's cross-checks."""

import importlib.util
from pathlib import Path

_DRIVER = Path(__file__).resolve().parents[2] / "benchmarks" / "liggghts" / "run_liggghts.py"


def load_liggghts_driver():
    """Import ``benchmarks/liggghts/run_liggghts.py`` (not a package) as a module."""
    spec = importlib.util.spec_from_file_location("run_liggghts", _DRIVER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
