"""Robust straight-line fit to one flank of a pile's surface profile.

The same fitter serves the simulated pile (profile from sphere positions), its
camera-view silhouette and photographs of physical piles, so the three angles are
measured by one method.

A flank is a set of profile points ``(r, z)``: ``r`` the horizontal distance from the
pile's axis (outward positive) [any length unit], ``z`` the surface height above the
plate [same unit]. Only the points between the toe and the top cap are fitted:

    z_toe = z_min + toe * (z_max - z_min),   z_cap = z_min + (1 - cap) * (z_max - z_min)

(defaults ``toe = 0.15``, ``cap = 0.20``): the toe is where grains that bounced off
the plate spread in a thin skirt, the cap is the rounded top under the funnel outlet;
neither belongs to the slope. A line ``z = z0 + s r`` is fitted robustly and the flank
angle is ``atan(-s)`` (positive for a surface that falls outward) [deg].

Fit methods (``method=``):
- ``"huber"`` (default): least squares with the Huber loss (scipy.optimize.least_squares,
  ``f_scale`` = 1.4826 x the median absolute deviation of the ordinary residuals);
- ``"theilsen"``: Theil-Sen median of pairwise slopes (scipy.stats.theilslopes);
- ``"ransac"``: RANSAC line (skimage.measure.ransac) refined by least squares on its inliers;
- ``"lsq"``: ordinary least squares (for comparison; not robust).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demcal.errors import InputError

METHODS = ("huber", "theilsen", "ransac", "lsq")


@dataclass(frozen=True)
class FlankFit:
    """One fitted flank.

    ``angle_deg``: ``atan(-slope)`` [deg]; ``slope`` dz/dr [-]; ``intercept`` z at r = 0
    [length unit of the input]; ``r_fit``/``z_fit``: the points fitted (between toe and
    cap); ``residual_sd``: robust SD (1.4826 MAD) of their residuals [length unit];
    ``method``: the fit method.
    """

    angle_deg: float
    slope: float
    intercept: float
    r_fit: np.ndarray
    z_fit: np.ndarray
    residual_sd: float
    method: str
    label: str = ""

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
        }


def _mad(x: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def select_flank(r, z, toe: float = 0.15, cap: float = 0.20, z_base: float | None = None,
                 z_floor: float | None = None):
    """Mask of the profile points between toe and cap (module docstring).

    ``z_base`` is the plate level (default: the lowest profile point); ``z_floor`` an
    absolute height below which no point is fitted (a simulated pile's skirt of single
    grains lying on the plate)."""
    z = np.asarray(z, float)
    lo = float(np.min(z)) if z_base is None else float(z_base)
    hi = float(np.max(z))
    h = hi - lo
    low = lo + toe * h if z_floor is None else max(lo + toe * h, float(z_floor))
    return (z >= low) & (z <= lo + (1.0 - cap) * h)


def line_fit(r, z, method: str = "huber", seed: int = 0) -> tuple[float, float]:
    """Robust fit of ``z = z0 + s r``; returns ``(s, z0)``. Methods: module docstring."""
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
    method: str = "huber",
    z_base: float | None = None,
    label: str = "",
    z_floor: float | None = None,
) -> FlankFit:
    """Angle of one flank from its profile points ``(r, z)`` (module docstring).

    Parameters
    ----------
    r, z : array_like (n,)
        Horizontal distance from the pile axis (outward positive) and surface height,
        same length unit.
    toe, cap : float
        Fractions of the profile's height excluded at the bottom and the top [-].
    method : {"huber", "theilsen", "ransac", "lsq"}
    z_base : float, optional
        Plate level; default the lowest point of the profile.
    z_floor : float, optional
        Absolute height below which points are never fitted (the skirt).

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
    m = select_flank(r, z, toe, cap, z_base, z_floor)
    rf, zf = r[m], z[m]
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
    )
