"""Reading run tables (CSV) with checks that name the bad column, row and cell."""

from __future__ import annotations

import numpy as np

from demcal.errors import InputError


def parse_list(text, field, kind=str):
    """``"a,b,c"`` -> list; numbers checked when ``kind`` is float/int."""
    items = [t.strip() for t in str(text).split(",") if t.strip() != ""]
    if not items:
        raise InputError(field, "expected a comma-separated list")
    if kind is str:
        return items
    try:
        return [kind(t) for t in items]
    except ValueError:
        raise InputError(field, f"expected comma-separated numbers, got {text!r}") from None


def read_runs(path, factors, response):
    """Read a CSV of runs; return ``(X (n, k), y (n,))`` as float64.

    Raises InputError naming a missing file, a missing column (listing those present),
    an empty or non-numeric cell (with its row number, 1-based after the header).
    """
    import pandas as pd

    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False)
    except FileNotFoundError:
        raise InputError("FILE", f"no such file: {path}") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError("FILE", f"cannot read {path} as CSV: {exc}") from None
    df.columns = [c.strip() for c in df.columns]
    if len(set(factors)) != len(factors):
        raise InputError("--factors", "factor names must be unique")
    if response in factors:
        raise InputError("--response", f"{response!r} is also listed as a factor")
    cols = list(factors) + [response]
    for c in cols:
        if c not in df.columns:
            raise InputError(c, f"no column {c!r} in {path}; columns are: {', '.join(df.columns)}")
    if len(df) == 0:
        raise InputError("FILE", f"{path} has no runs")
    out = {}
    for c in cols:
        vals = np.empty(len(df))
        for i, cell in enumerate(df[c]):
            try:
                vals[i] = float(cell)
            except ValueError:
                raise InputError(c, f"non-numeric value {cell!r} in row {i + 1}") from None
            if not np.isfinite(vals[i]):
                raise InputError(c, f"non-finite value {cell!r} in row {i + 1}")
        out[c] = vals
    X = np.column_stack([out[f] for f in factors])
    return X, out[response]
