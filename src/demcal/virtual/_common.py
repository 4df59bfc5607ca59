"""Shared set-up of the virtual tests: materials and pairs from the study's defaults,
user overrides, grain templates, progress lines and the chunked run loop.

Only this module and the test modules talk to the engine (``demcal.dem``)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping

import numpy as np

from demcal.errors import InputError

PLATES = ("steel", "rubber", "wheat")
SHAPES = ("sphere", "grain", "triad")


def resolve_pairs(pairs: Mapping | None = None) -> dict[str, dict[str, float]]:
    """The study's pair coefficients (``demcal.defaults.PAIRS``) with overrides.

    ``pairs`` maps ``"PAIR.PROPERTY"`` -> value (``{"wheat-steel.restitution": 0.45}``),
    or ``PAIR`` -> ``{PROPERTY: value}``. Unknown pairs or properties raise
    :class:`~demcal.errors.InputError` listing the valid ones; values are range-checked
    by the engine's :class:`~demcal.dem.materials.PairCoefficients`.
    """
    from demcal.defaults import PAIRS, parse_override

    out = {k: dict(v) for k, v in PAIRS.items()}
    for key, value in (pairs or {}).items():
        if isinstance(value, Mapping):
            items = [(f"{key}.{p}", v) for p, v in value.items()]
        else:
            items = [(key, value)]
        for k, v in items:
            pair, prop, val = parse_override(f"{k}={v}")
            out[pair][prop] = val
    return out


def check_plate(plate: str) -> str:
    if plate not in PLATES:
        raise InputError("plate", f"unknown plate material {plate!r}; valid: {', '.join(PLATES)}")
    return plate


def check_shape(shape: str, allowed=SHAPES) -> str:
    if shape not in allowed:
        raise InputError("shape", f"unknown shape {shape!r}; valid: {', '.join(allowed)}")
    return shape


def new_builder(shear_modulus: float | None, pairs: Mapping | None, rolling_model="standard",
                domain=None, **kw):
    """A :class:`demcal.dem.ModelBuilder` with wheat, steel and rubber and the three wheat
    pairs set. The wheat shear modulus defaults to
    ``demcal.defaults.WHEAT_SIMULATION_SHEAR_MODULUS`` (the reduced modulus of calibration
    runs). Returns ``(builder, resolved_pairs, wheat_shear_modulus)``."""
    from demcal.defaults import MATERIALS, WHEAT_SIMULATION_SHEAR_MODULUS
    from demcal.dem import Material, ModelBuilder
    from demcal.errors import check_range

    g = WHEAT_SIMULATION_SHEAR_MODULUS if shear_modulus is None else shear_modulus
    g = check_range("shear_modulus", g, 0.0, lo_open=True)
    resolved = resolve_pairs(pairs)
    b = ModelBuilder(rolling_model=rolling_model, domain=domain, **kw)
    for name, m in MATERIALS.items():
        gm = g if name == "wheat" else m["shear_modulus"]
        b.add_material(Material(name, shear_modulus=gm, poisson_ratio=m["poisson_ratio"],
                                density=m["density"]))
    for pair, props in resolved.items():
        a, c = pair.split("-")
        b.set_pair(a, c, **props)
    return b, resolved, g


def equivalent_sphere_radius(grain) -> float:
    """Radius of the sphere of the grain's (union) volume [m]: the single-sphere stand-in
    of the bench tests' verification runs."""
    return float((3.0 * grain.union_volume() / (4.0 * math.pi)) ** (1.0 / 3.0))


def triad(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Three equal touching spheres in a flat triangle (body frame, z up): a body that
    cannot roll on a plane, the verification body of the slip test."""
    a = np.radians([90.0, 210.0, 330.0])
    d = 2.0 * radius / math.sqrt(3.0)  # centre-to-centroid distance of touching spheres
    c = np.column_stack([d * np.cos(a), d * np.sin(a), np.zeros(3)])
    return c, np.full(3, radius)


def body_shape(shape: str, grain=None):
    """Sphere centres and radii (body frame) of a bench-test body: ``grain`` the study
    grain (or ``grain``), ``sphere`` its equal-volume sphere, ``triad`` three spheres of
    that radius / 2^(1/3)... scaled to the same volume (flat, non-rolling)."""
    from demcal.grain import GrainModel

    g = grain if grain is not None else GrainModel.study()
    if shape == "grain":
        return g.centres.copy(), g.radii.copy()
    r = equivalent_sphere_radius(g)
    if shape == "sphere":
        return np.zeros((1, 3)), np.array([r])
    if shape == "triad":
        return triad(r / 3.0 ** (1.0 / 3.0))  # same total sphere volume
    raise InputError("shape", f"unknown shape {shape!r}; valid: {', '.join(SHAPES)}")


class Progress:
    """Progress lines on stderr (never stdout): simulated time, grains inserted, kinetic
    energy. ``sink``: None = silent, True = stderr, or a callable(dict)."""

    def __init__(self, sink, label: str, every_s: float = 2.0):
        self.sink = sink
        self.label = label
        self.every = every_s
        self.t0 = time.perf_counter()
        self.last = -math.inf

    def __call__(self, info: dict, force: bool = False):
        if not self.sink:
            return
        now = time.perf_counter()
        if not force and now - self.last < self.every:
            return
        self.last = now
        info = dict(info, wall_s=now - self.t0, test=self.label)
        if callable(self.sink):
            self.sink(info)
            return
        parts = [f"t={info.get('t', 0.0):.3f} s"]
        if "n_bodies" in info:
            parts.append(f"grains={info['n_bodies']}")
        if "kinetic" in info:
            parts.append(f"KE={info['kinetic']:.3e} J")
        for k in ("angle_deg", "note"):
            if k in info:
                parts.append(f"{k}={info[k]}")
        parts.append(f"wall={info['wall_s']:.0f} s")
        print(f"[{self.label}] " + "  ".join(parts), file=sys.stderr, flush=True)


def kinetic_energy(sim) -> float:
    d = sim.diagnostics()
    return float(d.get("kinetic_translational", 0.0) + d.get("kinetic_rotational", 0.0))
