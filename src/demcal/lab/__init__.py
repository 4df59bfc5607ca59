"""demcal.lab: bench-test reductions (slip, drop, roll) and grain figures."""

from demcal.lab.reductions import (
    BULK_DENSITY_SUSPECT_BELOW,
    GrainFigures,
    Reduction,
    check_particle_density,
    grain_figures,
    restitution,
    rolling_friction,
    static_friction,
    summarize,
)

__all__ = [
    "BULK_DENSITY_SUSPECT_BELOW",
    "GrainFigures",
    "Reduction",
    "check_particle_density",
    "grain_figures",
    "restitution",
    "rolling_friction",
    "static_friction",
    "summarize",
]
