"""Angle of repose from a photograph of a pile taken level with the platform.

Pipeline (scikit-image):

1. grey levels in [0, 1] (``rgb2gray`` for colour images), optional light Gaussian
   smoothing (``sigma`` px);
2. foreground by Otsu's threshold; its polarity (pile darker or lighter than the
   background) is chosen so that the image's top border is background
   (``polarity="auto"``), or given;
3. binary opening (disc of ``open_radius`` px) to cut thin clutter, then the largest
   connected region (8-connectivity), holes filled;
4. top boundary: for each image column the highest foreground pixel of that region;
   height ``z = base_row - row`` [px] with ``base_row`` the lowest point of that
   boundary (the platform's top edge beside the pile, or the toes if the platform is
   background), or given;
5. apex column = the median column of the highest boundary points; the boundary left
   and right of it are the two flanks, ``r = |column - apex|`` [px];
6. each flank goes through the same fitter as simulated piles
   (:func:`demcal.imaging.flank.fit_flank_angle`): walking outward from the apex the
   flank ends at the first point below the toe cut (``skirt`` x ``grain_px`` when the
   grain's thickness in pixels is given, as for simulated piles; else ``toe`` x the
   height), the top ``cap`` is left out, least squares line on the rest. Single grains
   lying on the platform beyond the toe are never fitted, even when they touch the
   pile's region through the platform.

Square pixels are assumed (``pixel_aspect`` = height / width of a pixel otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from demcal.errors import InputError
from demcal.imaging.flank import FlankFit, fit_flank_angle


@dataclass
class PhotoAngle:
    """Result of :func:`photo_angle`: ``angle_deg`` = mean over flanks [deg], ``flanks``
    (left, right), ``boundary`` ``(columns, rows)`` of the top boundary [px], ``apex``
    ``(column, row)`` [px], ``base_row`` [px], ``threshold`` (Otsu, grey level)."""

    angle_deg: float
    flanks: list[FlankFit]
    boundary: tuple[np.ndarray, np.ndarray] = field(repr=False)
    apex: tuple[float, float]
    base_row: float
    threshold: float
    polarity: str
    mask: np.ndarray = field(repr=False, default=None)
    pixel_aspect: float = 1.0

    @property
    def sd_deg(self) -> float:
        a = [f.angle_deg for f in self.flanks]
        return float(np.std(a, ddof=1)) if len(a) > 1 else 0.0

    def to_dict(self) -> dict:
        return {
            "angle_deg": self.angle_deg,
            "angle_sd_deg": self.sd_deg,
            "flanks": [f.to_dict() for f in self.flanks],
            "apex_px": list(self.apex),
            "base_row_px": self.base_row,
            "threshold": self.threshold,
            "polarity": self.polarity,
        }


def load_image(image) -> np.ndarray:
    """Grey image in [0, 1], (h, w) float64, from a path or an array (grey, RGB, RGBA)."""
    from skimage import io
    from skimage.color import rgb2gray, rgba2rgb
    from skimage.util import img_as_float

    if isinstance(image, str):
        try:
            image = io.imread(image)
        except (OSError, ValueError) as exc:
            raise InputError("image", f"cannot read {image!r}: {exc}") from None
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] == 4:
        a = rgba2rgb(a)
    if a.ndim == 3:
        a = rgb2gray(a)
    if a.ndim != 2:
        raise InputError("image", f"expected a 2-D grey or colour image, got shape {a.shape}")
    return img_as_float(a).astype(float)


def pile_mask(grey: np.ndarray, polarity: str = "auto", sigma: float = 1.0,
              open_radius: int = 2):
    """Steps 1-3 of the module docstring: ``(mask, threshold, polarity)``."""
    from scipy import ndimage
    from skimage.filters import gaussian, threshold_otsu
    from skimage.measure import label
    from skimage.morphology import disk, opening

    g = gaussian(grey, sigma) if sigma > 0 else grey
    t = float(threshold_otsu(g))
    dark = g < t
    if polarity == "auto":
        top = dark[0, :]
        polarity = "dark" if top.mean() < 0.5 else "light"
    if polarity not in ("dark", "light"):
        raise InputError("polarity", f"expected auto, dark or light, got {polarity!r}")
    fg = dark if polarity == "dark" else ~dark
    if open_radius > 0:
        fg = opening(fg, disk(open_radius)).astype(bool)
    lab = label(fg, connectivity=2)
    if lab.max() == 0:
        raise InputError("image", "no foreground found (Otsu threshold gives an empty mask)")
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    mask = ndimage.binary_fill_holes(lab == int(np.argmax(sizes)))
    return mask, t, polarity


def photo_angle(
    image,
    polarity: str = "auto",
    base_row: float | None = None,
    sigma: float = 1.0,
    open_radius: int = 2,
    toe: float = 0.15,
    cap: float = 0.20,
    method: str = "lsq",
    pixel_aspect: float = 1.0,
    grain_px: float | None = None,
    skirt: float = 2.0,
) -> PhotoAngle:
    """Angle of repose of the pile in ``image`` (path or array), module docstring.

    ``grain_px``: thickness of one grain lying on the platform [px], if known; the toe
    cut is then ``skirt`` grain thicknesses (as :func:`demcal.imaging.pile.pile_angle`
    does), else ``toe`` x the pile's height."""
    if grain_px is not None and not grain_px > 0:
        raise InputError("grain_px", f"must be > 0 px, got {grain_px}")
    if not skirt > 0:
        raise InputError("skirt", f"must be > 0 grain thicknesses, got {skirt}")
    grey = load_image(image)
    mask, t, pol = pile_mask(grey, polarity, sigma, open_radius)
    cols = np.flatnonzero(mask.any(axis=0))
    rows = mask[:, cols].argmax(axis=0).astype(float)  # first (highest) foreground pixel
    if base_row is None:
        base_row = float(rows.max())
    z = (base_row - rows) * pixel_aspect
    zmax = z.max()
    top = cols[z >= zmax - 0.5 * pixel_aspect]
    apex_c = float(np.median(top))
    left = cols < apex_c
    right = cols > apex_c
    if left.sum() < 5 or right.sum() < 5:
        raise InputError("image", "the pile's top boundary has no two flanks (is the pile "
                         "cut off by the image border?)")
    floor = None if grain_px is None else skirt * grain_px * pixel_aspect
    flanks = [
        fit_flank_angle(apex_c - cols[left], z[left], toe, cap, method, z_base=0.0,
                        label="left", z_floor=floor),
        fit_flank_angle(cols[right] - apex_c, z[right], toe, cap, method, z_base=0.0,
                        label="right", z_floor=floor),
    ]
    return PhotoAngle(
        angle_deg=float(np.mean([f.angle_deg for f in flanks])),
        flanks=flanks,
        boundary=(cols.astype(float), rows),
        apex=(apex_c, float(base_row - zmax / pixel_aspect)),
        base_row=float(base_row),
        threshold=t,
        polarity=pol,
        mask=mask,
        pixel_aspect=pixel_aspect,
    )


def draw_photo(image, result: PhotoAngle, out: str, dpi: int = 100) -> str:
    """The image with the top boundary (yellow), the two fitted flanks (thick: the points
    fitted; dashed: the line from the apex to the toe cut, marked by a triangle) and the
    platform level (orange), angles in the legend. Returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grey = load_image(image)
    h, w = grey.shape
    fig = plt.figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(grey, cmap="gray", vmin=0, vmax=1)
    c, r = result.boundary
    ax.plot(c, r, "-", color="yellow", lw=1.0, label="top boundary")
    a = result.pixel_aspect
    for f, sgn, col in zip(result.flanks, (-1, 1), ("cyan", "magenta"), strict=True):
        rr = np.array([0.0, f.r_toe])
        zz = f.intercept + f.slope * rr
        ax.plot(result.apex[0] + sgn * rr, result.base_row - zz / a, "--", color=col, lw=1.0)
        ax.plot([result.apex[0] + sgn * f.r_toe], [result.base_row - f.z_toe / a], "v",
                color=col, ms=9)
        rr = np.array([f.r_fit.min(), f.r_fit.max()])
        zz = f.intercept + f.slope * rr
        ax.plot(result.apex[0] + sgn * rr, result.base_row - zz / a, "-", color=col, lw=2.5,
                label=f"{f.label}: {f.angle_deg:.2f} deg")
    ax.axhline(result.base_row, color="orange", lw=0.8)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.axis("off")
    ax.legend(loc="upper right", fontsize=9, title=f"angle {result.angle_deg:.2f} deg")
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
