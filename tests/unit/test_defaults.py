import pytest

from demcal.defaults import PAIRS, pair_name, parse_override
from demcal.errors import InputError, check_range


def test_parse_override_roundtrip():
    assert parse_override("wheat-steel.restitution=0.45") == ("wheat-steel", "restitution", 0.45)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("wheat-glass.restitution=0.4", "wheat-wheat"),  # lists the valid pairs
        ("wheat-steel.stiffness=3", "rolling_friction"),  # lists the valid properties
        ("wheat-steel.restitution=abc", "number"),
        ("nonsense", "PAIR.PROPERTY=VALUE"),
    ],
)
def test_parse_override_errors_name_the_valid_choices(text, needle):
    with pytest.raises(InputError, match=needle):
        parse_override(text)


def test_pair_name_puts_the_particle_first():
    assert pair_name("steel", "wheat") == "wheat-steel"
    assert pair_name("wheat", "wheat") == "wheat-wheat"
    assert set(PAIRS) == {"wheat-wheat", "wheat-steel", "wheat-rubber"}


def test_check_range_names_field_and_range():
    assert check_range("e", 0.5, 0, 1, lo_open=True) == 0.5
    with pytest.raises(
        InputError, match=r"restitution: 1.5 is outside the accepted range \(0, 1\]"
    ):
        check_range("restitution", 1.5, 0, 1, lo_open=True)
    with pytest.raises(InputError, match="expected a number"):
        check_range("mu", "x", 0)
