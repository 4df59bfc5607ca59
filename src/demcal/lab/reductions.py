"""Bench-test reductions: repeated raw readings -> coefficient mean, SD and 95 % interval.

Every reduction converts each reading to a coefficient first, then summarises
(mean, sample SD with ddof = 1, two-sided 95 % Student-t interval of the mean:
mean +- t_{0.975, n-1} SD / sqrt(n)).

- static friction, inclined-plane slip: mu_s = tan(theta) (theta [deg] the slip angle);
- restitution, free fall: e = sqrt(h_rebound / h_drop) (heights in the same unit; the
  study's paper prints the ratio upside down, which would give e > 1);
- rolling friction, incline roll (energy balance
  m g sin(theta) S = mu_r m g cos(theta) S + mu_r m g L):
  mu_r = S sin(theta) / (S cos(theta) + L), S slope length, L horizontal roll distance;
- grain true density = m_1000 / (1000 V), V the ellipsoid volume pi/6 L W T.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from demcal.errors import InputError, check_range, range_text

#: below this a cereal "particle density" [kg/m3] looks like a bulk density
BULK_DENSITY_SUSPECT_BELOW = 1100.0


@dataclass(frozen=True)
class Reduction:
    """Summary of repeated readings: mean, SD (ddof=1), n, 95 % CI of the mean (lo, hi)."""

    mean: float
    sd: float
    n: int
    ci95: tuple[float, float] | None
    values: tuple[float, ...] = ()

    def to_dict(self):
        sd = self.sd if math.isfinite(self.sd) else None
        return {"mean": self.mean, "sd": sd, "n": self.n,
                "ci95": None if self.ci95 is None else list(self.ci95),
                "values": list(self.values)}


def summarize(values, field="values") -> Reduction:
    """Mean, SD and 95 % t-interval of finite readings."""
    from scipy import stats

    x = _array(values, field)
    n = x.size
    with np.errstate(over="ignore", invalid="ignore"):
        m = float(x.mean())
        sd = float(x.std(ddof=1)) if n >= 2 else float("nan")
    if not math.isfinite(m) or (n >= 2 and not math.isfinite(sd)):
        raise InputError(field, "the readings are too large to summarise (their mean or SD "
                         "overflows a float)")
    if n < 2:
        return Reduction(m, float("nan"), n, None, tuple(map(float, x)))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return Reduction(m, sd, n, (m - half, m + half), tuple(map(float, x)))


def _array(values, field, lo=None, hi=None, lo_open=False, hi_open=False, unit=""):
    """Readings as a flat float array; InputError naming ``field``, the accepted range and
    the first reading outside it (NaN and infinities are outside every range)."""
    rng = range_text(lo, hi, lo_open, hi_open) + (f" {unit}" if unit else "")
    if values is None:
        raise InputError(field, f"expected numbers in {rng}, got None")
    try:
        x = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    except (TypeError, ValueError, OverflowError):
        raise InputError(field, f"readings must be numbers in {rng}, got {values!r:.60}"
                         ) from None
    if x.size == 0:
        raise InputError(field, f"need at least one reading (a finite number in {rng})")
    bad = ~np.isfinite(x)
    if lo is not None:
        bad |= (x <= lo) if lo_open else (x < lo)
    if hi is not None:
        bad |= (x >= hi) if hi_open else (x > hi)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(field, f"every reading must be a finite number in {rng}; reading "
                         f"{i + 1} is {x[i]:g}")
    return x


def _per_reading(a: np.ndarray, field: str, n: int, what: str) -> np.ndarray:
    """``a`` (one value, or one per ``what`` reading) broadcast to ``n`` readings."""
    if a.size not in (1, n):
        raise InputError(field, f"give one value, or one per {what} ({n}); got {a.size}")
    return np.broadcast_to(a, (n,))


def static_friction(angles_deg) -> Reduction:
    """mu_s = tan(theta) from slip angles theta [deg], 0 < theta < 90."""
    th = _array(angles_deg, "angles_deg", 0.0, 90.0, True, True, "deg")
    return summarize(np.tan(np.radians(th)), "angles_deg")


def restitution(h_drop, h_rebound) -> Reduction:
    """e = sqrt(h_rebound / h_drop); ``h_drop`` scalar or one per rebound reading."""
    hr = _array(h_rebound, "h_rebound", 0.0)
    hd = _per_reading(_array(h_drop, "h_drop", 0.0, lo_open=True), "h_drop", hr.size,
                      "rebound height")
    if np.any(hr > hd):
        i = int(np.flatnonzero(hr > hd)[0])
        raise InputError("h_rebound", f"reading {i + 1}: the rebound height ({hr[i]:g}) "
                         f"exceeds the drop height ({hd[i]:g}), so e > 1; accepted: 0 <= "
                         "rebound <= drop. Are the two heights swapped?")
    return summarize(np.sqrt(hr / hd), "h_rebound")


def rolling_friction(theta_deg, S, L) -> Reduction:
    """mu_r = S sin(theta) / (S cos(theta) + L) per reading; S, L same unit."""
    L = _array(L, "L", 0.0)
    th = _per_reading(_array(theta_deg, "theta_deg", 0.0, 90.0, True, True, "deg"),
                      "theta_deg", L.size, "roll distance")
    S = _per_reading(_array(S, "S", 0.0, lo_open=True), "S", L.size, "roll distance")
    t = np.radians(th)
    with np.errstate(over="ignore"):  # L/S -> inf for huge L or tiny S: mu_r -> 0, exact
        ratio = L / S
    return summarize(np.sin(t) / (np.cos(t) + ratio), "L")


@dataclass
class GrainFigures:
    """Grain figures (SI): single-grain mass [kg], ellipsoid volume [m3], true density
    [kg/m3] (a Reduction over the 1000-grain mass samples), bulk porosity, warnings."""

    grain_mass_kg: float
    volume_m3: float
    true_density: Reduction
    bulk_density: float | None
    porosity: float | None
    particle_density_given: float | None
    warnings: list[str] = field(default_factory=list)

    def to_dict(self):
        return {"grain_mass_kg": self.grain_mass_kg, "volume_m3": self.volume_m3,
                "true_density_kg_m3": self.true_density.to_dict(),
                "bulk_density_kg_m3": self.bulk_density, "porosity": self.porosity,
                "particle_density_given_kg_m3": self.particle_density_given,
                "warnings": list(self.warnings)}


def check_particle_density(density, field="density") -> str | None:
    """A warning text when a cereal "particle density" [kg/m3] looks like a bulk density."""
    d = float(density)
    if d < BULK_DENSITY_SUSPECT_BELOW:
        return (f"{field} = {d:g} kg/m3 is below {BULK_DENSITY_SUSPECT_BELOW:g} kg/m3: for a "
                "cereal kernel this looks like a bulk density (grains plus voids), not the "
                "kernel's true density (typically 1300-1400 kg/m3 for wheat)")
    return None


def grain_figures(thousand_grain_mass_g, length_mm, width_mm, thickness_mm,
                  particle_density=None, bulk_density=None, warn=True,
                  volume_mm3=None) -> GrainFigures:
    """True density of a kernel from its 1000-grain mass and tri-axial sizes.

    rho = (m_1000 / 1000) / V, V = pi/6 L W T (ellipsoid with axes L, W, T).
    ``thousand_grain_mass_g`` may hold several samples [g]; sizes are means [mm].
    ``volume_mm3``, a measured kernel volume (e.g. by gas pycnometry or liquid
    displacement, per grain) replaces the ellipsoid when given.
    ``particle_density`` [kg/m3], a density someone calls the particle density, is checked
    (:func:`check_particle_density`); ``bulk_density`` [kg/m3] gives the bed porosity
    1 - rho_bulk / rho_true.
    """
    m = _array(thousand_grain_mass_g, "thousand_grain_mass_g", 0.0, lo_open=True, unit="g")
    dims = []
    for v, n in ((length_mm, "length_mm"), (width_mm, "width_mm"),
                 (thickness_mm, "thickness_mm")):
        a = _array(v, n, 0.0, lo_open=True, unit="mm")
        if a.size != 1:
            raise InputError(n, f"expected one mean size, got {a.size} values")
        dims.append(float(a[0]))
    if volume_mm3 is None:
        with np.errstate(over="ignore", under="ignore"):
            vol = math.pi / 6 * dims[0] * dims[1] * dims[2] * 1e-9
        where = "length_mm"
    else:
        a = _array(volume_mm3, "volume_mm3", 0.0, lo_open=True, unit="mm3")
        if a.size != 1:
            raise InputError("volume_mm3", f"expected one volume, got {a.size} values")
        vol = float(a[0]) * 1e-9
        where = "volume_mm3"
    if not 0.0 < vol < math.inf:
        raise InputError(where, f"the kernel volume comes out as {vol:g} m3: the sizes are "
                         "beyond floating-point range")
    if particle_density is not None:
        particle_density = check_range("particle_density", particle_density, 0.0,
                                       lo_open=True, finite=True)
    if bulk_density is not None:
        bulk_density = check_range("bulk_density", bulk_density, 0.0, lo_open=True,
                                   finite=True)
    with np.errstate(over="ignore", under="ignore"):
        per = m * 1e-3 / 1000 / vol
    if not np.all(np.isfinite(per) & (per > 0)):
        raise InputError("thousand_grain_mass_g", "the true density comes out beyond "
                         "floating-point range for these masses and sizes")
    rho = summarize(per, "thousand_grain_mass_g")
    notes = []
    if rho.mean < BULK_DENSITY_SUSPECT_BELOW and volume_mm3 is None:
        notes.append(f"the ellipsoid estimate of the true density, {rho.mean:.0f} kg/m3, is "
                     "below typical wheat kernel densities (1300-1400 kg/m3): the ellipsoid "
                     "pi/6 L W T overestimates the kernel volume (crease, tapered ends), or "
                     "the sizes and mass do not belong together")
    if particle_density is not None:
        w = check_particle_density(particle_density, "particle density")
        if w:
            notes.append(w)
    por = None
    if bulk_density is not None:
        if float(bulk_density) > rho.mean:
            raise InputError("bulk_density", f"{float(bulk_density):g} kg/m3 exceeds the true "
                             f"density {rho.mean:.4g} kg/m3: a bed cannot be denser than its "
                             f"kernels (accepted: (0, {rho.mean:.4g}] kg/m3)")
        por = 1 - float(bulk_density) / rho.mean
        if por < 0.25:
            notes.append(f"bulk density {float(bulk_density):g} kg/m3 against the true density "
                         f"gives a porosity of {por:.2f}, implausibly low for a grain bed "
                         "(about 0.35-0.45)")
    if warn:
        for w in notes:
            warnings.warn(w, UserWarning, stacklevel=2)
    return GrainFigures(float(m.mean() * 1e-6), vol, rho,
                        None if bulk_density is None else float(bulk_density), por,
                        None if particle_density is None else float(particle_density), notes)
