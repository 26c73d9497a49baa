r"""The exact z-up adapter between NED/FRD and ENU/FLU (model-spec section 1.6).

Every equation of motion is written once, in NED/FRD. Scenarios and outputs may use ENU world
and FLU body axes; these maps are applied at the edges (scenario loading, result columns):

.. math::
    T_W = \begin{bmatrix}0&1&0\\1&0&0\\0&0&-1\end{bmatrix},\quad T_B=\mathrm{diag}(1,-1,-1),\quad
    p_{ENU}=T_W p,\ v_{FLU}=T_B v_B,\ \omega_{FLU}=T_B\omega,\ R_{ENU\leftarrow FLU}=T_W R T_B.

Both matrices are involutions (their own inverses) and proper rotations, so the same maps go
either way. As quaternions, :math:`T_W` is a half turn about :math:`(1,1,0)/\sqrt2` and
:math:`T_B` a half turn about :math:`x`; hence :math:`q' = q_{T_W}\otimes q\otimes q_{T_B}`.
Euler angles: :math:`\phi'=\phi,\ \theta'=-\theta,\ \psi'=\pi/2-\psi` (spec 1.6).
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np
from numba import njit

from quadsim.model.rotation import quat_multiply

T_W = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
T_B = np.diag([1.0, -1.0, -1.0])
_Q_TW = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])
_Q_TB = np.array([0.0, 1.0, 0.0, 0.0])


class Frame(str, Enum):
    """World/body axes of a scenario's inputs and of every output column."""

    NED = "NED"  # world north-east-down, body forward-right-down (the model's own axes)
    ENU = "ENU"  # world east-north-up, body forward-left-up


def world_vectors(v_W: np.ndarray, frame: Frame) -> np.ndarray:
    """Map world vectors, shape (..., 3), between NED and ``frame`` (an involution)."""
    return v_W if frame is Frame.NED else v_W @ T_W.T


def body_vectors(v_B: np.ndarray, frame: Frame) -> np.ndarray:
    """Map body vectors, shape (..., 3), between FRD and ``frame``'s body axes (an involution)."""
    return v_B if frame is Frame.NED else v_B @ T_B.T


def _wrap(a: float) -> float:
    """The one angle wrap: ``a`` [rad] into (-pi, pi] (floor modulo, as Python's and NumPy's ``%``)."""
    return math.pi - ((math.pi - a) % (2.0 * math.pi))


#: :func:`_wrap` for compiled code (scalars).
wrap_pi = njit(cache=True)(_wrap)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | np.float64:
    """:func:`_wrap` elementwise over arrays or scalars [rad], in NumPy.

    ``np.remainder`` is the floor modulo of Python's and Numba's float ``%`` (fmod, then the
    divisor added where the signs differ), so the values equal :func:`wrap_pi`'s to the bit. Plain
    NumPy, not a compiled ufunc: building one cost every process that imports this module about
    0.3 s, cache or not.
    """
    return np.pi - np.remainder(np.pi - np.asarray(a, dtype=np.float64), 2.0 * np.pi)


def yaw_angle(yaw: np.ndarray | float, frame: Frame) -> np.ndarray | float:
    """Map ZYX yaw angles [rad] between NED and ``frame``: ENU yaw is :math:`\\pi/2-\\psi`, wrapped (spec 1.6).

    An involution, like every map here.
    """
    return yaw if frame is Frame.NED else wrap_angle(0.5 * np.pi - yaw)


def euler_angles(e: np.ndarray, frame: Frame) -> np.ndarray:
    """Map ZYX Euler angles, shape (..., 3) [rad], between NED/FRD and ``frame`` (spec 1.6)."""
    if frame is Frame.NED:
        return e
    out = np.array(e, dtype=np.float64, copy=True)
    out[..., 1] = -out[..., 1]
    out[..., 2] = yaw_angle(out[..., 2], frame)
    return out


def quaternions(q: np.ndarray, frame: Frame) -> np.ndarray:
    """Map attitude quaternions, shape (N, 4), between NED/FRD and ``frame``.

    The overall sign is chosen so that the first row has q0 >= 0; the rows stay continuous.
    """
    if frame is Frame.NED:
        return q
    q = np.atleast_2d(q)
    out = np.empty_like(q)
    tmp = np.empty(4)
    for i in range(q.shape[0]):
        quat_multiply(_Q_TW, q[i], tmp)
        quat_multiply(tmp, _Q_TB, out[i])
    if out.shape[0] and out[0, 0] < 0:
        out *= -1.0
    return out
