"""The study's data ship with the package and load through importlib.resources."""

import pytest

from demcal.errors import InputError
from demcal.study import TABLES, load_grain, load_table


@pytest.mark.parametrize("key", list(TABLES))
def test_every_table_loads(key):
    assert len(load_table(key)) > 0


def test_grain_toml():
    g = load_grain()
    assert g["angle_of_repose_physical"]["mean_deg"] == 28.30
    assert g["validation"]["simulated_deg"] == [27.57, 27.25, 26.83]


def test_unknown_table():
    with pytest.raises(InputError, match="unknown study table"):
        load_table("nope")
