"""Time-step helpers: the Rayleigh time step and the recommended step of a model."""

from __future__ import annotations

import math

from demcal.errors import check_range

#: warn when dt exceeds this fraction of the Rayleigh step
WARN_FRACTION = 0.40
#: default dt as a fraction of the Rayleigh step
DEFAULT_FRACTION = 0.20


def rayleigh_time_step(radius, density, shear_modulus, poisson_ratio) -> float:
    """Rayleigh time step T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766)  [s].

    The time a Rayleigh surface wave takes to cross a sphere of radius R [m] of density
    rho [kg/m3], shear modulus G [Pa] and Poisson ratio nu (EDEM's definition; Li,
    Xu & Thornton, Powder Technol. 160 (2005) 219).
    """
    r = check_range("radius", radius, 0.0, None, lo_open=True)
    rho = check_range("density", density, 0.0, None, lo_open=True)
    g = check_range("shear_modulus", shear_modulus, 0.0, None, lo_open=True)
    nu = check_range("poisson_ratio", poisson_ratio, -1.0, 0.5, True, True)
    return math.pi * r * math.sqrt(rho / g) / (0.1631 * nu + 0.8766)
