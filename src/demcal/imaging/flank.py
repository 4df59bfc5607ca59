"""Straight-line fit to one flank of a pile's side-view profile.

The same fitter serves the simulated pile (its side-view silhouettes and azimuthal
slices) and photographs of physical piles, so every angle demcal reports is measured by
one rule, the one a person applies to a side view: the straight stretch of the outline
between the rounded apex and the toe, not the single grains lying on the plate beyond it.

A flank is a profile ``(r, z)``: ``r`` the horizontal distance from the pile's apex
(outward positive) [any length unit], ``z`` the height of the outline above the plate
[same unit]. With ``H`` the highest point of the profile:

1. **toe cut**: walking outward from the highest point, the flank ends at the first point
   lower than ``z_toe``; nothing beyond it is fitted, however high (a lone grain, two
   grains lying on each other, a second heap). ``z_toe`` is the larger of
   ``toe * H`` and ``z_floor`` (for a simulated pile, the height of the one-grain skirt:
   a surface lower than that is single grains on the plate, not the heap);
2. **apex cut**: points above ``z_cap = (1 - cap) H`` (default the top 20 %) are left
   out: the apex under a funnel is rounded or flattened;
3. a line ``z = z0 + s r`` is fitted to the points left (``method``, default ordinary
   least squares: the window holds only the flank, so no point needs to be
   down-weighted) and the flank angle is ``atan(-s)`` [deg], positive for an outline
   that falls outward.

Fit methods (``method=``): ``"lsq"`` ordinary least squares (default);
``"huber"`` least squares with the Huber loss (scipy.optimize.least_squares,
``f_scale`` = 1.4826 x the median absolute deviation of the ordinary residuals);
``"theilsen"`` Theil-Sen median of pairwise slopes (scipy.stats.theilslopes);
``"ransac"`` RANSAC line (skimage.measure.ransac) refined by least squares on its inliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demcal.errors import InputError

METHODS = ("lsq", "huber", "theilsen", "ransac")


@dataclass(frozen=True)
class FlankFit:
    """One fitted flank.

    ``angle_deg``: ``atan(-slope)`` [deg]; ``slope`` dz/dr [-]; ``intercept`` z at r = 0
    [length unit of the input]; ``r_fit``/``z_fit``: the points fitted; ``residual_sd``:
    robust SD (1.4826 MAD) of their residuals [length unit]; ``method``: the fit method;
    ``r_toe``: where the flank ends (the toe cut) [length unit]; ``z_toe``/``z_cap``:
    the heights of the window [length unit].
    """

    angle_deg: float
    slope: float
    intercept: float
    r_fit: np.ndarray
    z_fit: np.ndarray
    residual_sd: float
    method: str
    label: str = ""
    r_toe: float = float("nan")
    z_toe: float = float("nan")
    z_cap: float = float("nan")

    @property
    def n_points(self) -> int:
        return int(len(self.r_fit))

    def to_dict(self) -> dict:
        return {
            "label": self.label,
            "angle_deg": self.angle_deg,
            "slope": self.slope,
            "intercept": self.intercept,
            "n_points": self.n_points,
            "residual_sd": self.residual_sd,
            "method": self.method,
            "r_toe": self.r_toe,
            "z_toe": self.z_toe,
            "z_cap": self.z_cap,
        }


def _mad(x: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def flank_window(r, z, toe: float = 0.15, cap: float = 0.20, z_base: float | None = None,
                 z_floor: float | None = None):
    """Steps 1-2 of the module docstring on a profile sorted by ``r``.

    ``z_base`` is the plate level (default: the lowest profile point); ``z_floor`` an
    absolute height below which the flank has ended (the skirt). Returns
    ``(mask, r_toe, z_toe, z_cap)``: the points to fit, where the flank ends and the
    window's two heights (absolute)."""
    r = np.asarray(r, float)
    z = np.asarray(z, float)
    lo = float(np.min(z)) if z_base is None else float(z_base)
    i_top = int(np.argmax(z))
    h = float(z[i_top]) - lo
    z_toe = lo + toe * h
    if z_floor is not None:
        z_toe = max(z_toe, float(z_floor))
    z_cap = lo + (1.0 - cap) * h
    below = np.flatnonzero(z[i_top:] < z_toe)
    end = i_top + int(below[0]) if len(below) else len(z)
    mask = np.zeros(len(z), bool)
    mask[i_top:end] = (z[i_top:end] >= z_toe) & (z[i_top:end] <= z_cap)
    r_toe = float(r[end]) if end < len(r) else float(r[-1])
    return mask, r_toe, z_toe, z_cap


def line_fit(r, z, method: str = "lsq", seed: int = 0) -> tuple[float, float]:
    """Fit of ``z = z0 + s r``; returns ``(s, z0)``. Methods: module docstring."""
    r = np.asarray(r, float)
    z = np.asarray(z, float)
    if len(r) < 3:
        raise InputError("flank", f"need at least 3 profile points to fit a line, got {len(r)}")
    if np.ptp(r) <= 0:
        raise InputError("flank", "profile points span no horizontal distance")
    s0, z00 = np.polyfit(r, z, 1)
    if method == "lsq":
        return float(s0), float(z00)
    if method == "theilsen":
        from scipy.stats import theilslopes

        res = theilslopes(z, r)
        return float(res[0]), float(res[1])
    if method == "huber":
        from scipy.optimize import least_squares

        scale = _mad(z - (z00 + s0 * r)) or 1e-12 * max(1.0, float(np.ptp(z)))
        sol = least_squares(lambda p: p[1] + p[0] * r - z, x0=[s0, z00], loss="huber",
                            f_scale=scale)
        return float(sol.x[0]), float(sol.x[1])
    if method == "ransac":
        from skimage.measure import LineModelND, ransac

        data = np.column_stack([r, z])
        thr = max(_mad(z - (z00 + s0 * r)), 1e-12 * max(1.0, float(np.ptp(z))))
        _, inl = ransac(data, LineModelND, min_samples=2, residual_threshold=2.0 * thr,
                        max_trials=500, rng=seed)
        if inl is None or inl.sum() < 3:
            return float(s0), float(z00)
        s, z0 = np.polyfit(r[inl], z[inl], 1)
        return float(s), float(z0)
    raise InputError("method", f"unknown fit method {method!r}; valid: {', '.join(METHODS)}")


def fit_flank_angle(
    r,
    z,
    toe: float = 0.15,
    cap: float = 0.20,
    method: str = "lsq",
    z_base: float | None = None,
    label: str = "",
    z_floor: float | None = None,
) -> FlankFit:
    """Angle of one flank from its profile points ``(r, z)`` (module docstring).

    Parameters
    ----------
    r, z : array_like (n,)
        Horizontal distance from the apex (outward positive) and outline height, same
        length unit; any order (sorted by ``r`` here), NaN points dropped.
    toe, cap : float
        Fractions of the profile's height: the toe cut (at least ``z_floor``) and the
        top left out [-]; ``0 <= toe, cap`` and ``toe + cap < 1``.
    method : {"lsq", "huber", "theilsen", "ransac"}
    z_base : float, optional
        Plate level; default the lowest point of the profile.
    z_floor : float, optional
        Absolute height of the skirt: the flank ends where the outline first falls
        below it.

    Returns
    -------
    FlankFit
        ``angle_deg = degrees(atan(-slope))``.
    """
    if not (0.0 <= toe < 1.0 and 0.0 <= cap < 1.0 and toe + cap < 1.0):
        raise InputError("toe/cap", f"need 0 <= toe, cap and toe + cap < 1, got {toe}, {cap}")
    r = np.asarray(r, float).ravel()
    z = np.asarray(z, float).ravel()
    ok = np.isfinite(r) & np.isfinite(z)
    r, z = r[ok], z[ok]
    if len(r) < 3:
        raise InputError("flank", f"need at least 3 profile points, got {len(r)}")
    order = np.argsort(r, kind="stable")
    r, z = r[order], z[order]
    m, r_toe, z_toe, z_cap = flank_window(r, z, toe, cap, z_base, z_floor)
    rf, zf = r[m], z[m]
    if len(rf) < 3:
        raise InputError("flank", f"{label or 'flank'}: only {len(rf)} points between the "
                         f"toe ({z_toe:.3g}) and the apex cut ({z_cap:.3g}): is the pile "
                         "lower than its skirt?")
    s, z0 = line_fit(rf, zf, method)
    return FlankFit(
        angle_deg=float(np.degrees(np.arctan(-s))),
        slope=s,
        intercept=z0,
        r_fit=rf,
        z_fit=zf,
        residual_sd=_mad(zf - (z0 + s * rf)),
        method=method,
        label=label,
        r_toe=r_toe,
        z_toe=z_toe,
        z_cap=z_cap,
    )
