r"""Cascaded PID in the structure of PX4's multicopter controllers (NED/FRD, SI units).

PX4 v1.14 ``PositionControl``, ``AttitudeControl`` and ``RateControl`` (Brescianini, Hehn &
D'Andrea 2013 for the attitude law), with the gains normalized by the nominal mass and inertia:

1. **position P:** :math:`\mathbf v_{sp} = K_p(\mathbf p_{ref}-\mathbf p) + c_v\mathbf v_{ref}`,
   horizontal and vertical parts limited to ``v_max_xy``, ``v_max_z``;
2. **velocity PID:** :math:`\mathbf a_{sp} = K_v\mathbf e_v + \mathbf I_v - K_{dv}\dot{\mathbf v}
   + c_a\mathbf a_{ref}`, :math:`\dot{\mathbf I}_v = K_{iv}\mathbf e_v` (anti-windup: frozen while the
   motors saturate, clamped to ``i_vel_max``); the thrust vector
   :math:`\mathbf F = m(\mathbf a_{sp}-g\mathbf e_3)` is limited to the tilt ``tilt_max`` from
   vertical (vertical component kept, PX4 ``limitTilt``) and to [T_min, T_max] (vertical first);
3. **attitude P on the quaternion error:** desired attitude from :math:`-\mathbf F/\lVert\mathbf F\rVert`
   and the reference yaw; roll/pitch first, yaw weighted by :math:`w_\psi = K_\psi/K_{\phi}`
   (PX4 ``AttitudeControl::update``), :math:`\boldsymbol\omega_{sp} = 2K_{att}\,\mathrm{sgn}(q_{e,0})
   \mathbf q_{e,1:3}` plus the reference yaw rate about world down, limited per axis to ``rate_max``;
   at an attitude opposite to the desired thrust axis the full attitude error is used (the PX4 corner case);
4. **body-rate PID:** :math:`\boldsymbol\tau = J(K_r\mathbf e_\omega + \mathbf I_r - K_{dr}\dot{\boldsymbol\omega})
   + \boldsymbol\omega\times J\boldsymbol\omega`, same anti-windup.

The collective thrust is the thrust vector projected on the current body axis,
:math:`T=-\mathbf F\cdot R\mathbf e_3` (as Mellinger & Kumar; PX4 uses :math:`\lVert\mathbf F\rVert`), clamped
to [T_min, T_max]: upside down it idles instead of pushing the vehicle toward the ground. Derivative
terms act on the measurement (no derivative kick at steps).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsim.control._math import attitude_and_world_velocity_into, body_torque, clamp, desired_rotation, quat_conj_mul, quat_from_rot
from quadsim.control.layout import (CS_INT_A, CS_INT_B, CS_PREV_A, CS_PREV_B, CS_SAT, CS_STARTED, G_DT, G_GRAV,
                                    G_HEAD, G_J, G_MASS, G_TMAX, G_TMIN)
from quadsim.model.rotation import quat_multiply
from quadsim.model.state import I_P, Q_WB, W_B_QUAT
from quadsim.traj.flat import REF_ACC, REF_POS, REF_VEL, REF_YAW, REF_YAWRATE

PI_KP = slice(G_HEAD, G_HEAD + 3)  # position P (x, y, z) [1/s]
PI_KV = slice(G_HEAD + 3, G_HEAD + 6)  # velocity P [1/s]
PI_KIV = slice(G_HEAD + 6, G_HEAD + 9)  # velocity I [1/s^2]
PI_KDV = slice(G_HEAD + 9, G_HEAD + 12)  # velocity D [1]
PI_IVMAX = slice(G_HEAD + 12, G_HEAD + 15)  # velocity integral limit [m/s^2]
PI_VMAX_XY = G_HEAD + 15  # horizontal velocity setpoint limit [m/s]
PI_VMAX_Z = G_HEAD + 16  # vertical velocity setpoint limit [m/s]
PI_FF_VEL = G_HEAD + 17  # reference velocity feed-forward weight [1]
PI_FF_ACC = G_HEAD + 18  # reference acceleration feed-forward weight [1]
PI_TILT = G_HEAD + 19  # tilt limit of the thrust vector [rad]
PI_KATT = slice(G_HEAD + 20, G_HEAD + 23)  # attitude P (roll, pitch, yaw) [1/s]
PI_RATEMAX = slice(G_HEAD + 23, G_HEAD + 26)  # body-rate setpoint limits [rad/s]
PI_KR = slice(G_HEAD + 26, G_HEAD + 29)  # rate P [1/s]
PI_KIR = slice(G_HEAD + 29, G_HEAD + 32)  # rate I [1/s^2]
PI_KDR = slice(G_HEAD + 32, G_HEAD + 35)  # rate D [1]
PI_IRMAX = slice(G_HEAD + 35, G_HEAD + 38)  # rate integral limit [rad/s^2]
PI_SIZE = G_HEAD + 38

#: 1 + cos(angle between current and desired thrust axes) below which PX4's corner case applies.
ANTIPARALLEL_TOL = 2e-5
#: Size of :func:`pid_step`'s scratch block (its temporary vectors, laid out one after the other).
_WS_SIZE = 59


@njit(cache=True, error_model="numpy")
def _thrust_vector(a_sp: np.ndarray, m: float, grav: float, tilt: float, T_min: float, T_max: float,
                   F: np.ndarray) -> None:
    """F = m (a_sp - g e3) [N] with the tilt and thrust limits (vertical component first)."""
    fh0, fh1 = m * a_sp[0], m * a_sp[1]
    up = -m * (a_sp[2] - grav)  # upward component of the thrust force [N]
    up = clamp(up, T_min, T_max)
    h_max = min(math.tan(tilt) * up, math.sqrt(max(T_max * T_max - up * up, 0.0)))
    h = math.sqrt(fh0 * fh0 + fh1 * fh1)
    if h > h_max:
        s = h_max / h
        fh0 *= s
        fh1 *= s
    F[0], F[1], F[2] = fh0, fh1, -up


@njit(cache=True, error_model="numpy")
def pid_step(t: float, x: np.ndarray, ref: np.ndarray, g: np.ndarray, cs: np.ndarray, wrench: np.ndarray) -> None:
    """One update of the cascaded PID (module docstring); ``cs`` is updated in place.

    Parameters are those of :func:`quadsim.control.geometric.geometric_step`; ``g`` is packed by
    :func:`quadsim.control.tuning.pack_pid`.
    """
    m, grav, dt = g[G_MASS], g[G_GRAV], g[G_DT]
    J = g[G_J]
    # one scratch block for every temporary vector (a heap allocation each would cost more than
    # the arithmetic); the slices below are views of it
    ws = np.empty(_WS_SIZE)
    R = ws[0:9].reshape((3, 3))
    v = ws[9:12]
    attitude_and_world_velocity_into(x, R, v)
    w = x[W_B_QUAT]
    started = cs[CS_STARTED] > 0.5
    frozen = cs[CS_SAT] > 0.5

    # 1. position P -> velocity setpoint (with limits)
    v_sp = ws[12:15]
    for i in range(3):
        v_sp[i] = g[PI_KP.start + i] * (ref[REF_POS.start + i] - x[I_P + i]) + g[PI_FF_VEL] * ref[REF_VEL.start + i]
    vh = math.sqrt(v_sp[0] * v_sp[0] + v_sp[1] * v_sp[1])
    if vh > g[PI_VMAX_XY]:
        v_sp[0] *= g[PI_VMAX_XY] / vh
        v_sp[1] *= g[PI_VMAX_XY] / vh
    v_sp[2] = clamp(v_sp[2], -g[PI_VMAX_Z], g[PI_VMAX_Z])

    # 2. velocity PID -> acceleration setpoint -> thrust vector
    a_sp = ws[15:18]
    I_v = cs[CS_INT_A]
    v_prev = cs[CS_PREV_A]
    for i in range(3):
        e = v_sp[i] - v[i]
        if not frozen:
            I_v[i] += g[PI_KIV.start + i] * e * dt
        I_v[i] = clamp(I_v[i], -g[PI_IVMAX.start + i], g[PI_IVMAX.start + i])
        dv = (v[i] - v_prev[i]) / dt if started else 0.0
        a_sp[i] = g[PI_KV.start + i] * e + I_v[i] - g[PI_KDV.start + i] * dv + g[PI_FF_ACC] * ref[REF_ACC.start + i]
        v_prev[i] = v[i]
    F = ws[18:21]
    _thrust_vector(a_sp, m, grav, g[PI_TILT], g[G_TMIN], g[G_TMAX], F)
    nF = math.sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2])
    b3d = ws[21:24]
    for i in range(3):
        b3d[i] = -F[i] / nF
    R_d = ws[24:33].reshape((3, 3))
    desired_rotation(b3d, ref[REF_YAW], R_d)
    wrench[0] = clamp(-(F[0] * R[0, 2] + F[1] * R[1, 2] + F[2] * R[2, 2]), g[G_TMIN], g[G_TMAX])

    # 3. attitude P on the quaternion error, roll/pitch before yaw (PX4 AttitudeControl)
    q = x[Q_WB]
    q_d = ws[33:37]
    quat_from_rot(R_d, q_d)
    ez0, ez1, ez2 = R[0, 2], R[1, 2], R[2, 2]
    d = ez0 * b3d[0] + ez1 * b3d[1] + ez2 * b3d[2]
    k_rp = g[PI_KATT.start]
    yaw_w = clamp(g[PI_KATT.start + 2] / k_rp, 0.0, 1.0) if k_rp > 0.0 else 0.0
    if 1.0 + d > ANTIPARALLEL_TOL:
        q_red_w = ws[37:41]  # shortest world rotation taking e_z to e_z,d
        q_red_w[0] = 1.0 + d
        q_red_w[1] = ez1 * b3d[2] - ez2 * b3d[1]
        q_red_w[2] = ez2 * b3d[0] - ez0 * b3d[2]
        q_red_w[3] = ez0 * b3d[1] - ez1 * b3d[0]
        nq = math.sqrt(q_red_w[0] ** 2 + q_red_w[1] ** 2 + q_red_w[2] ** 2 + q_red_w[3] ** 2)
        for i in range(4):
            q_red_w[i] /= nq
        q_red = ws[41:45]
        quat_multiply(q_red_w, q, q_red)
        q_mix = ws[45:49]
        quat_conj_mul(q_red, q_d, q_mix)
        if q_mix[0] < 0.0:
            for i in range(4):
                q_mix[i] = -q_mix[i]
        a0 = math.acos(clamp(q_mix[0], -1.0, 1.0))
        a3 = math.asin(clamp(q_mix[3], -1.0, 1.0))
        q_mix[0], q_mix[1], q_mix[2], q_mix[3] = math.cos(yaw_w * a0), 0.0, 0.0, math.sin(yaw_w * a3)
        quat_multiply(q_red, q_mix, q_d)
    q_e = ws[49:53]
    quat_conj_mul(q, q_d, q_e)
    sgn = 1.0 if q_e[0] >= 0.0 else -1.0
    w_sp = ws[53:56]
    for i in range(3):
        w_sp[i] = 2.0 * sgn * q_e[1 + i]
    w_sp[0] *= k_rp
    w_sp[1] *= g[PI_KATT.start + 1]
    w_sp[2] *= k_rp if yaw_w > 1e-4 else 0.0  # PX4: the yaw gain is K_yaw / yaw_w = K_roll
    yr = ref[REF_YAWRATE]  # yaw-rate feed-forward about world down, in body axes (R^T e3)
    for i in range(3):
        w_sp[i] = clamp(w_sp[i] + R[2, i] * yr, -g[PI_RATEMAX.start + i], g[PI_RATEMAX.start + i])

    # 4. body-rate PID
    I_r = cs[CS_INT_B]
    w_prev = cs[CS_PREV_B]
    alpha = ws[56:59]
    for i in range(3):
        e = w_sp[i] - w[i]
        if not frozen:
            I_r[i] += g[PI_KIR.start + i] * e * dt
        I_r[i] = clamp(I_r[i], -g[PI_IRMAX.start + i], g[PI_IRMAX.start + i])
        dw = (w[i] - w_prev[i]) / dt if started else 0.0
        alpha[i] = g[PI_KR.start + i] * e + I_r[i] - g[PI_KDR.start + i] * dw
        w_prev[i] = w[i]
    body_torque(J, alpha, w, wrench)
    cs[CS_STARTED] = 1.0
