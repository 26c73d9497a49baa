r"""Rotations: ZYX Euler angles, Hamilton quaternions, rotation matrices (model-spec section 1).

Conventions (spec 1.3, 1.4): ``R_WB`` maps body (FRD) coordinates to world (NED) coordinates,
``v_W = R_WB v_B``; Euler angles are ZYX (yaw-pitch-roll), ``R = R_z(psi) R_y(theta) R_x(phi)``;
quaternions are Hamilton, scalar first, unit norm, body to world, ``q`` and ``-q`` the same attitude.

The functions write into preallocated outputs so that the compiled loops never allocate.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsim.model.precision import cast_like

#: 1 - |sin(pitch)| below which the attitude is treated as gimbal-locked in Euler extraction.
GIMBAL_LOCK_TOL = 1e-12


@njit(cache=True, inline="always")  # inlined so that batch loops vectorise
def rot9_from_euler(phi: float, theta: float, psi: float) -> tuple:
    r"""Rotation matrix of ZYX Euler angles [rad], spec eq. 1.3, as a row-major 9-tuple.

    :math:`R = R_z(\psi) R_y(\theta) R_x(\phi)`, body to world.
    """
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
        ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
        -st, sf * ct, cf * ct,
    )


@njit(cache=True)
def rot_from_euler(e: np.ndarray, R_WB: np.ndarray) -> None:
    r"""Rotation matrix of ZYX Euler angles, spec eq. 1.3.

    Parameters
    ----------
    e : ndarray, shape (3,)
        (roll phi, pitch theta, yaw psi) [rad].
    R_WB : ndarray, shape (3, 3)
        Output: :math:`R_z(\psi) R_y(\theta) R_x(\phi)`, body to world.
    """
    R = rot9_from_euler(e[0], e[1], e[2])
    for k in range(9):
        R_WB[k // 3, k % 3] = R[k]


@njit(cache=True, inline="always")  # inlined so that batch loops vectorise
def rot9_from_quat(q0: float, q1: float, q2: float, q3: float) -> tuple:
    """Rotation matrix of a unit quaternion, spec eq. 1.4, as a row-major 9-tuple (no allocation).

    Computed in the float type of ``q0`` (float64 or float32, :mod:`quadsim.model.precision`)."""
    two = cast_like(2.0, q0)
    return (
        q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, two * (q1 * q2 - q0 * q3), two * (q1 * q3 + q0 * q2),
        two * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, two * (q2 * q3 - q0 * q1),
        two * (q1 * q3 - q0 * q2), two * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    )


@njit(cache=True)
def rot_from_quat(q: np.ndarray, R_WB: np.ndarray) -> None:
    r"""Rotation matrix of a unit quaternion, spec eq. 1.4.

    Parameters
    ----------
    q : ndarray, shape (4,)
        (q0, q1, q2, q3), Hamilton, scalar first, body to world.
    R_WB : ndarray, shape (3, 3)
        Output: body-to-world rotation matrix.
    """
    R = rot9_from_quat(q[0], q[1], q[2], q[3])
    for k in range(9):
        R_WB[k // 3, k % 3] = R[k]


@njit(cache=True)
def quat_from_euler(e: np.ndarray, q: np.ndarray) -> None:
    """Unit quaternion of ZYX Euler angles (roll, pitch, yaw) [rad], spec 1.4 (half angles)."""
    cf, sf = math.cos(0.5 * e[0]), math.sin(0.5 * e[0])
    ct, st = math.cos(0.5 * e[1]), math.sin(0.5 * e[1])
    cp, sp = math.cos(0.5 * e[2]), math.sin(0.5 * e[2])
    q[0] = cf * ct * cp + sf * st * sp
    q[1] = sf * ct * cp - cf * st * sp
    q[2] = cf * st * cp + sf * ct * sp
    q[3] = cf * ct * sp - sf * st * cp


@njit(cache=True)
def euler_from_quat(q: np.ndarray, e: np.ndarray) -> None:
    """ZYX Euler angles (roll, pitch, yaw) [rad] of a unit quaternion, spec 1.4.

    Ranges: roll and yaw in (-pi, pi], pitch in [-pi/2, pi/2] (the arcsine argument is clipped).
    At gimbal lock (pitch within about 1e-6 rad of +-90 deg) only roll -/+ yaw is defined; there
    roll is set to 0 and yaw = atan2(-R_12, R_22) carries the whole rotation about the vertical.
    """
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    s = 2.0 * (q0 * q2 - q1 * q3)
    s = min(1.0, max(-1.0, s))
    e[1] = math.asin(s)
    if 1.0 - abs(s) < GIMBAL_LOCK_TOL:
        e[0] = 0.0
        e[2] = math.atan2(-2.0 * (q1 * q2 - q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3)
        return
    e[0] = math.atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2))
    e[2] = math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))


@njit(cache=True)
def quat_product(a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float,
                 b3: float) -> tuple:
    r"""Hamilton product :math:`a \otimes b` (scalar first) of two quaternions given as scalars,
    as a 4-tuple (compiled callers keep quaternions in registers: no array, no reference count)."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True)
def quat_multiply(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    r"""Hamilton product :math:`a \otimes b` (scalar first, :func:`quat_product`); ``out`` must not alias the inputs."""
    out[0], out[1], out[2], out[3] = quat_product(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3])


@njit(cache=True)
def perturb_quat(q: np.ndarray, rv: np.ndarray, ang: float, out: np.ndarray) -> None:
    r"""Attitude ``q`` turned by the small body rotation vector ``rv`` [rad]: ``out`` = :math:`q\otimes\delta q`.

    :math:`\delta q=(\cos\tfrac{\alpha}{2},\ \sin\tfrac{\alpha}{2}\,\mathbf r/\alpha)` with
    :math:`\alpha=|\mathbf r|` = ``ang``, passed in by the caller (the compiled closed loop and the
    NumPy sensor path compute the norm their own way, equal to the last bit only most of the time);
    :math:`\delta q=(1, 0, 0, 0)` for ``ang`` 0. ``out`` must not alias ``q``.
    """
    if ang > 0.0:
        f = math.sin(0.5 * ang) / ang
        dq = (math.cos(0.5 * ang), f * rv[0], f * rv[1], f * rv[2])
    else:
        dq = (math.cos(0.5 * ang), 0.0, 0.0, 0.0)
    quat_multiply(q, dq, out)


@njit(cache=True)
def normalize_quat(q: np.ndarray) -> None:
    """Scale ``q`` to unit norm in place (the post-step projection of spec section 3)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] /= n


@njit(cache=True)
def quats_from_eulers(E: np.ndarray) -> np.ndarray:
    """Row-wise :func:`quat_from_euler`: ``E`` shape (N, 3) [rad] -> shape (N, 4)."""
    Q = np.empty((E.shape[0], 4))
    for i in range(E.shape[0]):
        quat_from_euler(E[i], Q[i])
    return Q


@njit(cache=True)
def eulers_from_quats(Q: np.ndarray) -> np.ndarray:
    """Row-wise :func:`euler_from_quat`: ``Q`` shape (N, 4) -> shape (N, 3) [rad]."""
    E = np.empty((Q.shape[0], 3))
    for i in range(Q.shape[0]):
        euler_from_quat(Q[i], E[i])
    return E


@njit(cache=True)
def rotate_rows_by_quat(Q: np.ndarray, V_B: np.ndarray) -> np.ndarray:
    """Row-wise ``R(q_i) v_i``: body vectors (N, 3) to world, for attitudes ``Q`` (N, 4)."""
    out = np.empty_like(V_B)
    R = np.empty((3, 3))
    for i in range(Q.shape[0]):
        rot_from_quat(Q[i], R)
        for j in range(3):
            out[i, j] = R[j, 0] * V_B[i, 0] + R[j, 1] * V_B[i, 1] + R[j, 2] * V_B[i, 2]
    return out


def rotation_matrix_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Convenience wrapper returning ``R_WB`` (3, 3) for ZYX Euler angles [rad]."""
    R = np.empty((3, 3))
    rot_from_euler(np.array([roll, pitch, yaw], dtype=np.float64), R)
    return R


def rotation_matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Convenience wrapper returning ``R_WB`` (3, 3) for a unit quaternion (q0, q1, q2, q3)."""
    R = np.empty((3, 3))
    rot_from_quat(np.asarray(q, dtype=np.float64), R)
    return R
