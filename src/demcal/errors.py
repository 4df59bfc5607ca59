"""Errors raised for bad user input. Each message names the field and its accepted range."""


class DemcalError(Exception):
    """Base class of demcal's user-facing errors."""


class InputError(DemcalError, ValueError):
    """A user-supplied value is missing, malformed or out of range.

    Parameters
    ----------
    field : str
        Name of the offending field (e.g. ``"wheat-steel.restitution"``).
    message : str
        What is wrong and what is accepted.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


def check_range(field, value, lo=None, hi=None, lo_open=False, hi_open=False):
    """Return ``float(value)`` or raise :class:`InputError` naming ``field`` and the range.

    ``lo``/``hi`` are bounds (None = unbounded); ``*_open`` makes a bound exclusive.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(field, f"expected a number, got {value!r}") from None
    if v != v:
        raise InputError(field, "expected a number, got NaN")
    bad = (lo is not None and (v <= lo if lo_open else v < lo)) or (
        hi is not None and (v >= hi if hi_open else v > hi)
    )
    if bad:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise InputError(field, f"{v:g} is outside the accepted range {left}{lo_s}, {hi_s}{right}")
    return v
