"""demcal.grain: multi-sphere grain models (fit to an ellipsoid or STL, size sampling,
mass properties, pictures). Only numpy is imported eagerly; scipy, trimesh and
matplotlib load on use."""

from demcal.grain.model import (
    EllipsoidTarget,
    FitMetrics,
    GrainModel,
    MeshTarget,
    mismatch,
    union_distance,
    union_mass_properties_grid,
)


def draw_grain(*args, **kwargs):
    """See :func:`demcal.grain.draw.draw_grain`."""
    from demcal.grain.draw import draw_grain as _draw

    return _draw(*args, **kwargs)


__all__ = [
    "EllipsoidTarget",
    "FitMetrics",
    "GrainModel",
    "MeshTarget",
    "draw_grain",
    "mismatch",
    "union_distance",
    "union_mass_properties_grid",
]
