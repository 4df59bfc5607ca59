"""The worker-side task: results as plain JSON, failures as text, unstable results refused."""

from __future__ import annotations

import math

import pytest

from demcal.campaign.tasks import execute_run, unstable


def _result(**over):
    d = {"angle_of_repose_deg": 21.0, "kinetic_energy_j": 1e-9, "simulated_s": 1.2,
         "n_grains": 600, "dt_s": 3e-5, "note": ""}
    return {**d, **over}


@pytest.mark.parametrize("over, why", [
    ({"kinetic_energy_j": math.nan}, "kinetic_energy_j is nan"),
    ({"kinetic_energy_j": math.inf}, "kinetic_energy_j is inf"),
    ({"simulated_s": math.nan}, "simulated_s is nan"),
    ({"angle_of_repose_deg": -math.inf}, "angle_of_repose_deg is -inf"),
    ({"pile_height_mm": math.inf}, "pile_height_mm is inf"),
])
def test_a_result_of_a_simulation_gone_wrong_fails_with_the_reason(over, why):
    r = execute_run(lambda: _result(**over), {})
    assert r["status"] == "failed" and r["error"] == f"unstable simulation: {why}"
    assert r["responses"] is not None  # kept for the record


def test_an_unmeasurable_pile_is_not_an_unstable_simulation():
    d = _result(angle_of_repose_deg=math.nan, note="flank: need at least 3 profile points")
    assert unstable(d) is None
    assert execute_run(lambda: d, {})["status"] == "done"
