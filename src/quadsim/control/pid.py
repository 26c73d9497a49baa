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

from quadsim.control._math import body_torque3, clamp, desired_axes, quat_conj_product, quat_from_rot9
from quadsim.control.layout import (CS_INT_A, CS_INT_B, CS_PREV_A, CS_PREV_B, CS_SAT, CS_STARTED, G_DT, G_GRAV,
                                    G_HEAD, G_J, G_MASS, G_TMAX, G_TMIN)
from quadsim.model.rotation import quat_product, rot9_from_quat
from quadsim.model.state import I_P, I_Q, I_V, I_W_QUAT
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


@njit(cache=True, error_model="numpy")
def _thrust_vector(a0: float, a1: float, a2: float, m: float, grav: float, tilt: float, T_min: float,
                   T_max: float) -> tuple:
    """F = m (a_sp - g e3) [N] with the tilt and thrust limits (vertical component first), a 3-tuple."""
    fh0, fh1 = m * a0, m * a1
    up = -m * (a2 - grav)  # upward component of the thrust force [N]
    up = clamp(up, T_min, T_max)
    h_max = min(math.tan(tilt) * up, math.sqrt(max(T_max * T_max - up * up, 0.0)))
    h = math.sqrt(fh0 * fh0 + fh1 * fh1)
    if h > h_max:
        s = h_max / h
        fh0 *= s
        fh1 *= s
    return fh0, fh1, -up


@njit(cache=True, inline="always", error_model="numpy")
def _pid_channel(g: np.ndarray, cs: np.ndarray, i: int, lay: tuple, e: float, y: float, dt: float,
                 started: bool, frozen: bool) -> float:
    """Axis ``i`` of a PID loop on the error ``e`` and the measurement ``y``, with the offsets
    ``lay = (k_p, k_i, k_d, i_max, i_int, i_prev)``: the integral ``cs[i_int + i]`` (frozen while
    saturated, clamped to ``g[i_max + i]``) and the previous measurement ``cs[i_prev + i]`` updated;
    returns ``g[k_p + i] e + I - g[k_d + i] dy/dt`` (derivative on the measurement)."""
    k_p, k_i, k_d, i_max, i_int, i_prev = lay
    I = cs[i_int + i]
    if not frozen:
        I += g[k_i + i] * e * dt
    I = clamp(I, -g[i_max + i], g[i_max + i])
    cs[i_int + i] = I
    dy = (y - cs[i_prev + i]) / dt if started else 0.0
    cs[i_prev + i] = y
    return g[k_p + i] * e + I - g[k_d + i] * dy


@njit(cache=True, error_model="numpy")
def pid_step(t: float, x: np.ndarray, ref: np.ndarray, g: np.ndarray, cs: np.ndarray, wrench: np.ndarray) -> None:
    """One update of the cascaded PID (module docstring); ``cs`` is updated in place.

    Parameters are those of :func:`quadsim.control.geometric.geometric_step`; ``g`` is packed by
    :func:`quadsim.control.tuning.pack_pid`. Written on scalars (``quadsim.control._math``: no array views).
    """
    m, grav, dt = g[G_MASS], g[G_GRAV], g[G_DT]
    q0, q1, q2, q3 = x[I_Q], x[I_Q + 1], x[I_Q + 2], x[I_Q + 3]
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = rot9_from_quat(q0, q1, q2, q3)
    vb0, vb1, vb2 = x[I_V], x[I_V + 1], x[I_V + 2]
    v0 = R00 * vb0 + R01 * vb1 + R02 * vb2  # world velocity R v_B [m/s]
    v1 = R10 * vb0 + R11 * vb1 + R12 * vb2
    v2 = R20 * vb0 + R21 * vb1 + R22 * vb2
    w0, w1, w2 = x[I_W_QUAT], x[I_W_QUAT + 1], x[I_W_QUAT + 2]
    started = cs[CS_STARTED] > 0.5
    frozen = cs[CS_SAT] > 0.5

    # 1. position P -> velocity setpoint (with limits)
    kp, fv, rp, rv = PI_KP.start, g[PI_FF_VEL], REF_POS.start, REF_VEL.start
    vs0 = g[kp] * (ref[rp] - x[I_P]) + fv * ref[rv]
    vs1 = g[kp + 1] * (ref[rp + 1] - x[I_P + 1]) + fv * ref[rv + 1]
    vs2 = g[kp + 2] * (ref[rp + 2] - x[I_P + 2]) + fv * ref[rv + 2]
    vh = math.sqrt(vs0 * vs0 + vs1 * vs1)
    if vh > g[PI_VMAX_XY]:
        vs0 *= g[PI_VMAX_XY] / vh
        vs1 *= g[PI_VMAX_XY] / vh
    vs2 = clamp(vs2, -g[PI_VMAX_Z], g[PI_VMAX_Z])

    # 2. velocity PID -> acceleration setpoint -> thrust vector
    va = (PI_KV.start, PI_KIV.start, PI_KDV.start, PI_IVMAX.start, CS_INT_A.start, CS_PREV_A.start)
    fa, ra = g[PI_FF_ACC], REF_ACC.start
    a0 = _pid_channel(g, cs, 0, va, vs0 - v0, v0, dt, started, frozen) + fa * ref[ra]
    a1 = _pid_channel(g, cs, 1, va, vs1 - v1, v1, dt, started, frozen) + fa * ref[ra + 1]
    a2 = _pid_channel(g, cs, 2, va, vs2 - v2, v2, dt, started, frozen) + fa * ref[ra + 2]
    F0, F1, F2 = _thrust_vector(a0, a1, a2, m, grav, g[PI_TILT], g[G_TMIN], g[G_TMAX])
    nF = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
    b0, b1, b2 = -F0 / nF, -F1 / nF, -F2 / nF
    D = desired_axes(b0, b1, b2, ref[REF_YAW])
    wrench[0] = clamp(-(F0 * R02 + F1 * R12 + F2 * R22), g[G_TMIN], g[G_TMAX])

    # 3. attitude P on the quaternion error, roll/pitch before yaw (PX4 AttitudeControl)
    d0, d1, d2, d3 = quat_from_rot9(D[0], D[1], D[2], D[3], D[4], D[5], D[6], D[7], D[8])
    ez0, ez1, ez2 = R02, R12, R22
    d = ez0 * b0 + ez1 * b1 + ez2 * b2
    k_rp = g[PI_KATT.start]
    yaw_w = clamp(g[PI_KATT.start + 2] / k_rp, 0.0, 1.0) if k_rp > 0.0 else 0.0
    if 1.0 + d > ANTIPARALLEL_TOL:
        # shortest world rotation taking e_z to e_z,d
        r0, r1, r2, r3 = 1.0 + d, ez1 * b2 - ez2 * b1, ez2 * b0 - ez0 * b2, ez0 * b1 - ez1 * b0
        nq = math.sqrt(r0 ** 2 + r1 ** 2 + r2 ** 2 + r3 ** 2)
        r0, r1, r2, r3 = r0 / nq, r1 / nq, r2 / nq, r3 / nq
        e0, e1, e2, e3 = quat_product(r0, r1, r2, r3, q0, q1, q2, q3)  # q_red
        m0, m1, m2, m3 = quat_conj_product(e0, e1, e2, e3, d0, d1, d2, d3)  # q_mix
        if m0 < 0.0:
            m0, m1, m2, m3 = -m0, -m1, -m2, -m3
        c0 = math.acos(clamp(m0, -1.0, 1.0))
        c3 = math.asin(clamp(m3, -1.0, 1.0))
        d0, d1, d2, d3 = quat_product(e0, e1, e2, e3, math.cos(yaw_w * c0), 0.0, 0.0, math.sin(yaw_w * c3))
    qe0, qe1, qe2, qe3 = quat_conj_product(q0, q1, q2, q3, d0, d1, d2, d3)
    sgn = 1.0 if qe0 >= 0.0 else -1.0
    ws0 = 2.0 * sgn * qe1 * k_rp
    ws1 = 2.0 * sgn * qe2 * g[PI_KATT.start + 1]
    ws2 = 2.0 * sgn * qe3 * (k_rp if yaw_w > 1e-4 else 0.0)  # PX4: the yaw gain is K_yaw / yaw_w = K_roll
    yr = ref[REF_YAWRATE]  # yaw-rate feed-forward about world down, in body axes (R^T e3)
    rm = PI_RATEMAX.start
    ws0 = clamp(ws0 + R20 * yr, -g[rm], g[rm])
    ws1 = clamp(ws1 + R21 * yr, -g[rm + 1], g[rm + 1])
    ws2 = clamp(ws2 + R22 * yr, -g[rm + 2], g[rm + 2])

    # 4. body-rate PID
    ra_ = (PI_KR.start, PI_KIR.start, PI_KDR.start, PI_IRMAX.start, CS_INT_B.start, CS_PREV_B.start)
    al0 = _pid_channel(g, cs, 0, ra_, ws0 - w0, w0, dt, started, frozen)
    al1 = _pid_channel(g, cs, 1, ra_, ws1 - w1, w1, dt, started, frozen)
    al2 = _pid_channel(g, cs, 2, ra_, ws2 - w2, w2, dt, started, frozen)
    wrench[1], wrench[2], wrench[3] = body_torque3(g, G_J.start, al0, al1, al2, w0, w1, w2)
    cs[CS_STARTED] = 1.0
