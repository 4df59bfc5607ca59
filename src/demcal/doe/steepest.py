"""Steepest-ascent (or descent) paths from a first-order model.

Montgomery (2013), *Design and Analysis of Experiments*, section 11.2: along the path
of steepest ascent each factor moves in proportion to its first-order coefficient;
in natural units the step of factor ``i`` is ``rate * b_i / max_j |b_j| * h_i``, where
``b`` are coded coefficients and ``h_i`` the half range (natural units per coded unit).
"""

from __future__ import annotations

import numpy as np

from demcal.errors import InputError


def steepest_ascent_path(coefs, center, step, n_steps, sign=+1, *, rate=1.0, start=0, names=None):
    """Points along the path of steepest ascent (``sign=+1``) or descent (``sign=-1``).

    Parameters
    ----------
    coefs : (k,) first-order coefficients in coded units.
    center : (k,) natural-unit origin of the path (the design centre).
    step : (k,) natural units per coded unit of each factor (the half ranges ``h``).
    n_steps : number of points returned.
    rate : coded distance the factor with the largest ``|b|`` moves per step.
    start : index of the first point (0 = the centre itself, 1 = one step out).

    Returns
    -------
    pandas.DataFrame, ``n_steps`` rows: ``step`` and one column per factor (natural
    units). Point ``j`` is ``center + (start + j) * sign * rate * b / max|b| * h``.
    """
    import pandas as pd

    b = np.atleast_1d(np.asarray(coefs, dtype=float))
    c = np.broadcast_to(np.asarray(center, dtype=float), b.shape)
    h = np.broadcast_to(np.asarray(step, dtype=float), b.shape)
    if not np.all(np.isfinite(b)) or np.max(np.abs(b)) == 0:
        raise InputError("coefs", "need finite first-order coefficients, not all zero")
    if int(n_steps) < 1:
        raise InputError("n_steps", "must be >= 1")
    if sign not in (1, -1):
        raise InputError("sign", "must be +1 (ascent) or -1 (descent)")
    delta = sign * float(rate) * b / np.max(np.abs(b)) * h
    idx = np.arange(int(start), int(start) + int(n_steps))
    pts = c + idx[:, None] * delta
    names = list(names) if names is not None else [f"x{i + 1}" for i in range(b.size)]
    df = pd.DataFrame(pts, columns=names)
    df.insert(0, "step", idx)
    return df


def select_step(responses, target) -> int:
    """Index of the response nearest ``target`` (the step that becomes the next centre)."""
    r = np.asarray(responses, dtype=float)
    if r.size == 0 or not np.all(np.isfinite(r)):
        raise InputError("responses", "need at least one finite response")
    return int(np.argmin(np.abs(r - float(target))))


def stop_index(responses, target, tol=None, patience=1):
    """Stop rule on the distance to the target along a path, for sequential walking.

    Given the responses observed so far (in path order), return the index of the step to
    keep once the walk should stop, or None to go on:

    - stop at the first step within ``tol`` of the target (when ``tol`` is given);
    - stop when the distance ``|y - target|`` has grown for ``patience`` consecutive steps
      after its minimum (the path has passed the target); keep the nearest step.
    """
    r = np.asarray(responses, dtype=float)
    if r.size == 0:
        return None
    if not np.all(np.isfinite(r)):
        raise InputError("responses", "responses must be finite")
    if int(patience) < 1:
        raise InputError("patience", "must be >= 1")
    d = np.abs(r - float(target))
    if tol is not None:
        hit = np.flatnonzero(d <= float(tol))
        if hit.size:
            return int(hit[0])
    best = int(np.argmin(d))
    after = d[best + 1:]
    if after.size >= int(patience) and np.all(np.diff(np.r_[d[best], after]) > 0):
        return best
    return None


def walk_path(path, evaluate, target, tol=None, patience=1):
    """Walk a path step by step, calling ``evaluate(row) -> response``, until
    :func:`stop_index` says stop (or the path ends).

    Parameters
    ----------
    path : DataFrame from :func:`steepest_ascent_path` (``step`` column + factors).
    evaluate : callable taking a dict ``{factor: value}`` (natural units).

    Returns ``(responses list, chosen index)``; the chosen index is the nearest step when
    the path ends without a stop.
    """
    responses = []
    factors = [c for c in path.columns if c != "step"]
    for _, row in path.iterrows():
        responses.append(float(evaluate({f: float(row[f]) for f in factors})))
        k = stop_index(responses, target, tol, patience)
        if k is not None:
            return responses, k
    return responses, select_step(responses, target)
