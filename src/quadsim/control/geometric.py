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

from quadsim.control._math import (_rows, body_torque3, clamp, cross3, desired_axes, dot3s, mat3_vec, mat3T_vec,
                                   quat_conj_product, quat_from_rot9)
from quadsim.model.rotation import rot9_from_quat
from quadsim.control.layout import CS_INT_A, CS_SAT, G_DT, G_GRAV, G_HEAD, G_J, G_MASS, G_TMAX, G_TMIN
from quadsim.model.state import I_P, I_Q, I_V, I_W_QUAT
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


@njit(cache=True, inline="always", error_model="numpy")
def _accel_axis(x: np.ndarray, ref: np.ndarray, g: np.ndarray, cs: np.ndarray, i: int, v_i: float,
                dt: float) -> float:
    """Axis ``i`` of the commanded acceleration :math:`\\mathbf a_{ref} - k_x\\mathbf e_x - k_v\\mathbf e_v
    - k_i\\mathbf e_I` [m/s^2] (``v_i``: world velocity), the position integral ``cs`` updated (frozen
    while saturated, clamped to :math:`|k_i e_I|` <= the limit)."""
    ex = x[I_P + i] - ref[REF_POS.start + i]
    ev = v_i - ref[REF_VEL.start + i]
    ki = g[GE_KI.start + i]
    k = CS_INT_A.start + i
    if ki > 0.0:
        if cs[CS_SAT] < 0.5:  # anti-windup: integrate only while the motors are not saturated
            cs[k] += ex * dt
        lim = g[GE_IMAX.start + i] / ki
        cs[k] = clamp(cs[k], -lim, lim)
    return ref[REF_ACC.start + i] - g[GE_KX.start + i] * ex - g[GE_KV.start + i] * ev - ki * cs[k]


@njit(cache=True, error_model="numpy")
def flat_rates6(ref: np.ndarray, Rc: tuple, F: float) -> tuple:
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
    and its derivative likewise. ``Rc`` (the desired attitude, a 9-tuple row by row) gives
    the axes, ``F`` [m/s^2] > 0. Returns :math:`(p, q, r, \\dot p, \\dot q, \\dot r)`.
    """
    j0, j1, j2 = ref[REF_JERK.start], ref[REF_JERK.start + 1], ref[REF_JERK.start + 2]
    s0, s1, s2 = ref[REF_SNAP.start], ref[REF_SNAP.start + 1], ref[REF_SNAP.start + 2]
    psi, dpsi, ddpsi = ref[REF_YAW], ref[REF_YAWRATE], ref[REF_YAWACC]
    b10, b11, b12 = Rc[0], Rc[3], Rc[6]
    b20, b21, b22 = Rc[1], Rc[4], Rc[7]
    b30, b31, b32 = Rc[2], Rc[5], Rc[8]
    p = dot3s(j0, j1, j2, b20, b21, b22) / F
    q = -dot3s(j0, j1, j2, b10, b11, b12) / F
    Fd = -dot3s(j0, j1, j2, b30, b31, b32)
    d0, d1, d2 = q * b10 - p * b20, q * b11 - p * b21, q * b12 - p * b22  # db3
    Fdd = -(dot3s(s0, s1, s2, b30, b31, b32) + dot3s(j0, j1, j2, d0, d1, d2))
    dd0 = -(s0 + Fdd * b30 + 2.0 * Fd * d0) / F  # ddb3
    dd1 = -(s1 + Fdd * b31 + 2.0 * Fd * d1) / F
    dd2 = -(s2 + Fdd * b32 + 2.0 * Fd * d2) / F
    cy, sy = math.cos(psi), math.sin(psi)
    c0, c1, c2 = cy, sy, 0.0
    e0, e1, e2 = -sy * dpsi, cy * dpsi, 0.0  # dc
    f0, f1, f2 = -sy * ddpsi - cy * dpsi * dpsi, cy * ddpsi - sy * dpsi * dpsi, 0.0  # ddc
    n0, n1, n2 = cross3(b30, b31, b32, c0, c1, c2)
    nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    t0, t1, t2 = cross3(d0, d1, d2, c0, c1, c2)
    u0, u1, u2 = cross3(b30, b31, b32, e0, e1, e2)
    dn0, dn1, dn2 = t0 + u0, t1 + u1, t2 + u2
    t0, t1, t2 = cross3(dd0, dd1, dd2, c0, c1, c2)
    u0, u1, u2 = cross3(d0, d1, d2, e0, e1, e2)
    v0, v1, v2 = cross3(b30, b31, b32, f0, f1, f2)
    ddn0, ddn1, ddn2 = t0 + 2.0 * u0 + v0, t1 + 2.0 * u1 + v1, t2 + 2.0 * u2 + v2
    dn_b1 = dot3s(dn0, dn1, dn2, b10, b11, b12)
    r = -dn_b1 / nn
    a0, a1, a2 = r * b20 - q * b30, r * b21 - q * b31, r * b22 - q * b32  # db1
    rd = (-(dot3s(ddn0, ddn1, ddn2, b10, b11, b12) + dot3s(dn0, dn1, dn2, a0, a1, a2)) / nn
          + dn_b1 * dot3s(dn0, dn1, dn2, b20, b21, b22) / (nn * nn))
    qd = dot3s(b10, b11, b12, dd0, dd1, dd2) - p * r
    pd = -dot3s(b20, b21, b22, dd0, dd1, dd2) + q * r
    return p, q, r, pd, qd, rd


@njit(cache=True, error_model="numpy")
def flat_rates(ref: np.ndarray, R_c: np.ndarray, F: float, w_c: np.ndarray, wdot_c: np.ndarray) -> None:
    """:func:`flat_rates6` of the (3, 3) desired attitude ``R_c``, into ``w_c`` and ``wdot_c`` [rad/s, rad/s^2]."""
    w = flat_rates6(ref, _rows(R_c), F)
    w_c[0], w_c[1], w_c[2] = w[0], w[1], w[2]
    wdot_c[0], wdot_c[1], wdot_c[2] = w[3], w[4], w[5]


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

    Written on scalars and tuples (``quadsim.control._math``: no array views).
    """
    m, grav, dt = g[G_MASS], g[G_GRAV], g[G_DT]
    R = rot9_from_quat(x[I_Q], x[I_Q + 1], x[I_Q + 2], x[I_Q + 3])
    v_W = mat3_vec(R, x[I_V], x[I_V + 1], x[I_V + 2])
    w0, w1, w2 = x[I_W_QUAT], x[I_W_QUAT + 1], x[I_W_QUAT + 2]
    A0, A1, A2 = _accel_axis(x, ref, g, cs, 0, v_W[0], dt), _accel_axis(x, ref, g, cs, 1, v_W[1], dt), \
        _accel_axis(x, ref, g, cs, 2, v_W[2], dt)
    A2 -= grav
    nA = math.sqrt(A0 * A0 + A1 * A1 + A2 * A2)
    if nA < A_MIN:
        b0, b1, b2 = R[2], R[5], R[8]
        nA = A_MIN
    else:
        b0, b1, b2 = -A0 / nA, -A1 / nA, -A2 / nA
    D = desired_axes(b0, b1, b2, ref[REF_YAW])
    Rc = (D[0], D[1], D[2], D[3], D[4], D[5], D[6], D[7], D[8])
    f = -m * (A0 * R[2] + A1 * R[5] + A2 * R[8])
    wrench[0] = clamp(f, g[G_TMIN], g[G_TMAX])
    p, q, r, pd, qd, rd = flat_rates6(ref, Rc, nA)

    # attitude error e_R
    if g[GE_ERR] > 0.5:
        c0, c1, c2, c3 = quat_from_rot9(Rc[0], Rc[1], Rc[2], Rc[3], Rc[4], Rc[5], Rc[6], Rc[7], Rc[8])
        qe0, qe1, qe2, qe3 = quat_conj_product(c0, c1, c2, c3, x[I_Q], x[I_Q + 1], x[I_Q + 2], x[I_Q + 3])
        sgn = 1.0 if qe0 >= 0.0 else -1.0
        eR0, eR1, eR2 = 2.0 * sgn * qe1, 2.0 * sgn * qe2, 2.0 * sgn * qe3
    else:  # E = R_c^T R, entry (i, k) = R_c[0, i] R[0, k] + R_c[1, i] R[1, k] + R_c[2, i] R[2, k]
        E21 = Rc[2] * R[1] + Rc[5] * R[4] + Rc[8] * R[7]
        E12 = Rc[1] * R[2] + Rc[4] * R[5] + Rc[7] * R[8]
        E02 = Rc[0] * R[2] + Rc[3] * R[5] + Rc[6] * R[8]
        E20 = Rc[2] * R[0] + Rc[5] * R[3] + Rc[8] * R[6]
        E10 = Rc[1] * R[0] + Rc[4] * R[3] + Rc[7] * R[6]
        E01 = Rc[0] * R[1] + Rc[3] * R[4] + Rc[6] * R[7]
        eR0, eR1, eR2 = 0.5 * (E21 - E12), 0.5 * (E02 - E20), 0.5 * (E10 - E01)
    # R^T R_c w_c and R^T R_c wdot_c
    t = mat3_vec(Rc, p, q, r)
    c0, c1, c2 = mat3T_vec(R, t[0], t[1], t[2])  # wcb
    t = mat3_vec(Rc, pd, qd, rd)
    d0, d1, d2 = mat3T_vec(R, t[0], t[1], t[2])  # wdcb
    x0, x1, x2 = cross3(w0, w1, w2, c0, c1, c2)
    kr, kw = GE_KR.start, GE_KW.start
    a0 = -g[kr] * eR0 - g[kw] * (w0 - c0) - x0 + d0
    a1 = -g[kr + 1] * eR1 - g[kw + 1] * (w1 - c1) - x1 + d1
    a2 = -g[kr + 2] * eR2 - g[kw + 2] * (w2 - c2) - x2 + d2
    wrench[1], wrench[2], wrench[3] = body_torque3(g, G_J.start, a0, a1, a2, w0, w1, w2)
