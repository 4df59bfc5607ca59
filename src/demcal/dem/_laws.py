"""Contact laws: pure ``@njit(inline="always")`` functions, scalars in, a tuple out.

No loops over contacts, no allocation, no I/O. The contact helpers of ``_forces.py``
inline them. SI units throughout: metres, seconds, kilograms, newtons, radians.

Sign conventions of every law: ``n`` is the unit normal pointing from body j (or the
wall) toward body i; ``v`` is the velocity of i relative to j *at the contact point*;
returned forces act on i (j receives the opposite force); returned torques act on i.

Each law takes its model's parameter tuple first (a ``NamedTuple``: its class names the
law, its fields are the law's own parameters). The kernels are generic in that tuple:
Numba compiles, and caches on disk, one specialisation of them per combination of law
classes, so the law is chosen when the kernel is built, never per contact. To add a law:
write it (its parameter tuple and the function, with the signature of its kind below)
and add one line to :data:`NORMAL_LAWS` or :data:`ROLLING_LAWS`.

References
----------
- Hertz normal, Mindlin-Deresiewicz tangential stiffness, and the damping of EDEM's
  "Hertz-Mindlin (no slip)" model: EDEM Theory Reference Guide (DEM Solutions, 2011);
  Tsuji, Tanaka & Ishida, Powder Technol. 71 (1992) 239.
- Rolling resistance models, named after Ai, Chen, Rotter & Ooi, Powder Technol. 206
  (2011) 269: type A (directional constant torque, "rvd" here on the *relative*
  rolling velocity, LIGGGHTS ``rolling_friction cdt``) and type C (elastic-plastic
  spring-dashpot, "epsd"). EDEM's "standard" model is type A on each body's *own*
  angular velocity with the arm from the contact point to that body's centre of mass.
"""

import math
import warnings
from typing import NamedTuple

from numba import njit
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import overload

# Inlining one law at two call sites (pair and wall contacts) makes Numba's SSA pass
# warn about the scope of the inlined variables on Python 3.11 (numba issue 9489; the
# compiled code is right: the regression states reproduce bit for bit). Only those.
warnings.filterwarnings("ignore", message=r"variable '\w+_law_v\d+\S*' is not in scope",
                        category=NumbaIRAssumptionWarning)

#: below this half-width / overlap the step means of d^p use their Taylor series
STEP_MEAN_TAYLOR = 0.1


@njit(inline="always", cache=True)
def step_means(d, h):
    """Means of max(x, 0)^(3/2) [m^1.5] and max(x, 0)^(1/4) [m^0.25] over x uniform in
    [d - h, d + h], h >= 0 [m], and sqrt(d) (0 if d <= 0): ``(m32, m14, sqrt_d)``.

    Exact: (b^(p+1) - a^(p+1)) / ((p + 1) 2 h), a = max(d - h, 0), b = d + h > 0. Where
    the whole interval overlaps and h < 0.1 d, the series
    d^p sum_k C(p, k) x^k / (k + 1) over even k <= 6, x = h/d (relative error < 2e-11),
    avoids the cancellation of the exact form (and is the common case: a lasting
    contact)."""
    b = d + h
    if b <= 0.0:
        return 0.0, 0.0, 0.0
    sd = math.sqrt(d) if d > 0.0 else 0.0
    if h < STEP_MEAN_TAYLOR * d:
        x = h / d
        x2 = x * x
        m32 = d * sd * (1.0 + x2 * (0.125 + x2 * (0.0046875 + x2 * 0.0009765625)))
        m14 = math.sqrt(sd) * (1.0 - x2 * (0.03125 + x2 * (0.00751953125
                                                           + x2 * 0.0031890869140625)))
        return m32, m14, sd
    sb = math.sqrt(b)
    a = d - h
    fa32 = 0.0
    fa14 = 0.0
    if a > 0.0:
        sa = math.sqrt(a)
        fa32 = a * a * sa
        fa14 = a * math.sqrt(sa)
    return (b * b * sb - fa32) / (5.0 * h), (b * math.sqrt(sb) - fa14) / (2.5 * h), sd


@njit(inline="always", cache=True)
def step_mean_d32(d, h):
    """Mean of max(x, 0)^(3/2) over [d - h, d + h] (:func:`step_means`) [m^1.5]."""
    return step_means(d, h)[0]


@njit(inline="always", cache=True)
def step_mean_d14(d, h):
    """Mean of max(x, 0)^(1/4) over [d - h, d + h] (:func:`step_means`) [m^0.25]."""
    return step_means(d, h)[1]


# --- normal and tangential laws ----------------------------------------------------
#
# law(params, d, nx, ny, nz, vx, vy, vz, sx, sy, sz, r_eff, m_eff, e_star, g_star, damp,
#     mu_s, dt) -> (fn, ftx, fty, ftz, sx, sy, sz, s_n)


class HertzMindlin(NamedTuple):
    """Parameters of :func:`hertz_mindlin_law`: ``clip`` the total normal force at 0."""

    clip: bool


@njit(inline="always", cache=True)
def hertz_mindlin_law(
    p, d, nx, ny, nz, vx, vy, vz, sx, sy, sz, r_eff, m_eff, e_star, g_star, damp, mu_s, dt
):
    """Hertz normal force, EDEM damping, tangential spring with Coulomb cap, integrated
    over the step.

    Parameters (scalars)
    --------------------
    p : :class:`HertzMindlin` (``p.clip``: if True the total normal force is clipped at 0)
    d : overlap at the force time t_n [m] (> 0 in contact; <= 0 a contact that starts or
        ended within half a step: normal force only)
    n : unit normal j -> i
    v : relative velocity of i w.r.t. j at the contact point [m/s] (the leapfrog
        velocity v_{n-1/2})
    s : stored tangential displacement (spring state) [m]
    r_eff : R* [m]; m_eff : m* [kg] (whole-body masses); e_star : E* [Pa];
    g_star : G* [Pa]; damp : 2 sqrt(5/6) beta [-] (<= 0; ``materials.DAMPING_FACTOR``
    times ``materials.beta_from_restitution``); mu_s : static friction [-];
    dt : time step [s].

    Formulas (EDEM's Hertz-Mindlin no slip)
    ----------------------------------------
    F_n = 4/3 E* sqrt(R*) d^1.5 - 2 sqrt(5/6) beta sqrt(S_n m*) v_n,  S_n = 2 E* sqrt(R* d)
    F_t = -S_t s - 2 sqrt(5/6) beta sqrt(S_t m*) v_t,                 S_t = 8 G* sqrt(R* d)
    with |F_t| <= mu_s max(F_n, 0).

    Time discretisation of F_n (the kick from t_{n-1/2} to t_{n+1/2}):
    - the powers d^1.5 (spring) and d^0.25 (damping coefficient) are replaced by their
      means over the step, with the overlap moving at the present rate:
      d(tau) = d - v_n tau, |tau| <= dt/2 (:func:`step_mean_d32`, :func:`step_mean_d14`).
      A contact then receives the share of the step it really spends in contact;
      evaluated at t_n alone the impulse of its first and last steps depends on where
      the contact starts within the step, and the rebound spreads by +-5 % (e = 0.33,
      dt = 20 % of the Rayleigh step, wheat on steel at 1.7 m/s);
    - the damping acts on the mid-step velocity (v_{n-1/2} + v_{n+1/2}) / 2, solved for
      the pair alone (trapezoidal, implicit in this contact's own force):
      F_n = (F_spring + c v_n) / (1 + gamma),  c = damp sqrt(S_n m*) <= 0,
      gamma = -c dt / (2 m*). The lagging v_{n-1/2} over-damps the compression, and
      the rebound reads 4-5 % low at that step (0.315 for 0.33).
    Both converge to the point law as dt -> 0; together they recover e within 0.3 %
    at 20 % of the Rayleigh step over e = 0.1-0.9 (``tests/physics``). In a contact
    that lasts, gamma lowers the force by 1/(1 + gamma) (about 3 % for wheat at rest on
    wheat at that step, less as dt falls).

    The tangential spring (only while d > 0) is projected into the current tangent plane
    and rescaled to its old length (the contact frame rotates with the bodies) before the
    increment s += v_t dt. When the cap acts the spring is reset to s = -F_t / S_t (it
    holds exactly the sliding force).

    Returns
    -------
    (fn, ftx, fty, ftz, sx, sy, sz, s_n_stiff): normal force magnitude along n [N]
    (may be negative unless ``clip``: the damping may pull at the end of a contact),
    tangential force on i [N], new spring state [m], S_n [N/m] at d (0 if d <= 0).
    """
    vn = vx * nx + vy * ny + vz * nz
    h = 0.5 * dt * abs(vn)
    if h < STEP_MEAN_TAYLOR * d:
        # a lasting contact: the point law times the series of the step means
        # (d^1.5 (1 + x^2/8 + ...), d^0.25 (1 - x^2/32 - ...), x = h/d; see step_means)
        srd = math.sqrt(r_eff * d)
        s_n = 2.0 * e_star * srd
        f1 = 1.0
        f2 = 1.0
        if h > 1e-4 * d:  # below, the series terms are < 2e-9 of the point values
            x2 = (h / d) * (h / d)
            f1 += x2 * (0.125 + x2 * (0.0046875 + x2 * 0.0009765625))
            f2 -= x2 * (0.03125 + x2 * (0.00751953125 + x2 * 0.0031890869140625))
        f_spring = (2.0 / 3.0) * s_n * d * f1
        # EDEM: F^d = -2 sqrt(5/6) beta sqrt(S_n m*) v, beta <= 0 so damp <= 0
        c = damp * math.sqrt(s_n * m_eff) * f2
    else:
        # the contact starts, ends or is about to start within this step
        m32, m14, sd = step_means(d, h)
        sr = math.sqrt(r_eff)
        srd = sr * sd
        s_n = 2.0 * e_star * srd
        f_spring = (4.0 / 3.0) * e_star * sr * m32
        c = damp * math.sqrt(2.0 * e_star * sr * m_eff) * m14
    fn = (f_spring + c * vn) / (1.0 - 0.5 * c * dt / m_eff)
    if p.clip and fn < 0.0:
        fn = 0.0
    if d <= 0.0:
        return fn, 0.0, 0.0, 0.0, sx, sy, sz, 0.0
    s_t = 8.0 * g_star * srd
    vtx = vx - vn * nx
    vty = vy - vn * ny
    vtz = vz - vn * nz
    # rotate the spring into the current tangent plane, keeping its length
    s_old2 = sx * sx + sy * sy + sz * sz
    if s_old2 > 0.0:
        sdn = sx * nx + sy * ny + sz * nz
        sx -= sdn * nx
        sy -= sdn * ny
        sz -= sdn * nz
        s_new2 = sx * sx + sy * sy + sz * sz
        if s_new2 > 0.0:
            f = math.sqrt(s_old2 / s_new2)
            sx *= f
            sy *= f
            sz *= f
    sx += vtx * dt
    sy += vty * dt
    sz += vtz * dt
    gt = damp * math.sqrt(s_t * m_eff)
    ftx = -s_t * sx + gt * vtx
    fty = -s_t * sy + gt * vty
    ftz = -s_t * sz + gt * vtz
    cap = mu_s * fn if fn > 0.0 else 0.0
    ft2 = ftx * ftx + fty * fty + ftz * ftz
    if ft2 > cap * cap:
        if ft2 > 0.0:
            f = cap / math.sqrt(ft2)
            ftx *= f
            fty *= f
            ftz *= f
        inv = 1.0 / s_t
        sx = -ftx * inv
        sy = -fty * inv
        sz = -ftz * inv
    return fn, ftx, fty, ftz, sx, sy, sz, s_n


# --- rolling resistance ---------------------------------------------------------------
#
# law(params, fn, s_n, mu_r, r_eff, nx, ny, nz, wx, wy, wz, i_eff, arm_i, arm_j,
#     ax, ay, az, dt) -> (tx, ty, tz, px, py, pz, stick_i, stick_j, ax, ay, az)
#
# in: the normal force fn [N] and stiffness s_n [N/m] of the contact, mu_r [-], R* [m],
# the unit normal n, the relative angular velocity w = w_i - w_j [rad/s] (w_i against a
# wall), the effective inertia about the contact point i_eff = 1/(1/I_i + 1/I_j)
# [kg m^2] (I_i against a wall), the arms from the contact point to each body's centre
# of mass [m] (arm_j unused against a wall), the rolling spring angle a [rad] (the last
# three columns of the contact history), dt [s].
# out: t, a torque on i applied now [N m] (j receives -t); p, a slipping torque on i
# [N m] (j: -p) and stick_i, stick_j, the sticking capacities [N m] of bodies i and j,
# which the integrator applies after all other torques so that they stop a rotation but
# never reverse it (see ``_integrate.py``); the new spring angle a [rad].


class NoRolling(NamedTuple):
    """No rolling resistance."""


class StandardRolling(NamedTuple):
    """EDEM's "standard" model (:func:`standard_rolling_law`): no parameters."""


class RvdRolling(NamedTuple):
    """Type A on the relative rolling velocity (:func:`rvd_rolling_law`): none."""


class EpsdRolling(NamedTuple):
    """Type C (:func:`epsd_rolling_law`): ``eta_r`` [-], the viscous damping ratio of
    the rolling spring (Ai et al. 2011 use 0.3)."""

    eta_r: float


@njit(inline="always", cache=True)
def no_rolling_law(p, fn, s_n, mu_r, r_eff, nx, ny, nz, wx, wy, wz, i_eff, arm_i, arm_j,
                   ax, ay, az, dt):
    """No torque, no capacity; the spring angle stays."""
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ax, ay, az


@njit(inline="always", cache=True)
def standard_rolling_law(p, fn, s_n, mu_r, r_eff, nx, ny, nz, wx, wy, wz, i_eff, arm_i,
                         arm_j, ax, ay, az, dt):
    """EDEM "standard" rolling friction (constant directional torque) on each body.

    tau_i = -mu_r F_n R_i w_i / |w_i|   [N m], R_i = ``arm_i`` (likewise for j)

    on each body's *own* angular velocity, R_i the distance from the contact point to
    body i's centre of mass [m]. Returns only the capacities M_i = mu_r F_n R_i and
    M_j = mu_r F_n R_j [N m] (0 without compression), *also* at w_i = 0: the direction
    is applied by the integrator, which sums M over the body's contacts and acts against
    the body's *trial* angular velocity (after all other torques of the step), limited
    so that it can stop a rotation but never reverse it. Like a Coulomb stick, a resting
    body thus stays at rest while the moment that drives it is below the capacity (no
    chatter or creep).
    """
    if fn <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ax, ay, az
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mu_r * fn * arm_i, mu_r * fn * arm_j, ax, ay, az


@njit(inline="always", cache=True)
def rvd_rolling_law(p, fn, s_n, mu_r, r_eff, nx, ny, nz, wx, wy, wz, i_eff, arm_i, arm_j,
                    ax, ay, az, dt):
    """Type A on the relative rolling velocity (LIGGGHTS ``cdt``), torque on i [N m].

    w_r = (w_i - w_j) - ((w_i - w_j).n) n   (rolling part; twisting excluded)
    tau_i = -M w_r / |w_r|,  M = mu_r R* F_n,  tau_j = -tau_i.

    A *slipping* contact, I_eff |w_r| > M dt (one step of the full torque cannot stop
    the relative rolling), returns the pair torque above as p and no capacity; the
    integrator still limits it so that it never reverses the rotation. A *sticking*
    contact (w_r = 0 included) returns no torque and its capacity M [N m] for both
    bodies: the integrator applies it like a Coulomb stick against each body's *trial*
    angular velocity (after all other torques of the step), bringing it at most to zero.
    That is an approximation for a partner that rotates (it is exact against a resting
    wall or body): the stick acts on each body's own rotation, not on the relative one,
    so a pair rolling together at a constant rate is slowed by at most one step's
    capacity before the contact slips again.
    """
    if fn <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ax, ay, az
    mag = mu_r * r_eff * fn
    wn = wx * nx + wy * ny + wz * nz
    rx = wx - wn * nx
    ry = wy - wn * ny
    rz = wz - wn * nz
    w2 = rx * rx + ry * ry + rz * rz
    if i_eff * i_eff * w2 <= mag * mag * dt * dt:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mag, mag, ax, ay, az
    f = -mag / math.sqrt(w2)
    return 0.0, 0.0, 0.0, f * rx, f * ry, f * rz, 0.0, 0.0, ax, ay, az


@njit(inline="always", cache=True)
def epsd_rolling_law(p, fn, s_n, mu_r, r_eff, nx, ny, nz, wx, wy, wz, i_eff, arm_i, arm_j,
                     ax, ay, az, dt):
    """Type C, elastic-plastic spring-dashpot rolling resistance (Ai et al. 2011).

    a  += w_r dt                       (relative rolling angle, kept in the tangent plane)
    M_k = -k_r a,  k_r = 2.25 mu_r^2 R*^2 S_n,   |M_k| <= M_m = mu_r R* F_n
    M_d = -C_r w_r, C_r = 2 eta_r sqrt(I_eff k_r), only while |M_k| < M_m
    (eta_r = ``p.eta_r``). Returns the torque on i as t [N m] and the new angle [rad].
    A spring cannot make a resting body creep: at rest the torque balances elastically.
    """
    wn = wx * nx + wy * ny + wz * nz
    rx = wx - wn * nx
    ry = wy - wn * ny
    rz = wz - wn * nz
    a_old2 = ax * ax + ay * ay + az * az
    if a_old2 > 0.0:
        adn = ax * nx + ay * ny + az * nz
        ax -= adn * nx
        ay -= adn * ny
        az -= adn * nz
        a_new2 = ax * ax + ay * ay + az * az
        if a_new2 > 0.0:
            f = math.sqrt(a_old2 / a_new2)
            ax *= f
            ay *= f
            az *= f
    ax += rx * dt
    ay += ry * dt
    az += rz * dt
    k_r = 2.25 * mu_r * mu_r * r_eff * r_eff * s_n
    mx = -k_r * ax
    my = -k_r * ay
    mz = -k_r * az
    m_max = mu_r * r_eff * fn if fn > 0.0 else 0.0
    m2 = mx * mx + my * my + mz * mz
    if m2 >= m_max * m_max:
        if m2 > 0.0:
            f = m_max / math.sqrt(m2)
            mx *= f
            my *= f
            mz *= f
        if k_r > 0.0:
            ax = -mx / k_r
            ay = -my / k_r
            az = -mz / k_r
        return mx, my, mz, 0.0, 0.0, 0.0, 0.0, 0.0, ax, ay, az
    c_r = 2.0 * p.eta_r * math.sqrt(i_eff * k_r)
    return mx - c_r * rx, my - c_r * ry, mz - c_r * rz, 0.0, 0.0, 0.0, 0.0, 0.0, ax, ay, az


# --- registration: one line per law -------------------------------------------------

#: normal-tangential laws by model name: (parameter tuple, law)
NORMAL_LAWS = {
    "hertz_mindlin": (HertzMindlin, hertz_mindlin_law),
}

#: rolling-resistance laws by model name: (parameter tuple, law)
ROLLING_LAWS = {
    "none": (NoRolling, no_rolling_law),
    "standard": (StandardRolling, standard_rolling_law),
    "rvd": (RvdRolling, rvd_rolling_law),
    "epsd": (EpsdRolling, epsd_rolling_law),
}

#: the values a parameter tuple's fields are filled with (a model's attributes)
_MODEL_FIELDS = {"clip": "clip_normal_force", "eta_r": "rolling_damping"}


def law_params(model):
    """The parameter tuples ``(normal, rolling)`` of ``model``'s laws (the Model's
    ``contact_model``, ``rolling_model`` and the fields each tuple declares)."""
    out = []
    for table, name in ((NORMAL_LAWS, model.contact_model), (ROLLING_LAWS, model.rolling_model)):
        cls = table[name][0]
        out.append(cls(**{f: cls.__annotations__[f](getattr(model, _MODEL_FIELDS[f]))
                          for f in cls._fields}))
    return tuple(out)


# --- dispatch: the law of a parameter tuple, chosen when the caller is compiled ------


def _law_of(table, params, kind):
    from numba.core.errors import TypingError

    cls = getattr(params, "instance_class", None)
    for pcls, law in table.values():
        if cls is pcls:
            return law
    raise TypingError(f"no {kind} law is registered for {params}")


def normal_law(p, d, nx, ny, nz, vx, vy, vz, sx, sy, sz, r_eff, m_eff, e_star, g_star, damp,
               mu_s, dt):
    """The normal-tangential law of parameter tuple ``p`` (compiled code only)."""
    raise NotImplementedError("normal_law is called from compiled kernels")


def rolling_law(p, fn, s_n, mu_r, r_eff, nx, ny, nz, wx, wy, wz, i_eff, arm_i, arm_j,
                ax, ay, az, dt):
    """The rolling-resistance law of parameter tuple ``p`` (compiled code only)."""
    raise NotImplementedError("rolling_law is called from compiled kernels")


@overload(normal_law, inline="always")
def _normal_law(p, d, nx, ny, nz, vx, vy, vz, sx, sy, sz, r_eff, m_eff, e_star, g_star,
                damp, mu_s, dt):
    return _law_of(NORMAL_LAWS, p, "normal").py_func


@overload(rolling_law, inline="always")
def _rolling_law(p, fn, s_n, mu_r, r_eff, nx, ny, nz, wx, wy, wz, i_eff, arm_i, arm_j,
                 ax, ay, az, dt):
    return _law_of(ROLLING_LAWS, p, "rolling").py_func
