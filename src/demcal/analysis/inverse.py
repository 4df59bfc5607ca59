"""Inverse solve of a fitted response surface: which factor settings give a target?

A second-order surface meets a target on a (k-1)-dimensional level set (the "ridge"):
many combinations give the same angle of repose. Along any one coordinate, with the
others held, a second-order polynomial is at most quadratic, ``a x^2 + b x + c``; its
coefficients follow exactly from three evaluations (x = -1, 0, 1), and its roots are
points of the level set. Sampling the other coordinates uniformly in the box and solving
for the remaining one gives points of the ridge inside the box.

- ``nearest_``: the point of the level set nearest ``reference`` (Euclidean distance in
  coded units, i.e. a ridge-regularised solution), from SLSQP started at the closest
  ridge points;
- ``mean_random_``: the mean of ``n_random`` random ridge points, as the study averaged
  1000 MATLAB solutions. The mean of points on a curved level set is in general *not* on
  it: ``mean_random_response_`` reports the surface's value there;
- ``extrapolated_``: True when no solution lies inside the box (the nearest solution
  is then sought outside it and must not be trusted).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demcal.errors import InputError


@dataclass
class InverseResult:
    """Solutions of ``surface(x) = target`` (coded units, shape ``(m, k)`` / ``(k,)``)."""

    target: float
    ridge_: np.ndarray
    nearest_: np.ndarray | None
    nearest_response_: float | None
    nearest_distance_: float | None
    mean_random_: np.ndarray | None
    mean_random_response_: float | None
    random_: np.ndarray
    extrapolated_: bool
    reachable_range_: tuple[float, float]
    reference: np.ndarray

    def to_dict(self):
        f = lambda a: None if a is None else [float(v) for v in np.atleast_1d(a)]
        return {
            "target": self.target,
            "n_ridge_points": int(len(self.ridge_)),
            "nearest": f(self.nearest_),
            "nearest_response": self.nearest_response_,
            "nearest_distance": self.nearest_distance_,
            "mean_random": f(self.mean_random_),
            "mean_random_response": self.mean_random_response_,
            "n_random": int(len(self.random_)),
            "extrapolated": bool(self.extrapolated_),
            "reachable_range": list(self.reachable_range_),
            "reference": f(self.reference),
        }


def _axis_roots(f, pts, axis, target, lo, hi):
    """Roots in [lo, hi] of f along ``axis`` through each row of ``pts``.

    Returns ``(owner, points)``: for each root, the row of ``pts`` it came from, and the
    root point itself (``(m, k)``).
    """
    n, k = pts.shape
    P = np.repeat(pts[:, None, :], 3, axis=1)
    P[:, 0, axis], P[:, 1, axis], P[:, 2, axis] = -1.0, 0.0, 1.0
    v = f(P.reshape(-1, k)).reshape(-1, 3) - target
    a = (v[:, 0] + v[:, 2]) / 2 - v[:, 1]
    b = (v[:, 2] - v[:, 0]) / 2
    c = v[:, 1]
    lin = np.abs(a) < 1e-12 * (np.abs(b) + np.abs(c) + 1)
    disc = b**2 - 4 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.sqrt(np.where(disc >= 0, disc, np.nan))
        r1 = np.where(lin, -c / b, (-b - s) / (2 * a))
        r2 = np.where(lin, np.nan, (-b + s) / (2 * a))
    owner, roots = [], []
    for r in (r1, r2):
        ok = np.isfinite(r) & (r >= lo[axis] - 1e-12) & (r <= hi[axis] + 1e-12)
        q = pts[ok].copy()
        q[:, axis] = np.clip(r[ok], lo[axis], hi[axis])
        owner.append(np.flatnonzero(ok))
        roots.append(q)
    return np.concatenate(owner), np.vstack(roots)


def inverse_solve(surface, target, bounds=(-1, 1), reference=None, n_random=1000,
                  random_state=None) -> InverseResult:
    """Solve ``surface.predict(x) = target`` in the coded box (see module docstring).

    Parameters
    ----------
    surface : fitted ResponseSurface (in coded units).
    target : response to reach (e.g. 28.30 deg).
    bounds : (low, high) scalars or (k,) arrays, the design box in coded units.
    reference : (k,) coded point to stay near (e.g. the bench-measured values); default
        the box centre.
    n_random : how many random solutions to average.
    random_state : int or numpy Generator.
    """
    from scipy.optimize import minimize

    k = len(surface.names_)
    lo = np.broadcast_to(np.asarray(bounds[0], dtype=float), (k,)).copy()
    hi = np.broadcast_to(np.asarray(bounds[1], dtype=float), (k,)).copy()
    if np.any(hi <= lo):
        raise InputError("bounds", "upper bounds must exceed lower bounds")
    target = float(target)
    ref = np.zeros(k) if reference is None else np.asarray(reference, dtype=float).ravel()
    if ref.shape != (k,):
        raise InputError("reference", f"expected {k} coded values")
    rng = np.random.default_rng(random_state)
    f = lambda x: surface.predict(np.atleast_2d(x))

    # reachable range on a dense sample of the box (for messages and the report)
    probe = lo + (hi - lo) * rng.random((20000, k))
    vals = f(probe)
    reach = (float(vals.min()), float(vals.max()))

    # ridge: uniform points, each coordinate in turn solved for
    ridge = [_axis_roots(f, lo + (hi - lo) * rng.random((2000, k)), axis, target, lo, hi)[1]
             for axis in range(k)]
    ridge = np.vstack(ridge)

    # random solutions, drawn as a random-start solver would: a uniform start, a random
    # coordinate solved for, one of its roots picked at random; starts without a root
    # in the box are discarded
    rand = np.empty((0, k))
    for _ in range(200):
        if len(rand) >= n_random:
            break
        starts = lo + (hi - lo) * rng.random((4 * max(n_random, 1), k))
        axes = rng.integers(0, k, size=len(starts))
        got = []
        for ax in range(k):
            rows = np.flatnonzero(axes == ax)
            owner, pts = _axis_roots(f, starts[rows], ax, target, lo, hi)
            if len(owner) == 0:
                continue
            pick = rng.permutation(len(owner))  # random order, then first root per start
            _, first = np.unique(owner[pick], return_index=True)
            got.append(np.column_stack([rows[owner[pick][first]], pts[pick][first]]))
        if got:
            g = np.vstack(got)
            g = g[np.argsort(g[:, 0], kind="stable")]  # back to draw order
            rand = np.vstack([rand, g[:, 1:]])
    rand = rand[:n_random]

    def nearest(box):
        cons = [{"type": "eq", "fun": lambda x: f(x)[0] - target}]
        starts = ridge if len(ridge) else (lo + (hi - lo) * rng.random((50, k)))
        order = np.argsort(np.linalg.norm(starts - ref, axis=1))[:10]
        best = None
        for x0 in starts[order]:
            res = minimize(lambda x: np.sum((x - ref) ** 2), x0, method="SLSQP",
                           constraints=cons, bounds=list(zip(lo, hi, strict=True)) if box else None,
                           options={"ftol": 1e-12, "maxiter": 200})
            if abs(f(res.x)[0] - target) < 1e-6 and (best is None or res.fun < best.fun):
                best = res
        return None if best is None else best.x

    inside = len(ridge) > 0
    x_near = nearest(box=True) if inside else nearest(box=False)
    extrap = not inside
    if x_near is not None and np.any((x_near < lo - 1e-9) | (x_near > hi + 1e-9)):
        extrap = True
    mean_rand = rand.mean(axis=0) if len(rand) else None
    return InverseResult(
        target=target,
        ridge_=ridge,
        nearest_=x_near,
        nearest_response_=None if x_near is None else float(f(x_near)[0]),
        nearest_distance_=None if x_near is None else float(np.linalg.norm(x_near - ref)),
        mean_random_=mean_rand,
        mean_random_response_=None if mean_rand is None else float(f(mean_rand)[0]),
        random_=rand,
        extrapolated_=bool(extrap),
        reachable_range_=reach,
        reference=ref,
    )
