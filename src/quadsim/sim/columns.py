"""Trajectory columns from integrated states: derived quantities and the output frame."""

from __future__ import annotations

import numpy as np

from quadsim.model.frames import (Frame, body_vectors, euler_angles, quaternions, world_vectors, wrap_angle,
                                  yaw_angle)
from quadsim.model.rotation import eulers_from_quats, quats_from_eulers, rotate_rows_by_quat
from quadsim.model.state import EULER, P_W, Q_WB, V_B, AttitudeModel, state_size, w_b_slice


def euler_rows(Q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (n, 3) [rad] of the unit quaternions ``Q`` (n, 4): roll and yaw in (-pi, pi]
    (spec 1.3; atan2 gives [-pi, pi], so an exact -pi becomes +pi, as the Euler form's wrap gives),
    pitch in [-pi/2, pi/2]. The result table's and the motion-capture table's Euler columns."""
    E = eulers_from_quats(np.ascontiguousarray(Q))
    for k in (0, 2):
        E[E[:, k] == -np.pi, k] = np.pi
    return E


def trajectory_table(t: np.ndarray, X: np.ndarray, model: AttitudeModel, omega: np.ndarray,
                     frame: Frame, extra: tuple = ()) -> np.ndarray:
    """Rows of :func:`quadsim.sim.result.column_names` from states ``X`` (NED/FRD).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s].
    X : ndarray, shape (n, nx)
        States in the layout of ``model``.
    omega : ndarray, shape (n, N)
        Rotor speeds [rad/s].
    frame : Frame
        Axes of the output columns.
    extra : tuple of ndarray
        Further columns ((n,) or (n, k) each) after these, in the same table (one copy of the rows).
    """
    p_W = X[:, P_W]
    v_B = np.ascontiguousarray(X[:, V_B])
    w_B = X[:, w_b_slice(model)]
    if model is AttitudeModel.QUATERNION:
        Q = np.ascontiguousarray(X[:, Q_WB])
    else:
        Q = quats_from_eulers(np.ascontiguousarray(X[:, EULER]))
    v_W = rotate_rows_by_quat(Q, v_B)
    if model is AttitudeModel.QUATERNION:
        Q_out = quaternions(Q, frame)
        E_out = euler_rows(Q_out)
    else:
        E_out = euler_angles(X[:, EULER], frame)
        E_out[:, 0] = wrap_angle(E_out[:, 0])
        E_out[:, 2] = wrap_angle(E_out[:, 2])
        Q_out = quaternions(Q, frame)
    return np.column_stack([
        t, world_vectors(p_W, frame), world_vectors(v_W, frame), body_vectors(v_B, frame),
        E_out, Q_out, body_vectors(w_B, frame), omega, *extra,
    ])


def tracking_table(t: np.ndarray, X: np.ndarray, model: AttitudeModel, omega: np.ndarray, frame: Frame,
                   REF: np.ndarray) -> np.ndarray:
    """A closed-loop run's rows: :func:`trajectory_table`, then the reference columns
    ``x_ref, y_ref, z_ref`` [m] and ``yaw_ref`` [rad] in ``frame`` from ``REF`` (n, 4) (NED, as
    the kernels log it). ``X`` may carry motor speeds after the rigid-body states (not shown: ``omega``
    holds them)."""
    return trajectory_table(t, X[:, : state_size(model)], model, omega, frame,
                            (world_vectors(REF[:, :3], frame), yaw_angle(REF[:, 3], frame)))
