"""Picture of a multi-sphere grain over its target ellipsoid (matplotlib, headless)."""

from __future__ import annotations

import numpy as np


def draw_grain(grain, out: str, title: str | None = None, dpi: int = 130) -> str:
    """Write a PNG with three orthographic views (top x-y, side x-z, end y-z) of the
    spheres of ``grain`` (a :class:`demcal.grain.GrainModel`) drawn over the outline of
    its ellipsoid, sizes in mm, and the fit metrics in the title. Returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Ellipse

    c = grain.centres * 1e3
    r = grain.radii * 1e3
    half = np.array([grain.length, grain.width, grain.thickness]) * 0.5e3
    views = [("top (x-y)", 0, 1), ("side (x-z)", 0, 2), ("end (y-z)", 1, 2)]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6),
                             gridspec_kw={"width_ratios": [2, 2, 1.1]})
    for ax, (name, i, j) in zip(axes, views, strict=True):
        ax.add_patch(Ellipse((0, 0), 2 * half[i], 2 * half[j], fill=False, lw=1.6,
                             ls="--", color="k", label="ellipsoid"))
        for k in np.argsort(c[:, 3 - i - j]):  # far spheres first
            ax.add_patch(Circle((c[k, i], c[k, j]), r[k], alpha=0.35, color="tab:orange",
                                ec="tab:brown", lw=0.8))
            ax.plot(c[k, i], c[k, j], ".", color="tab:brown", ms=3)
        lim = 1.1 * max(half[i], half[j])
        ax.set_xlim(-1.1 * half[i] if i else -lim, 1.1 * half[i] if i else lim)
        ax.set_ylim(-1.25 * half[j], 1.25 * half[j])
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("xyz"[i] + " [mm]")
        ax.set_ylabel("xyz"[j] + " [mm]")
        ax.grid(alpha=0.3)
    head = title or (f"{grain.n_spheres}-sphere grain over "
                     f"{2 * half[0]:.2f} x {2 * half[1]:.2f} x {2 * half[2]:.2f} mm ellipsoid")
    if grain.metrics is not None:
        m = grain.metrics
        head += (f"\nsymmetric difference {100 * m.symmetric_difference:.1f} %, volume error "
                 f"{100 * m.volume_error:+.1f} %, surface mismatch "
                 f"{1e3 * m.surface_mismatch:.3f} mm; radii "
                 f"{r.min():.2f}-{r.max():.2f} mm")
    fig.suptitle(head, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
