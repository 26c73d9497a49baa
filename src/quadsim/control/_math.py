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


@njit(cache=True, error_model="numpy")
def cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out = a x b`` (out must not alias the inputs)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, error_model="numpy")
def dot3(a: np.ndarray, b: np.ndarray) -> float:
    """Dot product of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, error_model="numpy")
def norm3(a: np.ndarray) -> float:
    """Euclidean norm of a 3-vector."""
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True, error_model="numpy")
def matvec(R: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out = R v`` for a 3x3 ``R``."""
    for i in range(3):
        out[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]


@njit(cache=True, error_model="numpy")
def matTvec(R: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out = R^T v`` for a 3x3 ``R``."""
    for i in range(3):
        out[i] = R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2]


@njit(cache=True, error_model="numpy")
def flat_matvec(J: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out = J v`` with ``J`` a row-major 3x3 matrix stored as a flat 9-vector."""
    for i in range(3):
        out[i] = J[3 * i] * v[0] + J[3 * i + 1] * v[1] + J[3 * i + 2] * v[2]


@njit(cache=True, error_model="numpy")
def quat_from_rot(R: np.ndarray, q: np.ndarray) -> None:
    """Unit quaternion (scalar first, q0 >= 0) of a rotation matrix (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        for i in range(4):
            q[i] = -q[i]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] /= n


@njit(cache=True, error_model="numpy")
def quat_conj_mul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    r"""``out = a^{-1} \otimes b`` for unit quaternions (Hamilton, scalar first)."""
    a0, a1, a2, a3 = a[0], -a[1], -a[2], -a[3]
    out[0] = a0 * b[0] - a1 * b[1] - a2 * b[2] - a3 * b[3]
    out[1] = a0 * b[1] + a1 * b[0] + a2 * b[3] - a3 * b[2]
    out[2] = a0 * b[2] - a1 * b[3] + a2 * b[0] + a3 * b[1]
    out[3] = a0 * b[3] + a1 * b[2] - a2 * b[1] + a3 * b[0]


@njit(cache=True, error_model="numpy")
def attitude_and_world_velocity_into(x: np.ndarray, R: np.ndarray, v_W: np.ndarray) -> None:
    """``R_WB`` (3, 3) from the state's quaternion and the world velocity ``v_W = R_WB v_B`` [m/s] (3,),
    into the given arrays."""
    rot_from_quat(x[Q_WB], R)
    matvec(R, x[V_B], v_W)


@njit(cache=True, error_model="numpy")
def body_torque(J: np.ndarray, alpha: np.ndarray, w: np.ndarray, wrench: np.ndarray) -> None:
    r"""Torque for a wanted angular acceleration, with the gyroscopic term cancelled:
    :math:`\tau = J\alpha + \omega\times J\omega` (spec section 2 solved for :math:`\tau`),
    written into ``wrench[1:4]``. ``J`` is the flat (9,) inertia [kg m^2].

    Written in scalars (no temporary arrays: each costs a heap allocation per controller update),
    with the operations of :func:`flat_matvec` and :func:`cross` in their order.
    """
    t0 = J[0] * alpha[0] + J[1] * alpha[1] + J[2] * alpha[2]  # J alpha
    t1 = J[3] * alpha[0] + J[4] * alpha[1] + J[5] * alpha[2]
    t2 = J[6] * alpha[0] + J[7] * alpha[1] + J[8] * alpha[2]
    j0 = J[0] * w[0] + J[1] * w[1] + J[2] * w[2]  # J w
    j1 = J[3] * w[0] + J[4] * w[1] + J[5] * w[2]
    j2 = J[6] * w[0] + J[7] * w[1] + J[8] * w[2]
    wrench[1] = t0 + (w[1] * j2 - w[2] * j1)  # + w x J w
    wrench[2] = t1 + (w[2] * j0 - w[0] * j2)
    wrench[3] = t2 + (w[0] * j1 - w[1] * j0)


@njit(cache=True, error_model="numpy")
def desired_rotation(b3: np.ndarray, yaw: float, R_d: np.ndarray) -> float:
    r"""Desired attitude from the thrust axis ``b3`` (body z, world axes, unit) and a yaw angle.

    :math:`\mathbf b_{1c}=(\cos\psi,\sin\psi,0)`, :math:`\mathbf b_2=\mathbf b_3\times\mathbf b_{1c}
    /\lVert\cdot\rVert`, :math:`\mathbf b_1=\mathbf b_2\times\mathbf b_3`, :math:`R_d=[\mathbf b_1\
    \mathbf b_2\ \mathbf b_3]` (Lee, Leok & McClamroch 2010, NED form). Returns
    :math:`\lVert\mathbf b_3\times\mathbf b_{1c}\rVert`; when it vanishes (thrust axis horizontal
    along the heading) the heading is replaced by the one 90 deg to its right.

    Written in scalars (no temporary arrays), with the operations of :func:`cross` and :func:`norm3`
    in their order.
    """
    c0, c1, c2 = math.cos(yaw), math.sin(yaw), 0.0
    b20 = b3[1] * c2 - b3[2] * c1  # b3 x c
    b21 = b3[2] * c0 - b3[0] * c2
    b22 = b3[0] * c1 - b3[1] * c0
    n = math.sqrt(b20 * b20 + b21 * b21 + b22 * b22)
    if n < 1e-9:
        c0, c1 = -math.sin(yaw), math.cos(yaw)
        b20 = b3[1] * c2 - b3[2] * c1
        b21 = b3[2] * c0 - b3[0] * c2
        b22 = b3[0] * c1 - b3[1] * c0
        n = math.sqrt(b20 * b20 + b21 * b21 + b22 * b22)
    b20 /= n
    b21 /= n
    b22 /= n
    R_d[0, 0] = b21 * b3[2] - b22 * b3[1]  # b1 = b2 x b3
    R_d[1, 0] = b22 * b3[0] - b20 * b3[2]
    R_d[2, 0] = b20 * b3[1] - b21 * b3[0]
    R_d[0, 1], R_d[1, 1], R_d[2, 1] = b20, b21, b22
    R_d[0, 2], R_d[1, 2], R_d[2, 2] = b3[0], b3[1], b3[2]
    return n


@njit(cache=True, error_model="numpy")
def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]``."""
    return lo if x < lo else (hi if x > hi else x)

