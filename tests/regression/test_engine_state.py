"""The engine reproduces its stored states (``engine_cases.py``, data/engine_*.npz).

The states were written by the engine at 71596ae (the step-integrated normal force),
before the kernels were split; a change that keeps the physics keeps every
floating-point operation and reproduces them to 1e-12 m. One thread, as stored.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from engine_cases import CASES, DATA, run_case  # noqa: E402

#: absolute tolerances: positions [m], orientations [-], velocities [m/s], angular
#: velocities [rad/s] and momenta [kg m^2/s]; a reproduction is exact to rounding, and
#: any change of the physics (or of the order of a sum) grows through the contacts
#: far beyond these within the runs
TOL = {"body_pos": 1e-12, "sphere_pos": 1e-12, "body_quat": 1e-12,
       "body_quat_principal": 1e-12, "body_vel": 1e-10, "body_omega": 1e-7,
       "body_angmom": 1e-18}


@pytest.mark.parametrize("name", list(CASES))
def test_engine_reproduces_stored_state(name):
    want = np.load(DATA / f"engine_{name}.npz")
    got = run_case(name)
    assert got["pair_contacts"] > 20 and got["wall_contacts"] > 20  # a case with contacts
    np.testing.assert_array_equal(got["body_id"], want["body_id"])
    for key, tol in TOL.items():
        np.testing.assert_allclose(got[key], want[key], rtol=0, atol=tol, err_msg=key)
    for key in ("t", "steps", "rebuilds", "pair_contacts", "wall_contacts"):
        assert got[key] == want[key], key
