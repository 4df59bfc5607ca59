"""Settings of every test session.

Hypothesis profiles of the property-based tests (bad input refused, never a traceback):
``default``: a few hundred examples per test, no deadline (the machine may be busy);
``thorough`` (``HYPOTHESIS_PROFILE=thorough pytest -k property``): 20000, for the figures
in docs/campaign.md. The example database stays out of the tree.

Numba threads: every test runs its simulations on one thread unless it asks for more
(``Simulation(..., threads=N)``, ``run_repose(threads=N)``). Numba's pool keeps its size
(``NUMBA_NUM_THREADS``, the cores by default), so a test that asks for 2 threads gets them;
one that does not is no longer slowed down by the machine's other load (docs/engine.md:
226-654 s on 2 threads of loaded cores against 57 s on 1).

Processes (pytest-xdist, ``--dist loadgroup`` in pyproject.toml): the tests of one file
run in one process, so that a file's kernels compile once, and the files that drive the
batched backend's CPU reference (``SHARED_COMPILE``) share one process: its compile is
about 3-4 min of CPU, paid once instead of once per file (measured 2026-12-24: the two
files together cold in one process 319 s, of which 278 s the first test's compile).
"""

import os

import pytest
from hypothesis import settings

settings.register_profile("default", max_examples=300, deadline=None, database=None)
settings.register_profile("thorough", max_examples=20000, deadline=None, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


#: files whose tests compile the same large kernels: one process for all of them
SHARED_COMPILE = {
    "tests/physics/test_batch.py": "batch-driver",
    "tests/unit/test_campaign_gpu_executor.py": "batch-driver",
    "tests/validation/test_batch_pile.py": "batch-driver",
}


def pytest_collection_modifyitems(config, items):
    """Each test's xdist group: its file, or its file's ``SHARED_COMPILE`` group."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    root = config.rootpath
    for item in items:
        rel = item.path.relative_to(root).as_posix() if item.path.is_relative_to(root) \
            else item.path.as_posix()
        item.add_marker(pytest.mark.xdist_group(SHARED_COMPILE.get(rel, rel)))


@pytest.fixture(autouse=True)
def _one_numba_thread():
    """One Numba thread for the test's own simulations (the caller's thread)."""
    import numba

    numba.set_num_threads(1)
    yield
