"""demcal.dem: the DEM engine (Hertz-Mindlin with EDEM's damping, Coulomb history,
three rolling-friction models, multi-sphere rigid bodies, walls, a particle factory).

Names are imported lazily: ``import demcal.dem`` loads neither Numba nor any kernel;
kernels compile (or load from Numba's cache) on the first simulation.

>>> from demcal.dem import Material, ModelBuilder, Simulation, walls  # doctest: +SKIP
"""

from importlib import import_module

_LAZY = {
    "Material": ("demcal.dem.materials", "Material"),
    "ModelBuilder": ("demcal.dem.model", "ModelBuilder"),
    "Model": ("demcal.dem.model", "Model"),
    "Simulation": ("demcal.dem.simulation", "Simulation"),
    "RunResult": ("demcal.dem.simulation", "RunResult"),
    "State": ("demcal.dem.state", "State"),
    "SimulationError": ("demcal.dem.errors", "SimulationError"),
    "rayleigh_time_step": ("demcal.dem.timestep", "rayleigh_time_step"),
    "Factory": ("demcal.dem.factory", "Factory"),
    "walls": ("demcal.dem.walls", None),
    "bodies": ("demcal.dem.bodies", None),
    "io": ("demcal.dem.io", None),
    "materials": ("demcal.dem.materials", None),
    "timestep": ("demcal.dem.timestep", None),
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'demcal.dem' has no attribute {name!r}")
    mod, attr = _LAZY[name]
    m = import_module(mod)
    value = m if attr is None else getattr(m, attr)
    globals()[name] = value
    return value


def __dir__():
    return __all__
