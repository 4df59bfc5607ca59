"""The study's embedded defaults: materials, contact pairs and the grain (SI units).

Facts from the 2025 wheat study (``data/study2025``, see ``../shared/paper``) unless noted.
Every virtual test and campaign starts from these and overrides what the user sets.

Notes
-----
- The study's wheat "density" (870 kg/m3) is the measured *bulk* density. A kernel's
  true density is used for DEM: 1350 kg/m3, the value the engine benchmark specifies
  (typical of wheat kernels, 1300-1400 kg/m3 in the agricultural-engineering literature).
- The study's wheat shear modulus is 5.01e8 Pa (Wang et al. 2024). Calibration
  simulations conventionally reduce it; the reference funnel case uses 1e7 Pa.
"""

from __future__ import annotations

# material -> (shear_modulus [Pa], poisson_ratio [-], density [kg/m3])
MATERIALS: dict[str, dict[str, float]] = {
    "wheat": {"shear_modulus": 5.01e8, "poisson_ratio": 0.29, "density": 1350.0},
    "steel": {"shear_modulus": 7.9e10, "poisson_ratio": 0.30, "density": 7865.0},
    "rubber": {"shear_modulus": 1.0e9, "poisson_ratio": 0.48, "density": 1380.0},
}

#: wheat shear modulus used by calibration simulations (reduced, as in the reference case)
WHEAT_SIMULATION_SHEAR_MODULUS = 1.0e7

#: bench-measured contact coefficients (table02_04): pair -> property -> value
PAIRS: dict[str, dict[str, float]] = {
    "wheat-wheat": {"static_friction": 0.53, "restitution": 0.52, "rolling_friction": 0.08},
    "wheat-steel": {"static_friction": 0.494, "restitution": 0.472, "rolling_friction": 0.113},
    "wheat-rubber": {"static_friction": 0.622, "restitution": 0.419, "rolling_friction": 0.137},
}

PAIR_PROPERTIES = ("static_friction", "restitution", "rolling_friction")

#: the grain (grain_and_repose.toml): tri-axial sizes, mean and SD [m]
GRAIN = {
    "length": (7.02e-3, 0.15e-3),
    "width": (3.50e-3, 0.12e-3),
    "thickness": (3.12e-3, 0.10e-3),
    "spheres": 7,
    "sphere_radius_range": (0.9e-3, 1.4e-3),
    "thousand_grain_mass": 39.8e-3,  # kg
}

#: the physical angle of repose (10 repeats)
MEASURED_ANGLE_DEG = 28.30
MEASURED_ANGLE_SD_DEG = 0.25
MEASURED_ANGLE_N = 10


def pair_name(a: str, b: str) -> str:
    """Canonical pair name: ``wheat-steel`` (particle material first, then alphabetical)."""
    if a == b:
        return f"{a}-{a}"
    if a == "wheat":
        return f"{a}-{b}"
    if b == "wheat":
        return f"{b}-{a}"
    return "-".join(sorted((a, b)))


def parse_override(text: str) -> tuple[str, str, float]:
    """Parse ``PAIR.PROPERTY=VALUE`` (e.g. ``wheat-steel.restitution=0.45``).

    Raises :class:`demcal.errors.InputError` listing the valid pairs and properties, or
    naming ``PAIR.PROPERTY`` and its accepted range (restitution in (0, 1], friction
    coefficients in [0, inf); NaN and infinities refused).
    """
    from demcal.errors import InputError, check_range

    text = str(text)
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise InputError("--set", f"expected PAIR.PROPERTY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    pair, prop = key.strip().rsplit(".", 1)
    if pair not in PAIRS:
        raise InputError("--set", f"unknown pair {pair!r}; valid pairs: {', '.join(PAIRS)}")
    if prop not in PAIR_PROPERTIES:
        raise InputError(
            "--set", f"unknown property {prop!r}; valid properties: {', '.join(PAIR_PROPERTIES)}"
        )
    if prop == "restitution":
        v = check_range(f"{pair}.{prop}", value.strip(), 0.0, 1.0, lo_open=True, finite=True)
    else:
        v = check_range(f"{pair}.{prop}", value.strip(), 0.0, finite=True)
    return pair, prop, v


def parse_sets(texts: list[str] | None) -> dict[str, float]:
    """Several ``--set`` texts, each checked by :func:`parse_override`:
    ``["wheat-steel.restitution=0.45", ...]`` -> ``{"wheat-steel.restitution": 0.45}``."""
    out = {}
    for t in texts or []:
        pair, prop, v = parse_override(t)
        out[f"{pair}.{prop}"] = v
    return out
