"""The study file: typed objects, their validation, and the TOML round trip.

The dataclasses are the source of truth; a TOML study file is only their serialisation.
``Study.from_dict(d)`` validates everything a campaign needs *before* any simulation is
started and raises :class:`demcal.errors.InputError` naming the offending field in the
file's own terms (``factors[2].low``, ``stages.screening[1].factors``, ``target.mean``).
``Study.to_dict()`` returns a dict that ``from_dict`` maps back to an equal object (and
``tomli_w`` can write).

One module per section of the file, each holding that section's settings and reading
its fields with :mod:`demcal.readers`:

================  =====================  ==================================================
module            section                holds
================  =====================  ==================================================
(system)          ``[materials]``,       :mod:`demcal.system` (below the campaign, shared
                  ``[grain]``,           with the virtual tests): :class:`MaterialSpec`,
                  ``[bench]``            :class:`GrainSpec`, :class:`BenchPair`
``virtual_test``  ``[virtual_test]``     :class:`VirtualTestSpec`
``target``        ``[target]``           :class:`Target`
``factors``       ``[[factors]]``        :class:`Factor`, ``read_factors``
``design``        ``[design]``           the replicates rule, ``alpha``, ``max_missing``
``stages``        ``[stages]``           :class:`ScreeningGroup`, :class:`SteepestAscent`,
                                         :class:`BoxBehnken`, :class:`InverseSolve`,
                                         :class:`Validation`, :class:`Stages`
``seeds``         ``[seeds]``            :class:`Seeds`
``presets``       ``[presets]``          :class:`Preset`, ``BUILTIN_PRESETS`` (the built-in
                                         presets are :mod:`demcal.campaign.presets`)
``bayes``         ``[bayes]``            :class:`BayesSettings`, :class:`BayesTarget`
``run``           ``[run]``              :class:`RunSettings` (the per-run timeout, the executor)
``reach``         ``[reach]``            :class:`ReachSettings` (widening ranges, limits)
``study``         the whole file         :class:`Study` (the checks that span sections),
                                         :func:`load_study`, :func:`dump_study`
================  =====================  ==================================================

The section modules import :mod:`demcal.readers` and ``demcal.errors`` (``factors`` the
``PROPERTIES`` of ``bench``; ``study`` every section), never this ``__init__``, which
only re-exports their names; nothing heavy is imported (``virtual_test`` loads
``demcal.virtual.repose`` and ``design`` ``demcal.doe`` inside the function that checks
with them). ``check_range`` and ``check_property`` are :mod:`demcal.readers`', re-exported
here for the code that imported them from the schema module.

Units: SI for moduli [Pa] and densities [kg/m3]; grain sizes in millimetres as in the
study's tables (``*_mm``); angles in degrees; contact coefficients dimensionless.
"""

from __future__ import annotations

from demcal.readers import PROPERTIES, check_property, check_range
from demcal.system import BenchPair, GrainSpec, MaterialSpec

from .bayes import BayesSettings, BayesTarget
from .factors import Factor
from .presets import BUILTIN_PRESETS, Preset
from .reach import ReachSettings
from .run import RunSettings
from .seeds import Seeds
from .stages import (
    PB_RUNS,
    STAGE_NAMES,
    BoxBehnken,
    InverseSolve,
    ScreeningGroup,
    Stages,
    SteepestAscent,
    Validation,
)
from .study import Study, dump_study, load_study
from .target import Target
from .virtual_test import VirtualTestSpec

__all__ = [
    "BUILTIN_PRESETS", "PB_RUNS", "PROPERTIES", "STAGE_NAMES", "BayesSettings",
    "BayesTarget", "BenchPair", "BoxBehnken", "Factor", "GrainSpec", "InverseSolve",
    "MaterialSpec", "Preset", "ReachSettings", "RunSettings", "ScreeningGroup", "Seeds",
    "Stages", "SteepestAscent",
    "Study", "Target", "Validation", "VirtualTestSpec", "check_property", "check_range",
    "dump_study", "load_study",
]
