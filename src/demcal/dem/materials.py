"""Materials, contact pairs and the derived pair tables (named mixing rules).

All parameters are SI: shear modulus G [Pa], Poisson ratio nu [-], density [kg/m3].
Pair coefficients: restitution e in (0, 1], static friction mu_s >= 0, rolling
friction mu_r >= 0 (all dimensionless).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from demcal.errors import InputError, check_range

#: 2 sqrt(5/6): factor of EDEM's damping terms
DAMPING_FACTOR = 2.0 * math.sqrt(5.0 / 6.0)


@dataclass(frozen=True)
class Material:
    """A solid material. ``E = 2 G (1 + nu)`` is derived.

    Parameters
    ----------
    name : str
    shear_modulus : float   G [Pa], > 0
    poisson_ratio : float   nu [-], in (-1, 0.5)
    density : float         rho [kg/m3], > 0
    """

    name: str
    shear_modulus: float
    poisson_ratio: float
    density: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError("material.name", "expected a non-empty string")
        n = self.name
        object.__setattr__(
            self, "shear_modulus",
            check_range(f"{n}.shear_modulus", self.shear_modulus, 0.0, None, lo_open=True),
        )
        object.__setattr__(
            self, "poisson_ratio",
            check_range(f"{n}.poisson_ratio", self.poisson_ratio, -1.0, 0.5, True, True),
        )
        object.__setattr__(
            self, "density", check_range(f"{n}.density", self.density, 0.0, None, lo_open=True)
        )

    @property
    def youngs_modulus(self) -> float:
        """E = 2 G (1 + nu) [Pa]."""
        return 2.0 * self.shear_modulus * (1.0 + self.poisson_ratio)


@dataclass(frozen=True)
class PairCoefficients:
    """Interaction coefficients of a material pair (EDEM's names)."""

    restitution: float = 0.5
    static_friction: float = 0.5
    rolling_friction: float = 0.0

    def checked(self, pair: str) -> PairCoefficients:
        return PairCoefficients(
            restitution=check_range(f"{pair}.restitution", self.restitution, 0.0, 1.0, True),
            static_friction=check_range(f"{pair}.static_friction", self.static_friction, 0.0),
            rolling_friction=check_range(f"{pair}.rolling_friction", self.rolling_friction, 0.0),
        )


def effective_youngs_modulus(a: Material, b: Material) -> float:
    """1/E* = (1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b  [Pa]."""
    return 1.0 / (
        (1.0 - a.poisson_ratio**2) / a.youngs_modulus
        + (1.0 - b.poisson_ratio**2) / b.youngs_modulus
    )


def effective_shear_modulus(a: Material, b: Material) -> float:
    """1/G* = (2 - nu_a)/G_a + (2 - nu_b)/G_b  [Pa] (EDEM's Hertz-Mindlin)."""
    return 1.0 / (
        (2.0 - a.poisson_ratio) / a.shear_modulus + (2.0 - b.poisson_ratio) / b.shear_modulus
    )


def beta_from_restitution(e: float) -> float:
    """beta = ln e / sqrt(ln^2 e + pi^2) [-]; e in (0, 1]."""
    e = check_range("restitution", e, 0.0, 1.0, lo_open=True)
    le = math.log(e)
    return le / math.sqrt(le * le + math.pi * math.pi)


def restitution_from_beta(beta: float) -> float:
    """Inverse of :func:`beta_from_restitution`: e = exp(pi beta / sqrt(1 - beta^2))."""
    beta = check_range("beta", beta, -1.0, 0.0, lo_open=True)
    return math.exp(math.pi * beta / math.sqrt(1.0 - beta * beta))


def hertz_collision_time(r_eff, m_eff, e_star, v):
    """Duration of an undamped Hertz impact [s]: 2.868 (m*^2 / (R* E*^2 v))^(1/5).

    Exact constant: 2 (15/16)^(2/5) sqrt(pi) Gamma(2/5) / (5 Gamma(9/10)) = 2.8683
    (Johnson, *Contact Mechanics*, 1985, section 11.4).
    """
    v = check_range("velocity", v, 0.0, None, lo_open=True)
    c = 2.0 * (15.0 / 16.0) ** 0.4 * math.sqrt(math.pi) * math.gamma(0.4) / (5 * math.gamma(0.9))
    return c * (m_eff**2 / (r_eff * e_star**2 * v)) ** 0.2


def pair_tables(materials: list[Material], pairs: dict[tuple[int, int], PairCoefficients]):
    """Derived (nm, nm) tables: e_star, g_star, damp = 2 sqrt(5/6) beta, mu_s, mu_r, e.

    Pairs not set explicitly get the defaults of :class:`PairCoefficients`.
    """
    nm = len(materials)
    t = {k: np.zeros((nm, nm)) for k in ("e_star", "g_star", "damp", "mu_s", "mu_r", "e")}
    for i in range(nm):
        for j in range(nm):
            a, b = materials[i], materials[j]
            pc = pairs.get((i, j)) or pairs.get((j, i)) or PairCoefficients()
            t["e_star"][i, j] = effective_youngs_modulus(a, b)
            t["g_star"][i, j] = effective_shear_modulus(a, b)
            t["damp"][i, j] = DAMPING_FACTOR * beta_from_restitution(pc.restitution)
            t["mu_s"][i, j] = pc.static_friction
            t["mu_r"][i, j] = pc.rolling_friction
            t["e"][i, j] = pc.restitution
    return t
