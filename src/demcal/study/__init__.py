"""demcal.study: the 2025 wheat study's data, recomputed from its raw runs.

``reproduce()`` recomputes every derived table; ``demcal.study.report.render`` writes the
Markdown/HTML report (matplotlib is imported there, lazily).
"""

from demcal.study.data import TABLES, load_grain, load_table
from demcal.study.reproduce import Check, StudyReproduction, reproduce

__all__ = ["TABLES", "Check", "StudyReproduction", "load_grain", "load_table", "reproduce"]
