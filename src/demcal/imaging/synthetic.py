"""Synthetic test data with known angles: pile photographs and cone-shaped sphere piles.

Used by the tests and the examples to check that the angle methods recover a known
angle (and fail when they are wrong)."""

from __future__ import annotations

import numpy as np


def pile_image(
    angle_deg: float,
    shape: tuple[int, int] = (480, 640),
    base_row: int = 400,
    half_width_px: int = 250,
    apex_col: int | None = None,
    roughness_px: float = 3.0,
    noise: float = 0.04,
    clutter: int = 6,
    dark_pile: bool = True,
    right_angle_deg: float | None = None,
    seed: int = 0,
) -> np.ndarray:
    """A grey image (h, w) in [0, 1] of a pile of flank angle ``angle_deg`` (the right
    flank ``right_angle_deg`` if given) standing on a platform, as a camera level with
    the platform sees it.

    The flanks are straight lines from the toe (``apex_col -/+ half_width_px`` on
    ``base_row``) to the apex, roughened by grain-sized bumps (discs of radius
    ``roughness_px`` along the boundary, skimage.draw.disk), with a background
    brightness gradient, a platform strip below ``base_row``, ``clutter`` small
    blobs and line segments away from the pile, and Gaussian noise of SD ``noise``.
    """
    from skimage.draw import disk, line_aa, polygon

    rng = np.random.default_rng(seed)
    h, w = shape
    ac = w // 2 if apex_col is None else apex_col
    tl = np.tan(np.radians(angle_deg))
    tr = np.tan(np.radians(angle_deg if right_angle_deg is None else right_angle_deg))
    # the apex: where the two flanks from the toes meet
    xl, xr = ac - half_width_px, ac + half_width_px
    xa = (tr * xr + tl * xl) / (tl + tr)
    za = tl * (xa - xl)
    bg, fg = (0.85, 0.25) if dark_pile else (0.2, 0.8)
    img = bg + 0.08 * np.linspace(-1, 1, w)[None, :] * np.ones((h, 1))
    rr, cc = polygon([base_row, base_row - za, base_row], [xl, xa, xr], shape)
    img[rr, cc] = fg
    if roughness_px > 0:
        for x in np.arange(xl, xr, roughness_px):
            zt = min(tl * (x - xl), tr * (xr - x))
            dr = rng.uniform(-0.6, 0.6) * roughness_px
            r2, c2 = disk((base_row - zt + dr, x), roughness_px * rng.uniform(0.6, 1.1),
                          shape=shape)
            img[r2, c2] = fg
    img[base_row:, :] = 0.5 * (bg + fg) + 0.05  # platform (its own grey, a side band)
    img[base_row : base_row + 6, :] = fg  # platform's top edge, touching the pile
    for _ in range(clutter):
        r0 = rng.integers(10, max(11, int(base_row - za) - 30))
        c0 = rng.integers(10, w - 10)
        r2, c2 = disk((r0, c0), rng.uniform(3, 9), shape=shape)
        img[r2, c2] = fg
        r1, c1, v = line_aa(int(r0), int(c0), int(min(h - 1, r0 + rng.integers(-20, 20))),
                            int(min(w - 1, c0 + rng.integers(-40, 40))))
        img[r1, c1] = v * fg + (1 - v) * img[r1, c1]
    img = img + rng.normal(0.0, noise, img.shape)
    return np.clip(img, 0.0, 1.0)


def cone_pile(
    angle_deg: float,
    base_radius: float = 0.04,
    sphere_radius: float = 1.2e-3,
    cover: float = 2.0,
    jitter: float = 0.3,
    centre=(0.0, 0.0),
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centres (n, 3) [m] and radii (n,) forming the surface layer of a cone of
    flank angle ``angle_deg`` on the plane z = 0: centres spread uniformly over the cone's
    lateral surface (``cover`` spheres per sphere cross-section area), each sunk
    ``R (1 - U(0, jitter))`` below it so that the union's top touches the cone."""
    rng = np.random.default_rng(seed)
    t = np.tan(np.radians(angle_deg))
    height = base_radius * t
    area = np.pi * base_radius * np.hypot(base_radius, height)
    n = int(cover * area / (np.pi * sphere_radius**2))
    r = base_radius * np.sqrt(rng.random(n))
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    z = height * (1.0 - r / base_radius) + sphere_radius * (1.0 - rng.random(n) * jitter)
    z = z - sphere_radius / np.cos(np.radians(angle_deg)) + sphere_radius
    pos = np.column_stack([centre[0] + r * np.cos(phi), centre[1] + r * np.sin(phi), z])
    return pos, np.full(n, sphere_radius)
