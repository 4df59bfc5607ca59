"""Errors raised for bad user input. Each message names the field and its accepted range."""

from __future__ import annotations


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
        self.reason = message
        super().__init__(f"{field}: {message}")

    def renamed(self, field: str) -> InputError:
        """The same error under the field's name as the user wrote it (a CLI flag)."""
        return InputError(field, self.reason)


def range_text(lo=None, hi=None, lo_open=False, hi_open=False) -> str:
    """``(0, 1]``, ``[0, inf)``: the interval as the messages write it."""
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    return f"{left}{lo_s}, {hi_s}{right}"


def check_range(field, value, lo=None, hi=None, lo_open=False, hi_open=False,
                finite=False):
    """Return ``float(value)`` or raise :class:`InputError` naming ``field`` and the range.

    ``lo``/``hi`` are bounds (None = unbounded); ``*_open`` makes a bound exclusive.
    NaN is always refused; ``finite=True`` refuses infinities too (every value a user
    writes in a study file or on a command line: an infinite coefficient is a typo, not
    a limit). Booleans are not numbers here.
    """
    if isinstance(value, bool):
        raise InputError(field, f"expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(field, f"expected a number, got {value!r:.60}") from None
    rng = range_text(lo, hi, lo_open, hi_open)
    if v != v:
        raise InputError(field, f"expected a number in the accepted range {rng}, got NaN")
    if finite and v in (float("inf"), float("-inf")):
        raise InputError(field, f"expected a finite number in the accepted range {rng}, "
                         f"got {v}")
    bad = (lo is not None and (v <= lo if lo_open else v < lo)) or (
        hi is not None and (v >= hi if hi_open else v > hi)
    )
    if bad:
        raise InputError(field, f"{v:g} is outside the accepted range {rng}")
    return v
