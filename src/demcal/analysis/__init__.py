"""demcal.analysis: screening ANOVA, response surfaces, inverse solve, validation tests,
and the Gaussian-process surrogates of the sequential Bayesian route.

statsmodels, scipy and scikit-learn are imported inside the functions that need them, so
importing this package stays cheap.
"""

from demcal.analysis.bayes import BayesianCalibrator, TargetSurrogate
from demcal.analysis.inverse import InverseResult, inverse_solve
from demcal.analysis.screening import ScreeningResult, screening_anova
from demcal.analysis.surface import ResponseSurface, model_terms
from demcal.analysis.validation import (
    compare_to_measurement,
    one_sample_ttest,
    tost_one_sample,
    tost_power,
    tost_sample_size,
    tost_welch_from_summary,
    welch_from_summary,
)

__all__ = [
    "BayesianCalibrator",
    "InverseResult",
    "ResponseSurface",
    "ScreeningResult",
    "TargetSurrogate",
    "compare_to_measurement",
    "inverse_solve",
    "model_terms",
    "one_sample_ttest",
    "screening_anova",
    "tost_one_sample",
    "tost_power",
    "tost_sample_size",
    "tost_welch_from_summary",
    "welch_from_summary",
]
