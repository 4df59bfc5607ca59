"""Compiled rotation algebra (private): the one copy the kernels use.

Quaternions are (w, x, y, z), unit, and rotate frame-a coordinates into frame-b
coordinates (``x_b = R(q) x_a``). Two forms, both exact to rounding:

- :func:`rotation_matrix` (a row-major 9-tuple) with :func:`mat_vec` /
  :func:`mat_t_vec`, for a pose that rotates several vectors (a body: its spheres, its
  angular momentum and velocity): a matrix-vector product is half the work of a
  quaternion rotation;
- :func:`quat_rotate` / :func:`quat_rotate_inv`, for one vector per pose (a wall
  primitive and one sphere centre), v' = v + w t + q_vec x t with t = 2 q_vec x v.

The NumPy counterparts for Python code are in :mod:`demcal.dem.rotation`.
"""

from numba import njit


@njit(inline="always", cache=True)
def quat_mul(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product a (x) b of two quaternions given by components."""
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@njit(inline="always", cache=True)
def rotation_matrix(w0, qx, qy, qz):
    """Rows of R(q) of the unit quaternion (w, x, y, z), a row-major 9-tuple."""
    return (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - w0 * qz), 2.0 * (qx * qz + w0 * qy),
            2.0 * (qx * qy + w0 * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - w0 * qx),
            2.0 * (qx * qz - w0 * qy), 2.0 * (qy * qz + w0 * qx), 1.0 - 2.0 * (qx * qx + qy * qy))


@njit(inline="always", cache=True)
def mat_vec(r, x, y, z):
    """R v for the row-major 9-tuple r."""
    return (r[0] * x + r[1] * y + r[2] * z, r[3] * x + r[4] * y + r[5] * z,
            r[6] * x + r[7] * y + r[8] * z)


@njit(inline="always", cache=True)
def mat_t_vec(r, x, y, z):
    """R^T v for the row-major 9-tuple r."""
    return (r[0] * x + r[3] * y + r[6] * z, r[1] * x + r[4] * y + r[7] * z,
            r[2] * x + r[5] * y + r[8] * z)


@njit(inline="always", cache=True)
def quat_rotate(quat, vx, vy, vz):
    """Rotate the vector v by the unit quaternion ``quat`` = (w, x, y, z) (a -> b)."""
    w = quat[0]
    qx = quat[1]
    qy = quat[2]
    qz = quat[3]
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (
        vx + w * tx + (qy * tz - qz * ty),
        vy + w * ty + (qz * tx - qx * tz),
        vz + w * tz + (qx * ty - qy * tx),
    )


@njit(inline="always", cache=True)
def quat_rotate_inv(quat, vx, vy, vz):
    """Rotate v by the conjugate of ``quat`` (b -> a)."""
    w = quat[0]
    qx = -quat[1]
    qy = -quat[2]
    qz = -quat[3]
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (
        vx + w * tx + (qy * tz - qz * ty),
        vy + w * ty + (qz * tx - qx * tz),
        vz + w * tz + (qx * ty - qy * tx),
    )
