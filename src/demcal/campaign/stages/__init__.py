"""The stages of the study's route (``demcal calibrate --method pb``), one module each.

===============  ==========================  ================================
module           function                    outcome (frozen, ``to_dict``)
===============  ==========================  ================================
``screening``    :func:`screen`              ``{group: ScreeningOutcome}``
``steepest``     :func:`steepest_ascent`     :class:`PathOutcome` (one group)
``surface``      :func:`box_behnken`         :class:`SurfaceOutcome` or None
``inverse``      :func:`inverse_solve`       :class:`InverseOutcome`
``validation``   :func:`validate`            ``{plate: PlateValidation}``
``table``        :func:`final_table`         ``(CalibratedRow, ...)``
===============  ==========================  ================================

The contract: a stage is a function of the :class:`~demcal.campaign.runner.Runner`
(which holds the study as its preset runs it, the store and the executor), the
:class:`Point` the campaign stands at and the outcomes of earlier stages it needs. It
simulates only through ``runner.run_batch``, records every choice with
``runner.decide``, seeds its runs with :func:`~demcal.campaign.runner.run_seed` and its
own base in ``[seeds]``, and returns an outcome; it never changes the point. The route
(:class:`demcal.campaign.workflow.Campaign`) calls the stages in order and moves the
point to the values each outcome chose. An outcome's ``to_dict`` is its part of the
result file; ``from_dict`` reads it back for the report.
"""

from .inverse import InverseOutcome, inverse_solve
from .point import Point, physical
from .screening import ScreeningOutcome, screen
from .steepest import PathOutcome, PathStep, steepest_ascent
from .surface import SurfaceOutcome, box_behnken
from .table import CalibratedRow, final_table
from .validation import PlateValidation, validate

__all__ = ["CalibratedRow", "InverseOutcome", "PathOutcome", "PathStep", "PlateValidation",
           "Point", "ScreeningOutcome", "SurfaceOutcome", "box_behnken", "final_table",
           "inverse_solve", "physical", "screen", "steepest_ascent", "validate"]
