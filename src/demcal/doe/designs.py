"""Experimental designs in coded units, and coding between natural and coded units.

All designs are returned as ``float64`` arrays of shape ``(n_runs, n_factors)`` in
coded units (low = -1, high = +1). Convert with :func:`to_natural`.

References
----------
- R. L. Plackett, J. P. Burman (1946), "The design of optimum multifactorial
  experiments", Biometrika 33(4), 305-325 (generator rows, cyclic construction).
- G. E. P. Box, D. W. Behnken (1960), "Some new three level designs for the study of
  quantitative variables", Technometrics 2(4), 455-475.
- D. C. Montgomery, *Design and Analysis of Experiments*, 8th ed., Wiley 2013,
  ch. 8 (Plackett-Burman), ch. 11 (response surfaces, CCD, Box-Behnken).
"""

from __future__ import annotations

from itertools import combinations, product

import numpy as np

from demcal.errors import InputError

#: Plackett-Burman generator (first) rows, Plackett & Burman (1946), Montgomery Table 8.23.
PB_GENERATORS: dict[int, str] = {
    8: "+++-+--",
    12: "++-+++---+-",
    16: "++++-+-++--+---",
    20: "++--++++-+-+----++-",
    24: "+++++-+-++--++--+-+----",
}

#: Box-Behnken blocks: which factors vary together (the others sit at 0).
#: k = 3, 4, 5: every pair; k = 6: the partially balanced triples of Box & Behnken
#: (1960) Table 1; k = 7: the (7, 3, 1) balanced incomplete block design (Fano plane),
#: isomorphic to Box & Behnken's 7-factor design up to a relabelling of factors.
_BBD_BLOCKS: dict[int, list[tuple[int, ...]]] = {
    6: [(0, 1, 3), (1, 2, 4), (2, 3, 5), (0, 3, 4), (1, 4, 5), (0, 2, 5)],
    7: [(0, 1, 3), (1, 2, 4), (2, 3, 5), (3, 4, 6), (4, 5, 0), (5, 6, 1), (6, 0, 2)],
}


def _as_bounds(low, high):
    low = np.asarray(low, dtype=float)
    high = np.asarray(high, dtype=float)
    if np.any(high <= low):
        raise InputError("levels", "every high level must be greater than its low level")
    return low, high


def to_coded(x, low, high):
    """Natural -> coded units: ``c = (x - m) / h`` with ``m = (low + high) / 2``,
    ``h = (high - low) / 2``. ``x`` is ``(..., k)``; ``low``/``high`` broadcast per column.
    """
    low, high = _as_bounds(low, high)
    return (np.asarray(x, dtype=float) - (low + high) / 2.0) / ((high - low) / 2.0)


def to_natural(c, low, high):
    """Coded -> natural units: ``x = m + c h`` (inverse of :func:`to_coded`)."""
    low, high = _as_bounds(low, high)
    return (low + high) / 2.0 + np.asarray(c, dtype=float) * (high - low) / 2.0


def plackett_burman(n_runs: int = 12) -> np.ndarray:
    """Plackett-Burman two-level screening design.

    Row ``i`` (``i = 0 .. N-2``) is the generator row cycled ``i`` places to the right;
    the last row is all minus. The result, shape ``(N, N-1)`` of +-1, is orthogonal:
    ``X.T @ X = N I`` and every column is balanced. Columns not assigned to a factor
    are dummy factors; their sums of squares estimate the error.

    Parameters
    ----------
    n_runs : {8, 12, 16, 20, 24}
    """
    if n_runs not in PB_GENERATORS:
        sizes = sorted(PB_GENERATORS)
        raise InputError("n_runs", f"Plackett-Burman designs exist here for {sizes} runs")
    g = np.array([1.0 if s == "+" else -1.0 for s in PB_GENERATORS[n_runs]])
    rows = [np.roll(g, i) for i in range(n_runs - 1)]
    rows.append(-np.ones(n_runs - 1))
    return np.vstack(rows)


def box_behnken(n_factors: int, center_points: int = 3) -> np.ndarray:
    """Box-Behnken three-level design for 3-7 factors, coded -1/0/+1.

    Each block of factors (all pairs for k <= 5; triples for k = 6, 7) runs a full
    two-level factorial while the other factors sit at 0; ``center_points`` rows of
    zeros follow. Runs: 3 factors 12 (+ centres), 4: 24, 5: 40, 6: 48, 7: 56.
    """
    if not 3 <= int(n_factors) <= 7:
        raise InputError("n_factors", "Box-Behnken designs are built here for 3 to 7 factors")
    if int(center_points) < 0:
        raise InputError("center_points", "must be >= 0")
    k = int(n_factors)
    blocks = _BBD_BLOCKS.get(k, list(combinations(range(k), 2)))
    rows = []
    for block in blocks:
        for signs in product((-1.0, 1.0), repeat=len(block)):
            r = np.zeros(k)
            r[list(block)] = signs
            rows.append(r)
    rows.extend(np.zeros(k) for _ in range(int(center_points)))
    return np.vstack(rows)


def central_composite(n_factors: int, center_points: int = 4, alpha="rotatable") -> np.ndarray:
    """Central composite design: 2^k factorial corners, 2k axial points, centres.

    ``alpha``: ``"rotatable"`` (alpha = (2^k)^(1/4), Montgomery eq. 11.22), ``"face"``
    (alpha = 1, face-centred, stays inside the -1..1 box), or a number.
    """
    k = int(n_factors)
    if not 2 <= k <= 8:
        raise InputError("n_factors", "central composite designs are built here for 2 to 8 factors")
    if isinstance(alpha, str):
        if alpha == "rotatable":
            a = (2.0**k) ** 0.25
        elif alpha in ("face", "faced"):
            a = 1.0
        else:
            raise InputError("alpha", "expected 'rotatable', 'face' or a positive number")
    else:
        a = float(alpha)
        if not a > 0:
            raise InputError("alpha", "must be positive")
    corners = np.array(list(product((-1.0, 1.0), repeat=k)))
    axial = np.zeros((2 * k, k))
    for i in range(k):
        axial[2 * i, i] = -a
        axial[2 * i + 1, i] = a
    return np.vstack([corners, axial, np.zeros((int(center_points), k))])
