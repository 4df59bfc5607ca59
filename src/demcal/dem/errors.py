"""Errors of the DEM engine."""

from demcal.errors import DemcalError


class SimulationError(DemcalError, RuntimeError):
    """A simulation stopped because its state would be garbage (huge overlaps, a body
    outside the domain, non-finite positions). The message says why and when."""
