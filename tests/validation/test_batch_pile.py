"""The batched backend's piles against the CPU engine's (slow: about 10 minutes).

A pile is chaotic: the batch's additions in another order (full lists, per-sphere
sums) move a grain by rounding at the first contact, and the two backends' piles are
two draws of the same seed band, not one pile twice. So the check is statistical: the
small funnel pile of ``tests/unit/test_virtual_repose.py`` (120 grains, G = 1 MPa) at
seeds 0-3 on both backends, four replicas in one batch; the means of the angle, the
grains left on the plate and the pile height agree within what the seed spread allows.

Run with ``pytest -m slow tests/validation/test_batch_pile.py``.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

sys.path.insert(0, str(Path(__file__).parents[1] / "unit"))

SEEDS = (0, 1, 2, 3)


def test_small_piles_have_the_same_statistics_on_both_backends():
    from test_virtual_repose import FAST

    from demcal.dem.batch import Gateway, run_batched
    from demcal.virtual.repose import run_repose

    cpu = [run_repose("steel", n_grains=120, seed=s, **FAST) for s in SEEDS]
    gw = Gateway("cpu")
    bat = run_batched([lambda s=s: run_repose("steel", n_grains=120, seed=s, **FAST)
                       for s in SEEDS], gateway=gw)
    for b in bat:
        assert not isinstance(b, BaseException), repr(b)
    assert gw.max_width == len(SEEDS)  # the four seeds shared their launches
    # two samples of one distribution: the difference of their means within 3 of its
    # standard errors (the SDs pooled; at least 1 deg / 1 grain / 0.5 mm)
    for what, floor in (("angle_of_repose_deg", 1.0), ("n_on_plate", 1.0),
                        ("pile_height_mm", 0.5)):
        c = np.array([getattr(r, what) for r in cpu], float)
        b = np.array([getattr(r, what) for r in bat], float)
        se = max(np.sqrt((c.var(ddof=1) + b.var(ddof=1)) / len(SEEDS)), floor)
        assert abs(c.mean() - b.mean()) < 3 * se, (what, c, b)
    for c, b in zip(cpu, bat, strict=True):
        assert b.settled and c.settled
        assert b.n_grains == c.n_grains == 120
