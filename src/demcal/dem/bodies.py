"""Mass properties of multi-sphere bodies: the union of overlapping spheres.

The mass of a clump is that of the *union* of its spheres, not the sum: two spheres
that overlap share their lens once. :func:`union_mass_properties` integrates the
union exactly along rays and numerically over directions:

* every point of the union is owned by the first sphere (in input order) that
  contains it, so each point is counted once;
* for sphere i and a direction u from its centre c_i, the ray c_i + r u (0 <= r <= R_i)
  enters and leaves each earlier sphere j at the roots of
  r^2 - 2 r u.(c_j - c_i) + |c_j - c_i|^2 - R_j^2 = 0; the parts of [0, R_i] outside
  all earlier spheres are a few intervals, on which the radial moments
  int r^2 dr, int r^3 dr, int r^4 dr are exact polynomials;
* the directions are a product rule: Gauss-Legendre in cos(theta) times the uniform
  (trapezoid, spectrally accurate for periodic functions) rule in phi.

The integrand over directions is continuous (it has kinks along the circles where
spheres intersect), so the error falls like the square of the angular step: with
the default 160 x 320 directions the mass and inertia of the 7-sphere grain are
within about 1e-5 of a 10^8-sample reference, in a few milliseconds.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from demcal.errors import InputError, check_range

__all__ = ["union_mass_properties", "principal_frame", "union_volume"]


@njit(cache=True)
def _union_moments_kernel(centres, radii, mu, wmu, n_phi, out):
    """Accumulate volume moments of the union into out (10,).

    out = [V, Sx, Sy, Sz, Sxx, Syy, Szz, Sxy, Sxz, Syz] (volume integrals of 1, x, xx...).
    """
    ns = centres.shape[0]
    lo = np.empty(ns)
    hi = np.empty(ns)
    dphi = 2.0 * math.pi / n_phi
    for i in range(ns):
        ci0, ci1, ci2 = centres[i, 0], centres[i, 1], centres[i, 2]
        ri = radii[i]
        # is sphere i entirely inside an earlier sphere? then it owns nothing
        inside = False
        for j in range(i):
            dx = centres[j, 0] - ci0
            dy = centres[j, 1] - ci1
            dz = centres[j, 2] - ci2
            if math.sqrt(dx * dx + dy * dy + dz * dz) + ri <= radii[j]:
                inside = True
        if inside:
            continue
        for a in range(mu.shape[0]):
            ct = mu[a]
            st = math.sqrt(max(0.0, 1.0 - ct * ct))
            for b in range(n_phi):
                ph = (b + 0.5) * dphi
                ux = st * math.cos(ph)
                uy = st * math.sin(ph)
                uz = ct
                w = wmu[a] * dphi
                # excluded intervals from earlier spheres
                k = 0
                for j in range(i):
                    dx = centres[j, 0] - ci0
                    dy = centres[j, 1] - ci1
                    dz = centres[j, 2] - ci2
                    bb = ux * dx + uy * dy + uz * dz
                    cc = dx * dx + dy * dy + dz * dz - radii[j] * radii[j]
                    disc = bb * bb - cc
                    if disc <= 0.0:
                        continue
                    sq = math.sqrt(disc)
                    r0 = max(bb - sq, 0.0)
                    r1 = min(bb + sq, ri)
                    if r1 > r0:
                        # insertion sort by start
                        p = k
                        while p > 0 and lo[p - 1] > r0:
                            lo[p] = lo[p - 1]
                            hi[p] = hi[p - 1]
                            p -= 1
                        lo[p] = r0
                        hi[p] = r1
                        k += 1
                # owned = [0, ri] minus union of [lo, hi]
                i2 = 0.0
                i3 = 0.0
                i4 = 0.0
                cur = 0.0
                for p in range(k + 1):
                    if p < k:
                        s_end = lo[p]
                    else:
                        s_end = ri
                    if s_end > cur:
                        i2 += (s_end**3 - cur**3) / 3.0
                        i3 += (s_end**4 - cur**4) / 4.0
                        i4 += (s_end**5 - cur**5) / 5.0
                    if p < k and hi[p] > cur:
                        cur = hi[p]
                if i2 == 0.0:
                    continue
                # x = c + r u:  int 1 -> i2, int x -> c i2 + u i3,
                # int x x^T -> c c^T i2 + (c u^T + u c^T) i3 + u u^T i4
                out[0] += w * i2
                out[1] += w * (ci0 * i2 + ux * i3)
                out[2] += w * (ci1 * i2 + uy * i3)
                out[3] += w * (ci2 * i2 + uz * i3)
                out[4] += w * (ci0 * ci0 * i2 + 2.0 * ci0 * ux * i3 + ux * ux * i4)
                out[5] += w * (ci1 * ci1 * i2 + 2.0 * ci1 * uy * i3 + uy * uy * i4)
                out[6] += w * (ci2 * ci2 * i2 + 2.0 * ci2 * uz * i3 + uz * uz * i4)
                out[7] += w * (ci0 * ci1 * i2 + (ci0 * uy + ci1 * ux) * i3 + ux * uy * i4)
                out[8] += w * (ci0 * ci2 * i2 + (ci0 * uz + ci2 * ux) * i3 + ux * uz * i4)
                out[9] += w * (ci1 * ci2 * i2 + (ci1 * uz + ci2 * uy) * i3 + uy * uz * i4)


def _check_spheres(centres, radii):
    c = np.asarray(centres, dtype=np.float64)
    if c.ndim == 1 and c.shape == (3,):
        c = c[None, :]
    r = np.atleast_1d(np.asarray(radii, dtype=np.float64))
    if c.ndim != 2 or c.shape[1] != 3 or len(c) == 0:
        raise InputError("centres", f"expected an (n >= 1, 3) array, got shape {c.shape}")
    if r.shape != (len(c),):
        raise InputError("radii", f"expected {len(c)} radii, got shape {r.shape}")
    if not np.all(np.isfinite(c)):
        raise InputError("centres", "must be finite")
    for k, v in enumerate(r):
        check_range(f"radii[{k}]", v, 0.0, lo_open=True)
    return c, r


@functools.lru_cache(maxsize=8)
def _directions(n_theta):
    """The Gauss-Legendre rule in cos(theta), read-only (computed once per process:
    numpy's eigenvalue route costs about 10 ms at n = 160)."""
    mu, wmu = np.polynomial.legendre.leggauss(n_theta)
    mu.flags.writeable = False
    wmu.flags.writeable = False
    return mu, wmu


@functools.lru_cache(maxsize=256)
def _moments_cached(c_bytes, r_bytes, n, n_theta):
    c = np.frombuffer(c_bytes, dtype=np.float64).reshape(n, 3)
    r = np.frombuffer(r_bytes, dtype=np.float64)
    ref = c.mean(axis=0)  # integrate about a nearby point: less cancellation
    out = np.zeros(10)
    if n == 1:
        # one sphere: exact
        v = 4.0 / 3.0 * math.pi * r[0] ** 3
        out[0] = v
        out[4:7] = v * r[0] ** 2 / 5.0
    else:
        mu, wmu = _directions(n_theta)
        _union_moments_kernel(c - ref, r, mu, wmu, 2 * n_theta, out)
    out.flags.writeable = False
    ref.flags.writeable = False
    return out, ref


def _moments(centres, radii, n_theta):
    """The union's ten volume moments about ``ref``, the centres' mean, and ``ref``.

    A shape is integrated once per process (an LRU cache keyed by its exact centres,
    radii and rule): a model builds each template's mass properties while describing
    the particle and again while making the template, about 27 ms each for the 7-sphere
    grain. The arrays returned are read-only; callers copy before changing them."""
    n_theta = int(n_theta)
    if n_theta < 4:
        raise InputError("n_theta", f"must be >= 4, got {n_theta}")
    c, r = _check_spheres(centres, radii)
    c = np.ascontiguousarray(c)
    r = np.ascontiguousarray(r)
    out, ref = _moments_cached(c.tobytes(), r.tobytes(), len(c), n_theta)
    return out.copy(), ref.copy()


def union_volume(centres, radii, n_theta=160):
    """Volume [m^3] of the union of spheres (see the module docstring for the method)."""
    out, _ = _moments(centres, radii, n_theta)
    return float(out[0])


def union_mass_properties(centres, radii, density, n_theta=160):
    """Mass, centre of mass and inertia tensor of a union of overlapping spheres.

    Parameters
    ----------
    centres : (n, 3) [m]
        Sphere centres in the body frame.
    radii : (n,) [m]
        Sphere radii (> 0).
    density : float [kg/m^3]
        Uniform density (> 0).
    n_theta : int
        Gauss-Legendre points in cos(theta); 2*n_theta points in phi.

    Returns
    -------
    mass : float [kg]
        density * volume of the union.
    com : (3,) [m]
        Centre of mass in the body frame.
    inertia : (3, 3) [kg m^2]
        Inertia tensor about the centre of mass, I = int rho (|x|^2 1 - x x^T) dV.
    """
    rho = check_range("density", density, 0.0, lo_open=True)
    out, ref = _moments(centres, radii, n_theta)
    vol = out[0]
    first = out[1:4]
    s2 = np.array(
        [
            [out[4], out[7], out[8]],
            [out[7], out[5], out[9]],
            [out[8], out[9], out[6]],
        ]
    )
    com_rel = first / vol
    # second moments about the centre of mass (parallel-axis shift)
    s2c = s2 - vol * np.outer(com_rel, com_rel)
    inertia = rho * (np.trace(s2c) * np.eye(3) - s2c)
    inertia = 0.5 * (inertia + inertia.T)
    return float(rho * vol), com_rel + ref, inertia


def principal_frame(inertia):
    """Principal moments and axes of an inertia tensor.

    Returns
    -------
    moments : (3,) [kg m^2]
        Ascending principal moments.
    axes : (3, 3)
        Rotation matrix whose columns are the principal axes, right-handed
        (det = +1), so that ``inertia = axes @ diag(moments) @ axes.T``.
    """
    j = np.asarray(inertia, dtype=np.float64)
    if j.shape != (3, 3) or not np.all(np.isfinite(j)):
        raise InputError("inertia", f"expected a finite (3, 3) array, got shape {j.shape}")
    if not np.allclose(j, j.T, rtol=1e-9, atol=1e-12 * max(np.abs(j).max(), 1e-300)):
        raise InputError("inertia", "must be symmetric")
    moments, axes = np.linalg.eigh(0.5 * (j + j.T))
    # deterministic sign: largest component of each axis positive, then right-handed
    for k in range(3):
        if axes[np.argmax(np.abs(axes[:, k])), k] < 0.0:
            axes[:, k] = -axes[:, k]
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    return moments, axes
