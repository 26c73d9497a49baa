"""Small compiled vector, rotation and quaternion helpers shared by the controllers (private).

Conventions of model-spec section 1: Hamilton quaternions, scalar first, body to world; ``R_WB``
maps body (FRD) to world (NED) coordinates.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsim.model.rotation import rot_from_quat
from quadsim.model.state import Q_WB, V_B


# The controllers' arithmetic is written on scalars and tuples of them: every array view a compiled
# function makes (a slice, a row) and passes on costs two atomic reference-count updates, which
# measured two thirds of a controller update (PID: 500 ns, 340 ns of them in NRT_incref/decref).
# The array forms below apply the scalar forms, so both do the same operations in the same order.

@njit(cache=True, error_model="numpy")
def cross3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> tuple:
    """``a x b`` of two 3-vectors given as scalars, as a 3-tuple."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, error_model="numpy")
def cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out = a x b`` (:func:`cross3`; out must not alias the inputs)."""
    out[0], out[1], out[2] = cross3(a[0], a[1], a[2], b[0], b[1], b[2])


@njit(cache=True, error_model="numpy")
def dot3s(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """Dot product of two 3-vectors given as scalars."""
    return a0 * b0 + a1 * b1 + a2 * b2


@njit(cache=True, error_model="numpy")
def dot3(a: np.ndarray, b: np.ndarray) -> float:
    """Dot product of two 3-vectors (:func:`dot3s`)."""
    return dot3s(a[0], a[1], a[2], b[0], b[1], b[2])


@njit(cache=True, error_model="numpy")
def norm3(a: np.ndarray) -> float:
    """Euclidean norm of a 3-vector."""
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True, error_model="numpy")
def mat3_vec(M: tuple, a: float, b: float, c: float) -> tuple:
    """``M v`` for a 3x3 ``M`` given as a 9-tuple, row by row, and ``v = (a, b, c)``, a 3-tuple."""
    return (M[0] * a + M[1] * b + M[2] * c, M[3] * a + M[4] * b + M[5] * c, M[6] * a + M[7] * b + M[8] * c)


@njit(cache=True, error_model="numpy")
def mat3T_vec(M: tuple, a: float, b: float, c: float) -> tuple:
    """``M^T v`` for a 3x3 ``M`` given as a 9-tuple, row by row, and ``v = (a, b, c)``, a 3-tuple."""
    return (M[0] * a + M[3] * b + M[6] * c, M[1] * a + M[4] * b + M[7] * c, M[2] * a + M[5] * b + M[8] * c)


@njit(cache=True, error_model="numpy")
def _rows(R: np.ndarray) -> tuple:
    """The 3x3 array ``R`` as a 9-tuple, row by row."""
    return R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2]


@njit(cache=True, error_model="numpy")
def matvec(R: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out = R v`` for a 3x3 ``R`` (:func:`mat3_vec`)."""
    out[0], out[1], out[2] = mat3_vec(_rows(R), v[0], v[1], v[2])


@njit(cache=True, error_model="numpy")
def matTvec(R: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out = R^T v`` for a 3x3 ``R`` (:func:`mat3T_vec`)."""
    out[0], out[1], out[2] = mat3T_vec(_rows(R), v[0], v[1], v[2])


@njit(cache=True, error_model="numpy")
def flat_matvec(J: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out = J v`` with ``J`` a row-major 3x3 matrix stored as a flat 9-vector."""
    for i in range(3):
        out[i] = J[3 * i] * v[0] + J[3 * i + 1] * v[1] + J[3 * i + 2] * v[2]


@njit(cache=True, error_model="numpy")
def quat_from_rot9(R00: float, R01: float, R02: float, R10: float, R11: float, R12: float, R20: float,
                   R21: float, R22: float) -> tuple:
    """Unit quaternion (scalar first, q0 >= 0) of a rotation matrix given row by row (Shepperd's method), a 4-tuple."""
    tr = R00 + R11 + R22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q0, q1, q2, q3 = 0.25 * s, (R21 - R12) / s, (R02 - R20) / s, (R10 - R01) / s
    elif R00 > R11 and R00 > R22:
        s = 2.0 * math.sqrt(1.0 + R00 - R11 - R22)
        q0, q1, q2, q3 = (R21 - R12) / s, 0.25 * s, (R01 + R10) / s, (R02 + R20) / s
    elif R11 > R22:
        s = 2.0 * math.sqrt(1.0 + R11 - R00 - R22)
        q0, q1, q2, q3 = (R02 - R20) / s, (R01 + R10) / s, 0.25 * s, (R12 + R21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R22 - R00 - R11)
        q0, q1, q2, q3 = (R10 - R01) / s, (R02 + R20) / s, (R12 + R21) / s, 0.25 * s
    if q0 < 0.0:
        q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    return q0 / n, q1 / n, q2 / n, q3 / n


@njit(cache=True, error_model="numpy")
def quat_from_rot(R: np.ndarray, q: np.ndarray) -> None:
    """Unit quaternion (scalar first, q0 >= 0) of a rotation matrix (:func:`quat_from_rot9`)."""
    q[0], q[1], q[2], q[3] = quat_from_rot9(R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0],
                                            R[2, 1], R[2, 2])


@njit(cache=True, error_model="numpy")
def quat_conj_product(a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float,
                      b3: float) -> tuple:
    r""":math:`a^{-1} \otimes b` for unit quaternions given as scalars (Hamilton, scalar first), a 4-tuple."""
    a1, a2, a3 = -a1, -a2, -a3
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True, error_model="numpy")
def quat_conj_mul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    r"""``out = a^{-1} \otimes b`` for unit quaternions (:func:`quat_conj_product`)."""
    out[0], out[1], out[2], out[3] = quat_conj_product(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3])


@njit(cache=True, error_model="numpy")
def attitude_and_world_velocity_into(x: np.ndarray, R: np.ndarray, v_W: np.ndarray) -> None:
    """``R_WB`` (3, 3) from the state's quaternion and the world velocity ``v_W = R_WB v_B`` [m/s] (3,),
    into the given arrays."""
    rot_from_quat(x[Q_WB], R)
    matvec(R, x[V_B], v_W)


@njit(cache=True, error_model="numpy")
def body_torque3(J: np.ndarray, o: int, a0: float, a1: float, a2: float, w0: float, w1: float,
                 w2: float) -> tuple:
    r"""Torque for a wanted angular acceleration :math:`\alpha`, with the gyroscopic term cancelled:
    :math:`\tau = J\alpha + \omega\times J\omega` (spec section 2 solved for :math:`\tau`), a
    3-tuple [N m]. ``J[o:o + 9]`` is the inertia, row-major [kg m^2]; :math:`\alpha` [rad/s^2] and
    :math:`\omega` [rad/s] are given as scalars. The operations of :func:`flat_matvec` and
    :func:`cross` in their order."""
    t0 = J[o] * a0 + J[o + 1] * a1 + J[o + 2] * a2  # J alpha
    t1 = J[o + 3] * a0 + J[o + 4] * a1 + J[o + 5] * a2
    t2 = J[o + 6] * a0 + J[o + 7] * a1 + J[o + 8] * a2
    j0 = J[o] * w0 + J[o + 1] * w1 + J[o + 2] * w2  # J w
    j1 = J[o + 3] * w0 + J[o + 4] * w1 + J[o + 5] * w2
    j2 = J[o + 6] * w0 + J[o + 7] * w1 + J[o + 8] * w2
    return t0 + (w1 * j2 - w2 * j1), t1 + (w2 * j0 - w0 * j2), t2 + (w0 * j1 - w1 * j0)  # + w x J w


@njit(cache=True, error_model="numpy")
def body_torque(J: np.ndarray, alpha: np.ndarray, w: np.ndarray, wrench: np.ndarray) -> None:
    r""":func:`body_torque3` of the flat (9,) inertia ``J``, ``alpha`` and ``w`` (3,), written into ``wrench[1:4]``."""
    wrench[1], wrench[2], wrench[3] = body_torque3(J, 0, alpha[0], alpha[1], alpha[2], w[0], w[1], w[2])


@njit(cache=True, error_model="numpy")
def desired_axes(b30: float, b31: float, b32: float, yaw: float) -> tuple:
    r"""Desired attitude from the thrust axis :math:`\mathbf b_3` (body z, world axes, unit) and a yaw angle.

    :math:`\mathbf b_{1c}=(\cos\psi,\sin\psi,0)`, :math:`\mathbf b_2=\mathbf b_3\times\mathbf b_{1c}
    /\lVert\cdot\rVert`, :math:`\mathbf b_1=\mathbf b_2\times\mathbf b_3`, :math:`R_d=[\mathbf b_1\
    \mathbf b_2\ \mathbf b_3]` (Lee, Leok & McClamroch 2010, NED form). Returns the 9 entries of
    :math:`R_d` row by row and :math:`\lVert\mathbf b_3\times\mathbf b_{1c}\rVert`; when that vanishes
    (thrust axis horizontal along the heading) the heading is replaced by the one 90 deg to its right.
    The operations of :func:`cross` and :func:`norm3` in their order.
    """
    c0, c1, c2 = math.cos(yaw), math.sin(yaw), 0.0
    b20 = b31 * c2 - b32 * c1  # b3 x c
    b21 = b32 * c0 - b30 * c2
    b22 = b30 * c1 - b31 * c0
    n = math.sqrt(b20 * b20 + b21 * b21 + b22 * b22)
    if n < 1e-9:
        c0, c1 = -math.sin(yaw), math.cos(yaw)
        b20 = b31 * c2 - b32 * c1
        b21 = b32 * c0 - b30 * c2
        b22 = b30 * c1 - b31 * c0
        n = math.sqrt(b20 * b20 + b21 * b21 + b22 * b22)
    b20 /= n
    b21 /= n
    b22 /= n
    b10 = b21 * b32 - b22 * b31  # b1 = b2 x b3
    b11 = b22 * b30 - b20 * b32
    b12 = b20 * b31 - b21 * b30
    return b10, b20, b30, b11, b21, b31, b12, b22, b32, n


@njit(cache=True, error_model="numpy")
def desired_rotation(b3: np.ndarray, yaw: float, R_d: np.ndarray) -> float:
    """:func:`desired_axes` into the (3, 3) ``R_d``; returns the norm :func:`desired_axes` returns last."""
    R = desired_axes(b3[0], b3[1], b3[2], yaw)
    for k in range(9):
        R_d[k // 3, k % 3] = R[k]
    return R[9]


@njit(cache=True, error_model="numpy")
def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]``."""
    return lo if x < lo else (hi if x > hi else x)

