"""demcal.doe: experimental designs (Plackett-Burman, Box-Behnken, CCD), coding between
natural and coded units, steepest-ascent paths."""

from demcal.doe.designs import (
    PB_GENERATORS,
    box_behnken,
    central_composite,
    plackett_burman,
    to_coded,
    to_natural,
)
from demcal.doe.replicates import replicates_for_effect
from demcal.doe.steepest import select_step, steepest_ascent_path, stop_index, walk_path

__all__ = [
    "PB_GENERATORS",
    "box_behnken",
    "central_composite",
    "plackett_burman",
    "replicates_for_effect",
    "select_step",
    "steepest_ascent_path",
    "stop_index",
    "to_coded",
    "to_natural",
    "walk_path",
]
