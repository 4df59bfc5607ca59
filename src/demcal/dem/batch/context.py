"""The batch a thread's simulations belong to (no Numba, no NumPy: the CPU engine's
``Simulation`` asks it once per chunk)."""

import threading

_local = threading.local()


def current_gateway():
    """The :class:`~demcal.dem.batch.gateway.Gateway` of this thread, or None."""
    return getattr(_local, "gateway", None)


def set_gateway(gateway):
    _local.gateway = gateway
