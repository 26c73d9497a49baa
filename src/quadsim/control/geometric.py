r"""Geometric tracking control on SE(3) (Lee, Leok & McClamroch 2010; Mellinger & Kumar 2011).

NED world, FRD body (model-spec 1.2): :math:`m\dot{\mathbf v} = mg\mathbf e_3 - f R\mathbf e_3`,
:math:`J\dot{\boldsymbol\omega} = \boldsymbol\tau - \boldsymbol\omega\times J\boldsymbol\omega`
(Lee et al. use exactly these axes). With :math:`\mathbf e_x=\mathbf p-\mathbf p_d`,
:math:`\mathbf e_v=\mathbf v-\mathbf v_d` and an optional integral :math:`\mathbf e_I=\int\mathbf e_x`:

.. math::
    \mathbf A = m\,(\ddot{\mathbf p}_d - k_x\mathbf e_x - k_v\mathbf e_v - k_i\mathbf e_I - g\mathbf e_3),\quad
    \mathbf b_{3c} = -\mathbf A/\lVert\mathbf A\rVert,\quad
    f = -\mathbf A\cdot R\mathbf e_3,

:math:`R_c=[\mathbf b_{1c}\ \mathbf b_{2c}\ \mathbf b_{3c}]` from :math:`\mathbf b_{3c}` and the
reference yaw (:func:`quadsim.control._math.desired_rotation`), and

.. math::
    \boldsymbol\tau = -J(k_R\mathbf e_R + k_\omega\mathbf e_\omega) + \boldsymbol\omega\times J\boldsymbol\omega
    - J\big(\hat{\boldsymbol\omega}R^TR_c\boldsymbol\omega_c - R^TR_c\dot{\boldsymbol\omega}_c\big),\qquad
    \mathbf e_\omega = \boldsymbol\omega - R^TR_c\boldsymbol\omega_c .

The gains are normalized (:math:`k_x, k_v, k_i` per unit mass, :math:`k_R, k_\omega` per unit
inertia), so the defaults come from pole placement on the hover model
(:func:`quadsim.control.tuning.default_geometric`).

**Attitude error.** ``attitude_error = 0``: Lee 2010,
:math:`\mathbf e_R=\tfrac12(R_c^TR-R^TR_c)^\vee=\sin\vartheta\,\mathbf a` (vanishes again at 180 deg, so
an upside-down start with zero rate would stay there). ``attitude_error = 1`` (default): the
quaternion form :math:`\mathbf e_R = 2\,\mathrm{sgn}(q_{e,0})\,\mathbf q_{e,1:3} = 2\sin(\vartheta/2)\,\mathbf a`
with :math:`\mathbf q_e = \mathbf q_c^{-1}\otimes\mathbf q` (Lee, Leok & McClamroch 2011 use the same
:math:`\sin(\vartheta/2)` error for large-angle manoeuvres), equal to the 2010 error to first order
and monotonic up to 180 deg: it recovers from any attitude.

**Feed-forward.** :math:`\boldsymbol\omega_c,\dot{\boldsymbol\omega}_c` follow from the reference
jerk, snap, yaw rate and yaw acceleration along the axes of :math:`R_c`
(differential flatness, Mellinger & Kumar 2011 eqs. 7-8 in NED form; :func:`flat_rates`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsim.control._math import (attitude_and_world_velocity_into, body_torque, clamp, cross, desired_rotation, dot3,
                                   matTvec, matvec, norm3, quat_conj_mul, quat_from_rot)
from quadsim.control.layout import CS_INT_A, CS_SAT, G_DT, G_GRAV, G_HEAD, G_J, G_MASS, G_TMAX, G_TMIN
from quadsim.model.state import I_P, Q_WB, W_B_QUAT
from quadsim.traj.flat import REF_ACC, REF_JERK, REF_POS, REF_SNAP, REF_VEL, REF_YAW, REF_YAWACC, REF_YAWRATE

GE_KX = slice(G_HEAD, G_HEAD + 3)  # position gain k_x per axis (world) [1/s^2]
GE_KV = slice(G_HEAD + 3, G_HEAD + 6)  # velocity gain k_v [1/s]
GE_KI = slice(G_HEAD + 6, G_HEAD + 9)  # position-integral gain k_i [1/s^3]
GE_IMAX = slice(G_HEAD + 9, G_HEAD + 12)  # limit of |k_i e_I| per axis [m/s^2]
GE_KR = slice(G_HEAD + 12, G_HEAD + 15)  # attitude gain k_R per body axis [1/s^2]
GE_KW = slice(G_HEAD + 15, G_HEAD + 18)  # rate gain k_omega [1/s]
GE_ERR = G_HEAD + 18  # attitude error form: 0 Lee 2010 (sin), 1 quaternion (2 sin(theta/2))
GE_SIZE = G_HEAD + 19

#: Below this |A| / m [m/s^2] the requested thrust direction is undefined: keep the current axis.
A_MIN = 1e-6


@njit(cache=True, error_model="numpy")
def flat_rates(ref: np.ndarray, R_c: np.ndarray, F: float, w_c: np.ndarray, wdot_c: np.ndarray) -> None:
    r"""Body rates and accelerations of the desired frame from the reference derivatives (NED).

    Differentiating :math:`F\,\mathbf b_3 = g\mathbf e_3 - \mathbf a` (thrust per unit mass
    :math:`F`) with :math:`\dot{\mathbf b}_3 = q\mathbf b_1 - p\mathbf b_2`:

    .. math::
        p = \frac{\mathbf j\cdot\mathbf b_2}{F},\quad q = -\frac{\mathbf j\cdot\mathbf b_1}{F},\quad
        \dot F = -\mathbf j\cdot\mathbf b_3,\quad
        \ddot{\mathbf b}_3 = -(\mathbf s + \ddot F\mathbf b_3 + 2\dot F\dot{\mathbf b}_3)/F,

    :math:`\dot q = \mathbf b_1\cdot\ddot{\mathbf b}_3 - pr`, :math:`\dot p = -\mathbf b_2\cdot
    \ddot{\mathbf b}_3 + qr`; with :math:`\mathbf n = \mathbf b_3\times\mathbf b_{1c}` (yaw
    heading :math:`\mathbf b_{1c}`), :math:`r = -\dot{\mathbf n}\cdot\mathbf b_1/\lVert\mathbf n\rVert`
    and its derivative likewise. ``R_c`` gives the axes, ``F`` [m/s^2] > 0.
    """
    j = ref[REF_JERK]
    s = ref[REF_SNAP]
    psi, dpsi, ddpsi = ref[REF_YAW], ref[REF_YAWRATE], ref[REF_YAWACC]
    ws = np.empty(45)  # one scratch block for the temporary vectors (views below), not 15 allocations
    b1 = ws[0:3]
    b2 = ws[3:6]
    b3 = ws[6:9]
    for i in range(3):
        b1[i], b2[i], b3[i] = R_c[i, 0], R_c[i, 1], R_c[i, 2]
    p = dot3(j, b2) / F
    q = -dot3(j, b1) / F
    Fd = -dot3(j, b3)
    db3 = ws[9:12]
    for i in range(3):
        db3[i] = q * b1[i] - p * b2[i]
    Fdd = -(dot3(s, b3) + dot3(j, db3))
    ddb3 = ws[12:15]
    for i in range(3):
        ddb3[i] = -(s[i] + Fdd * b3[i] + 2.0 * Fd * db3[i]) / F
    cy, sy = math.cos(psi), math.sin(psi)
    c = ws[15:18]
    dc = ws[18:21]
    ddc = ws[21:24]
    c[0], c[1], c[2] = cy, sy, 0.0
    dc[0], dc[1], dc[2] = -sy * dpsi, cy * dpsi, 0.0
    ddc[0], ddc[1], ddc[2] = -sy * ddpsi - cy * dpsi * dpsi, cy * ddpsi - sy * dpsi * dpsi, 0.0
    n = ws[24:27]
    cross(b3, c, n)
    nn = norm3(n)
    t1 = ws[27:30]
    t2 = ws[30:33]
    dn = ws[33:36]
    cross(db3, c, t1)
    cross(b3, dc, t2)
    for i in range(3):
        dn[i] = t1[i] + t2[i]
    ddn = ws[36:39]
    t3 = ws[39:42]
    cross(ddb3, c, t1)
    cross(db3, dc, t2)
    cross(b3, ddc, t3)
    for i in range(3):
        ddn[i] = t1[i] + 2.0 * t2[i] + t3[i]
    r = -dot3(dn, b1) / nn
    db1 = ws[42:45]
    for i in range(3):
        db1[i] = r * b2[i] - q * b3[i]
    rd = -(dot3(ddn, b1) + dot3(dn, db1)) / nn + dot3(dn, b1) * dot3(dn, b2) / (nn * nn)
    qd = dot3(b1, ddb3) - p * r
    pd = -dot3(b2, ddb3) + q * r
    w_c[0], w_c[1], w_c[2] = p, q, r
    wdot_c[0], wdot_c[1], wdot_c[2] = pd, qd, rd


@njit(cache=True, error_model="numpy")
def geometric_step(t: float, x: np.ndarray, ref: np.ndarray, g: np.ndarray, cs: np.ndarray,
                   wrench: np.ndarray) -> None:
    """One update of the geometric controller (module docstring); ``cs`` is updated in place.

    Parameters
    ----------
    t : float
        Time [s] (unused: the reference carries the time dependence).
    x : ndarray, shape (13,)
        Measured quaternion-form state (NED/FRD).
    ref : ndarray, shape (NREF,)
        Reference (:mod:`quadsim.traj.flat`).
    g : ndarray, shape (GE_SIZE,)
        Packed gains (:func:`quadsim.control.tuning.pack_geometric`).
    cs : ndarray, shape (CS_SIZE,)
        Controller state.
    wrench : ndarray, shape (4,)
        Output: (T [N], tau_B [N m]).
    """
    m, grav, dt = g[G_MASS], g[G_GRAV], g[G_DT]
    J = g[G_J]
    ws = np.empty(68)  # one scratch block for the temporary vectors (views below), not 18 allocations
    R = ws[0:9].reshape((3, 3))
    v_W = ws[9:12]
    attitude_and_world_velocity_into(x, R, v_W)
    w = x[W_B_QUAT]
    eI = cs[CS_INT_A]
    A = ws[12:15]
    for i in range(3):
        ex = x[I_P + i] - ref[REF_POS.start + i]
        ev = v_W[i] - ref[REF_VEL.start + i]
        ki = g[GE_KI.start + i]
        if ki > 0.0:
            if cs[CS_SAT] < 0.5:  # anti-windup: integrate only while the motors are not saturated
                eI[i] += ex * dt
            lim = g[GE_IMAX.start + i] / ki
            eI[i] = clamp(eI[i], -lim, lim)
        A[i] = ref[REF_ACC.start + i] - g[GE_KX.start + i] * ex - g[GE_KV.start + i] * ev - ki * eI[i]
    A[2] -= grav
    nA = norm3(A)
    b3c = ws[15:18]
    if nA < A_MIN:
        for i in range(3):
            b3c[i] = R[i, 2]
        nA = A_MIN
    else:
        for i in range(3):
            b3c[i] = -A[i] / nA
    R_c = ws[18:27].reshape((3, 3))
    desired_rotation(b3c, ref[REF_YAW], R_c)
    f = -m * (A[0] * R[0, 2] + A[1] * R[1, 2] + A[2] * R[2, 2])
    wrench[0] = clamp(f, g[G_TMIN], g[G_TMAX])

    w_c = ws[27:30]
    wdot_c = ws[30:33]
    flat_rates(ref, R_c, nA, w_c, wdot_c)

    # attitude error e_R
    e_R = ws[33:36]
    if g[GE_ERR] > 0.5:
        q_c = ws[36:40]
        quat_from_rot(R_c, q_c)
        q_e = ws[40:44]
        quat_conj_mul(q_c, x[Q_WB], q_e)
        sgn = 1.0 if q_e[0] >= 0.0 else -1.0
        for i in range(3):
            e_R[i] = 2.0 * sgn * q_e[1 + i]
    else:
        E = ws[44:53].reshape((3, 3))  # R_c^T R
        for i in range(3):
            for k in range(3):
                E[i, k] = R_c[0, i] * R[0, k] + R_c[1, i] * R[1, k] + R_c[2, i] * R[2, k]
        e_R[0] = 0.5 * (E[2, 1] - E[1, 2])
        e_R[1] = 0.5 * (E[0, 2] - E[2, 0])
        e_R[2] = 0.5 * (E[1, 0] - E[0, 1])
    # R^T R_c w_c and R^T R_c wdot_c
    tmp = ws[53:56]
    wcb = ws[56:59]
    wdcb = ws[59:62]
    matvec(R_c, w_c, tmp)
    matTvec(R, tmp, wcb)
    matvec(R_c, wdot_c, tmp)
    matTvec(R, tmp, wdcb)
    alpha = ws[62:65]
    wxw = ws[65:68]
    cross(w, wcb, wxw)
    for i in range(3):
        e_w = w[i] - wcb[i]
        alpha[i] = -g[GE_KR.start + i] * e_R[i] - g[GE_KW.start + i] * e_w - wxw[i] + wdcb[i]
    body_torque(J, alpha, w, wrench)
