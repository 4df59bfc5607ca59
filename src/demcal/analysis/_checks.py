"""Input checks shared by the estimators: every message names the offending field."""

from __future__ import annotations

import numpy as np

from demcal.errors import InputError


def check_xy(X, y, names=None):
    """Return ``(X (n, k) float64, y (n,) float64, names list[str])`` or raise InputError.

    ``X`` may be a DataFrame; its column names are used when ``names`` is None.
    """
    if names is None and hasattr(X, "columns"):
        names = [str(c) for c in X.columns]
    try:
        X = np.asarray(X, dtype=float)
    except (TypeError, ValueError):
        raise InputError("X", "factor settings must be numbers") from None
    if X.ndim == 1:
        X = X[:, None]
    if X.ndim != 2 or X.shape[1] == 0:
        raise InputError("X", f"expected a 2-D array (runs x factors), got shape {X.shape}")
    try:
        y = np.asarray(y, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError("y", "responses must be numbers") from None
    if y.shape[0] != X.shape[0]:
        raise InputError("y", f"{y.shape[0]} responses for {X.shape[0]} runs")
    k = X.shape[1]
    names = [f"x{i + 1}" for i in range(k)] if names is None else [str(n) for n in names]
    if len(names) != k:
        raise InputError("names", f"{len(names)} names for {k} factor columns")
    if len(set(names)) != k:
        raise InputError("names", "factor names must be unique")
    for j, name in enumerate(names):
        bad = ~np.isfinite(X[:, j])
        if bad.any():
            raise InputError(name, f"non-finite value in run {int(np.argmax(bad)) + 1}")
        if np.unique(X[:, j]).size < 2:
            raise InputError(name, "factor has a single level; it cannot be estimated")
    bad = ~np.isfinite(y)
    if bad.any():
        raise InputError("response", f"non-finite value in run {int(np.argmax(bad)) + 1}")
    if np.ptp(y) == 0:
        raise InputError("response", "all responses are equal; there is nothing to fit")
    return X, y, names
