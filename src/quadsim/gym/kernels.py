"""Compiled per-vehicle helpers of the environments: observations and initial states (NED/FRD).

Row by row, so a batch of N rows gives each row the numbers a batch of one gives it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from quadsim.model.rotation import quat_from_euler, rot_from_quat
from quadsim.model.state import I_P, I_Q, I_V, I_W_QUAT


@njit(cache=True, error_model="numpy")
def observe(X: np.ndarray, P_T: np.ndarray, V_T: np.ndarray, A_prev: np.ndarray, quaternion: bool,
            out: np.ndarray, err: np.ndarray, rows: np.ndarray) -> None:
    """Observation rows ``rows`` (``out``, float32) and their error figures ``err`` (N, 4) of
    quaternion-form states ``X``.

    Row layout: position error :math:`\\mathbf p_W-\\mathbf p_T` (3) [m], velocity error
    :math:`R_{WB}\\mathbf v_B-\\mathbf v_T` (3) [m/s], attitude (rows of :math:`R_{WB}`, 9, or
    :math:`\\mathbf q_{WB}`, 4), :math:`\\boldsymbol\\omega_B` (3) [rad/s], previous action.
    ``err`` row: :math:`\\lVert\\mathbf e_p\\rVert`, :math:`\\lVert\\mathbf e_v\\rVert`,
    :math:`\\lVert\\boldsymbol\\omega_B\\rVert`, :math:`\\cos` of the tilt (:math:`R_{33}`).
    """
    R = np.empty((3, 3))
    for i in rows:
        x = X[i]
        rot_from_quat(x[I_Q:I_Q + 4], R)
        ep2 = 0.0
        ev2 = 0.0
        w2 = 0.0
        for k in range(3):
            e = x[I_P + k] - P_T[i, k]
            out[i, k] = e
            ep2 += e * e
            v = R[k, 0] * x[I_V] + R[k, 1] * x[I_V + 1] + R[k, 2] * x[I_V + 2] - V_T[i, k]
            out[i, 3 + k] = v
            ev2 += v * v
        j = 6
        if quaternion:
            for k in range(4):
                out[i, j + k] = x[I_Q + k]
            j += 4
        else:
            for r in range(3):
                for c in range(3):
                    out[i, j + 3 * r + c] = R[r, c]
            j += 9
        for k in range(3):
            w = x[I_W_QUAT + k]
            out[i, j + k] = w
            w2 += w * w
        j += 3
        for k in range(A_prev.shape[1]):
            out[i, j + k] = A_prev[i, k]
        err[i, 0] = math.sqrt(ep2)
        err[i, 1] = math.sqrt(ev2)
        err[i, 2] = math.sqrt(w2)
        err[i, 3] = R[2, 2]


@njit(cache=True, error_model="numpy")
def initial_states(P_W: np.ndarray, V_W: np.ndarray, EUL: np.ndarray, W_B: np.ndarray, X: np.ndarray) -> None:
    """Write position [m], world velocity [m/s], ZYX Euler angles [rad] and body rates [rad/s]
    (rows) into the quaternion-form states ``X`` (other columns, e.g. motor speeds, untouched)."""
    R = np.empty((3, 3))
    for i in range(X.shape[0]):
        x = X[i]
        quat_from_euler(EUL[i], x[I_Q:I_Q + 4])
        rot_from_quat(x[I_Q:I_Q + 4], R)
        for k in range(3):
            x[I_P + k] = P_W[i, k]
            x[I_V + k] = R[0, k] * V_W[i, 0] + R[1, k] * V_W[i, 1] + R[2, k] * V_W[i, 2]  # v_B = R^T v_W
            x[I_W_QUAT + k] = W_B[i, k]


@njit(cache=True, error_model="numpy")
def scale_actions(A: np.ndarray, LO: np.ndarray, MID: np.ndarray, HI: np.ndarray, P_T: np.ndarray, add_target: bool,
                  prev: np.ndarray, da2: np.ndarray, out: np.ndarray) -> None:
    """Normalised actions ``A`` (N, na) -> physical ``out``: each column clipped to [-1, 1] and
    mapped linearly on each side of 0 onto [LO, MID] and [MID, HI]; with ``add_target`` the
    first three columns are offsets from the target ``P_T``. ``prev`` (the previous clipped
    action) becomes this one; ``da2`` gets the squared norm of the change."""
    for i in range(A.shape[0]):
        s = 0.0
        for j in range(A.shape[1]):
            v = min(max(float(A[i, j]), -1.0), 1.0)
            d = v - prev[i, j]
            s += d * d
            prev[i, j] = v
            if v >= 0.0:
                out[i, j] = MID[j] + v * (HI[j] - MID[j])
            else:
                out[i, j] = MID[j] + v * (MID[j] - LO[j])
            if add_target and j < 3:
                out[i, j] += P_T[i, j]
        da2[i] = s


@njit(cache=True, error_model="numpy")
def score(err: np.ndarray, X: np.ndarray, status: np.ndarray, da2: np.ndarray, limits: np.ndarray,
          weights: np.ndarray, steps: np.ndarray, max_steps: int, reward: np.ndarray, terminated: np.ndarray,
          truncated: np.ndarray, rows: np.ndarray) -> None:
    """Reward, termination and truncation of a step (quadsim.gym.core) for the vehicles ``rows``;
    counts the step in ``steps``.

    ``limits`` = (ground z [m] NED, max distance [m], cos of the max tilt); ``weights`` =
    (w_vel, w_rate, w_action, crash_penalty); ``err`` rows from :func:`observe`.
    """
    for i in rows:
        steps[i] += 1
        r = 1.0 - err[i, 0] - weights[0] * err[i, 1] - weights[1] * err[i, 2] - weights[2] * da2[i]
        done = (X[i, I_P + 2] > limits[0] or err[i, 0] > limits[1] or err[i, 3] < limits[2] or status[i] != 0
                or not math.isfinite(r))
        if done:
            r = (r if math.isfinite(r) else 0.0) - weights[3]
        reward[i] = r
        terminated[i] = done
        truncated[i] = (not done) and steps[i] >= max_steps


@njit(cache=True, error_model="numpy")
def moving_targets(figure8: bool, center: np.ndarray, radius: float, omega: float, STEP: np.ndarray, dt: float,
                   rows: np.ndarray, P_T: np.ndarray, V_T: np.ndarray) -> None:
    """Target position [m] and velocity [m/s] rows of the track task (quadsim.gym.core) at the
    vehicles' times ``STEP dt`` [s]: figure-8 (lemniscate of Gerono) or circle of amplitude
    ``radius`` [m] about ``center`` (NED), angular rate ``omega`` = 2 pi / period [rad/s]."""
    A, W = radius, omega
    for i in rows:
        t = STEP[i] * dt
        s, c = math.sin(W * t), math.cos(W * t)
        P_T[i, 0] = center[0] + A * s
        V_T[i, 0] = A * W * c
        if figure8:
            P_T[i, 1] = center[1] + A * s * c
            V_T[i, 1] = A * W * (c * c - s * s)
        else:
            P_T[i, 1] = center[1] + A * (1.0 - c)
            V_T[i, 1] = A * W * s
        P_T[i, 2] = center[2]
        V_T[i, 2] = 0.0


@njit(cache=True, error_model="numpy")
def step_outputs(X: np.ndarray, P_T: np.ndarray, V_T: np.ndarray, A_prev: np.ndarray, quaternion: bool,
                 rows: np.ndarray, STEP: np.ndarray, dt: float, status: np.ndarray, da2: np.ndarray,
                 limits: np.ndarray, weights: np.ndarray, steps: np.ndarray, max_steps: int, obs: np.ndarray,
                 err: np.ndarray, reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray,
                 info_err: np.ndarray, info_time: np.ndarray, info_status: np.ndarray) -> int:
    """Everything a step returns after the physics, in one pass over the vehicles ``rows``:
    :func:`observe`, :func:`score`, and the info columns (position error [m], time ``STEP dt``
    [s], status code). Returns the number of vehicles whose episode ended (terminated or truncated)."""
    observe(X, P_T, V_T, A_prev, quaternion, obs, err, rows)
    score(err, X, status, da2, limits, weights, steps, max_steps, reward, terminated, truncated, rows)
    done = 0
    for i in rows:
        info_err[i] = err[i, 0]
        info_time[i] = STEP[i] * dt
        info_status[i] = status[i]
        if terminated[i] or truncated[i]:
            done += 1
    return done


@njit(cache=True, parallel=True, error_model="numpy")
def step_outputs_parallel(X: np.ndarray, P_T: np.ndarray, V_T: np.ndarray, A_prev: np.ndarray, quaternion: bool,
                          rows: np.ndarray, STEP: np.ndarray, dt: float, status: np.ndarray, da2: np.ndarray,
                          limits: np.ndarray, weights: np.ndarray, steps: np.ndarray, max_steps: int, obs: np.ndarray,
                          err: np.ndarray, reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray,
                          info_err: np.ndarray, info_time: np.ndarray, info_status: np.ndarray,
                          chunks: int) -> int:
    """:func:`step_outputs` with ``rows`` split into ``chunks`` contiguous shares (one per thread,
    ``prange``): the same numbers row by row, for the large vector envs."""
    n = rows.shape[0]
    done = 0
    for c in prange(chunks):
        share = rows[c * n // chunks:(c + 1) * n // chunks]
        done += step_outputs(X, P_T, V_T, A_prev, quaternion, share, STEP, dt, status, da2, limits, weights, steps,
                             max_steps, obs, err, reward, terminated, truncated, info_err, info_time, info_status)
    return done


#: Uniform draws per episode start, in draw order: position (3), velocity (3), roll and pitch (2),
#: yaw (1, thrown starts only), body rates (3).
START_DRAWS, START_DRAWS_THROWN = 11, 12


@njit(cache=True, error_model="numpy")
def start_states(U: np.ndarray, rows: np.ndarray, thrown: bool, half_width: np.ndarray, P_T0: np.ndarray,
                 V_T0: np.ndarray, X: np.ndarray, steps: np.ndarray, prev: np.ndarray) -> None:
    r"""Episode starts of the vehicles ``rows`` from uniform draws ``U`` (k, :data:`START_DRAWS`
    or :data:`START_DRAWS_THROWN`) in [0, 1), row j for vehicle ``rows[j]``: its quaternion-form
    state row of ``X`` (N, nx) (other columns untouched), its step count and previous action
    (N, na) set to zero.

    Each draw u becomes :math:`lo + (hi - lo)\,u` on [lo, hi] = [-w, w], ``half_width`` =
    (position [m], velocity [m/s], tilt [rad], yaw [rad], rate [rad/s]) - the arithmetic of
    ``numpy.random.Generator.uniform``, so a row equals drawing each quantity with ``uniform``
    from the vehicle's generator in the order of :data:`START_DRAWS`. Positions are about the
    target ``P_T0`` [m], world velocities about ``V_T0`` [m/s]; the yaw is 0 unless ``thrown``.
    """
    k = U.shape[0]
    P, V, E, W = np.empty((k, 3)), np.empty((k, 3)), np.zeros((k, 3)), np.empty((k, 3))
    Xk = np.empty((k, X.shape[1]))
    for j in range(k):
        u = U[j]
        for c in range(3):
            lo = -half_width[0]
            P[j, c] = (lo + (half_width[0] - lo) * u[c]) + P_T0[c]
            V[j, c] = (-1.0 + (1.0 - -1.0) * u[3 + c]) * half_width[1] + V_T0[c]
        for c in range(2):
            lo = -half_width[2]
            E[j, c] = lo + (half_width[2] - lo) * u[6 + c]
        m = 8
        if thrown:
            lo = -half_width[3]
            E[j, 2] = lo + (half_width[3] - lo) * u[8]
            m = 9
        for c in range(3):
            W[j, c] = (-1.0 + (1.0 - -1.0) * u[m + c]) * half_width[4]
        for c in range(X.shape[1]):
            Xk[j, c] = X[rows[j], c]
    initial_states(P, V, E, W, Xk)
    for j in range(k):
        i = rows[j]
        for c in range(X.shape[1]):
            X[i, c] = Xk[j, c]
        steps[i] = 0
        for c in range(prev.shape[1]):
            prev[i, c] = 0.0
