"""Angle of repose of a simulated pile: a pure function of sphere positions and radii
and the plane of the plate.

Method (all lengths in the plate frame: origin at ``plate_point``, z along
``plate_normal``):

1. Pile axis: the horizontal centroid of the sphere centres (or ``axis=`` given).
2. Surface profile per azimuthal slice: the plane is cut into ``n_slices`` equal
   sectors around the axis; a sphere of centre ``(r_i, z_i)`` (radial distance, height)
   and radius ``R_i`` in a sector contributes the cap
   ``z_i + sqrt(R_i^2 - (r - r_i)^2)`` for ``|r - r_i| < R_i``; the profile is the upper
   envelope of these caps on a grid of step ``min(R) / 2``.
3. Each profile is one flank; the robust line fit of
   :func:`demcal.imaging.flank.fit_flank_angle` between toe and cap gives its angle.
   The pile's angle is the mean over flanks, with their sample SD (ddof = 1).
4. Camera-view (silhouette) angle: the same envelope in the vertical plane seen by a
   camera level with the plate, looking along ``view_azimuth_deg`` (0 = along +y),
   over *all* spheres; its two flanks (left and right of the axis) are fitted the
   same way and averaged. This is what the study's physical method measured (a camera
   level with the platform and boundary extraction); for a pile that is not a perfect
   cone it is steeper than the slice mean, because the silhouette is the maximum over
   the depth of the pile.

The toe cut is raised to at least ``skirt`` above the plate (default 2.2 x the median
sphere radius: just above one grain lying flat), because grains that bounce off the
pile spread in a single layer (the skirt) that is no part of the slope.

Spheres are included only if their centre is above the plate (``z > 0``) and within
``r_max`` of the axis (default: all), so that grains that rolled off the plate are
ignored.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from demcal.errors import InputError
from demcal.imaging.flank import FlankFit, fit_flank_angle


@dataclass
class PileAngle:
    """Angle of repose of a pile.

    ``angle_deg``/``sd_deg``: mean and SD over the slice flanks [deg];
    ``silhouette_angle_deg``: mean of the two camera-view flanks [deg];
    ``flanks``/``silhouette_flanks``: the fits; ``axis``: pile axis in the plate frame
    (x, y) [m]; ``height``: pile height above the plate [m];
    ``profiles``: per slice ``(r, z)`` envelope arrays [m]; ``silhouette``: ``(x, z)``.
    """

    angle_deg: float
    sd_deg: float
    silhouette_angle_deg: float
    flanks: list[FlankFit]
    silhouette_flanks: list[FlankFit]
    axis: tuple[float, float]
    height: float
    n_spheres: int
    profiles: list[tuple[np.ndarray, np.ndarray]] = field(repr=False, default_factory=list)
    silhouette: tuple[np.ndarray, np.ndarray] = field(repr=False, default=None)
    frame: dict = field(repr=False, default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "angle_of_repose_deg": self.angle_deg,
            "angle_sd_deg": self.sd_deg,
            "silhouette_angle_deg": self.silhouette_angle_deg,
            "flank_angles_deg": [f.angle_deg for f in self.flanks],
            "silhouette_flank_angles_deg": [f.angle_deg for f in self.silhouette_flanks],
            "pile_height_m": self.height,
            "axis_m": list(self.axis),
            "n_spheres": self.n_spheres,
        }


def _frame(plate_normal):
    n = np.asarray(plate_normal, float)
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = a - n * (a @ n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.stack([e1, e2, n])  # rows: local x, y, z


def _positions_radii(state_or_positions, radii):
    obj = state_or_positions
    if radii is None:
        state = getattr(obj, "state", obj)
        model = getattr(obj, "model", None)
        pos = getattr(state, "sphere_pos", None)
        rad = getattr(state, "sphere_radius", None)
        if rad is None and model is not None:
            rad = getattr(model, "sphere_radius", None)
        if pos is None or rad is None:
            raise InputError("radii", "pass sphere radii, or a state/simulation with "
                             "sphere_pos and sphere_radius")
        return np.asarray(pos, float), np.asarray(rad, float)
    pos = np.asarray(obj, float).reshape(-1, 3)
    rad = np.broadcast_to(np.asarray(radii, float), (len(pos),)).copy()
    return pos, rad


def envelope(u, z, rad, grid):
    """Upper envelope ``max_i z_i + sqrt(R_i^2 - (g - u_i)^2)`` on ``grid`` (NaN where no
    sphere covers the grid point). ``u``: coordinate of the centres along the grid [m]."""
    out = np.full(len(grid), -np.inf)
    order = np.argsort(u)
    u, z, rad = u[order], z[order], rad[order]
    lo = np.searchsorted(grid, u - rad)
    hi = np.searchsorted(grid, u + rad)
    for i in range(len(u)):  # each sphere touches a few grid points
        g = grid[lo[i] : hi[i]]
        if len(g):
            cap = z[i] + np.sqrt(np.maximum(rad[i] ** 2 - (g - u[i]) ** 2, 0.0))
            np.maximum(out[lo[i] : hi[i]], cap, out=out[lo[i] : hi[i]])
    out[~np.isfinite(out)] = np.nan
    return out


def pile_angle(
    state_or_positions,
    radii=None,
    plate_point=(0.0, 0.0, 0.0),
    plate_normal=(0.0, 0.0, 1.0),
    n_slices: int = 8,
    axis: tuple[float, float] | None = None,
    r_max: float | None = None,
    view_azimuth_deg: float = 0.0,
    toe: float = 0.15,
    cap: float = 0.20,
    method: str = "huber",
    skirt: float | None = None,
) -> PileAngle:
    """Angle of repose of the pile formed by spheres (module docstring).

    Parameters
    ----------
    state_or_positions : ndarray (n, 3) [m], or an engine state / simulation
        Sphere centres in the world frame (a state's ``sphere_pos``).
    radii : array_like (n,) or float [m]
        Sphere radii (taken from the state or model when omitted).
    plate_point, plate_normal : (3,)
        A point on the plate's top surface and its upward normal.
    n_slices : int
        Number of azimuthal sectors (flanks) [-], >= 2.
    """
    if n_slices < 2:
        raise InputError("n_slices", f"need at least 2 slices, got {n_slices}")
    pos, rad = _positions_radii(state_or_positions, radii)
    R = _frame(plate_normal)
    p = (pos - np.asarray(plate_point, float)) @ R.T
    keep = p[:, 2] > 0.0
    p, rad = p[keep], rad[keep]
    if axis is None:
        axis = (float(np.mean(p[:, 0])), float(np.mean(p[:, 1]))) if len(p) else (0.0, 0.0)
    dx, dy = p[:, 0] - axis[0], p[:, 1] - axis[1]
    rr = np.hypot(dx, dy)
    if r_max is not None:
        m = rr <= r_max
        p, rad, dx, dy, rr = p[m], rad[m], dx[m], dy[m], rr[m]
    if len(p) < 10:
        raise InputError("pile", f"only {len(p)} spheres above the plate: no pile to measure")
    z = p[:, 2]
    floor = 2.2 * float(np.median(rad)) if skirt is None else float(skirt)
    step = 0.5 * float(rad.min())
    grid = np.arange(0.0, rr.max() + rad.max() + step, step)
    phi = np.arctan2(dy, dx)
    width = 2.0 * np.pi / n_slices
    flanks, profiles = [], []
    for k in range(n_slices):
        centre = -np.pi + (k + 0.5) * width
        d = np.angle(np.exp(1j * (phi - centre)))
        m = np.abs(d) <= 0.5 * width
        env = envelope(rr[m], z[m], rad[m], grid)
        ok = np.isfinite(env)
        profiles.append((grid[ok], env[ok]))
        flanks.append(fit_flank_angle(grid[ok], env[ok], toe, cap, method, z_base=0.0,
                                      label=f"slice {k} ({np.degrees(centre):+.0f} deg)",
                                      z_floor=floor))
    ang = np.array([f.angle_deg for f in flanks])

    # camera view: horizontal coordinate across the image
    a = np.radians(view_azimuth_deg)
    u = dx * np.cos(a) + dy * np.sin(a)
    sgrid = np.arange(-(np.abs(u).max() + rad.max()), np.abs(u).max() + rad.max() + step, step)
    senv = envelope(u, z, rad, sgrid)
    ok = np.isfinite(senv)
    sx, sz = sgrid[ok], senv[ok]
    left, right = sx < 0.0, sx > 0.0
    sil = [
        fit_flank_angle(-sx[left], sz[left], toe, cap, method, z_base=0.0, label="left",
                        z_floor=floor),
        fit_flank_angle(sx[right], sz[right], toe, cap, method, z_base=0.0, label="right",
                        z_floor=floor),
    ]
    return PileAngle(
        angle_deg=float(ang.mean()),
        sd_deg=float(ang.std(ddof=1)),
        silhouette_angle_deg=float(np.mean([f.angle_deg for f in sil])),
        flanks=flanks,
        silhouette_flanks=sil,
        axis=axis,
        height=float(np.nanmax(senv)),
        n_spheres=int(len(p)),
        profiles=profiles,
        silhouette=(sx, sz),
        frame={"rotation": R, "origin": np.asarray(plate_point, float),
               "view_azimuth_deg": view_azimuth_deg, "positions": p, "radii": rad},
    )


def draw_pile(result: PileAngle, out: str, title: str | None = None, dpi: int = 120) -> str:
    """PNG of the pile: left, the camera view (spheres projected on the view plane) with
    the silhouette and its two fitted flanks; right, the slice profiles with their fitted
    lines. Lengths in mm. Returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection

    p = result.frame["positions"]
    rad = result.frame["radii"]
    a = np.radians(result.frame["view_azimuth_deg"])
    u = (p[:, 0] - result.axis[0]) * np.cos(a) + (p[:, 1] - result.axis[1]) * np.sin(a)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 4.8))
    d = 2e3 * rad
    ax1.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy",
                                         offsets=np.column_stack([1e3 * u, 1e3 * p[:, 2]]),
                                         offset_transform=ax1.transData, facecolors="tan",
                                         edgecolors="saddlebrown", linewidths=0.2, alpha=0.6))
    sx, sz = result.silhouette
    ax1.plot(1e3 * sx, 1e3 * sz, "k-", lw=1, label="silhouette")
    for f, sgn, col in zip(result.silhouette_flanks, (-1, 1), ("tab:blue", "tab:red"),
                           strict=True):
        rr = np.array([f.r_fit.min(), f.r_fit.max()])
        ax1.plot(1e3 * sgn * rr, 1e3 * (f.intercept + f.slope * rr), "-", color=col, lw=2.5,
                 label=f"{f.label} {f.angle_deg:.1f} deg")
    ax1.set_aspect("equal")
    ax1.autoscale_view()
    ax1.set_xlabel("across the view [mm]")
    ax1.set_ylabel("height above plate [mm]")
    ax1.set_title(f"camera view: silhouette angle {result.silhouette_angle_deg:.2f} deg",
                  fontsize=10)
    ax1.legend(fontsize=8)
    cmap = plt.get_cmap("viridis")
    for k, ((r, z), f) in enumerate(zip(result.profiles, result.flanks, strict=True)):
        c = cmap(k / max(1, len(result.flanks) - 1))
        ax2.plot(1e3 * r, 1e3 * z, "-", color=c, lw=0.7, alpha=0.7)
        rr = np.array([f.r_fit.min(), f.r_fit.max()])
        ax2.plot(1e3 * rr, 1e3 * (f.intercept + f.slope * rr), "-", color=c, lw=2.2,
                 label=f"{f.angle_deg:.1f}")
    ax2.set_aspect("equal")
    ax2.set_xlabel("distance from the pile axis [mm]")
    ax2.set_ylabel("surface height [mm]")
    ax2.set_title(f"{len(result.flanks)} slices: {result.angle_deg:.2f} +/- "
                  f"{result.sd_deg:.2f} deg", fontsize=10)
    ax2.legend(fontsize=7, ncol=2, title="flank angle [deg]", title_fontsize=7)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
