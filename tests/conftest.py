"""Hypothesis profiles of the property-based tests (bad input refused, never a traceback).

``default``: a few hundred examples per test, no deadline (the machine may be busy);
``thorough`` (``HYPOTHESIS_PROFILE=thorough pytest -k property``): 20000, for the figures
in docs/campaign.md. The example database stays out of the tree.
"""

import os

from hypothesis import settings

settings.register_profile("default", max_examples=300, deadline=None, database=None)
settings.register_profile("thorough", max_examples=20000, deadline=None, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
