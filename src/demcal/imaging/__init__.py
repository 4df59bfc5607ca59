"""demcal.imaging: angle of repose from a simulated pile (sphere positions) or from a
photograph, with one robust flank fitter for both. Heavy imports load on use."""

from demcal.imaging.flank import FlankFit, fit_flank_angle, line_fit
from demcal.imaging.photo import PhotoAngle, draw_photo, photo_angle
from demcal.imaging.pile import PileAngle, draw_pile, pile_angle

__all__ = [
    "FlankFit",
    "PhotoAngle",
    "PileAngle",
    "draw_photo",
    "draw_pile",
    "fit_flank_angle",
    "line_fit",
    "photo_angle",
    "pile_angle",
]
