r"""LQR on the hover linearization (model-spec section 7), with optional integral action.

Design model: the exact hover Jacobians of spec section 7 at :math:`\psi_0=0`, state
:math:`\delta\mathbf x=(\delta\mathbf p,\delta\mathbf v_B,\delta\boldsymbol\Phi,\delta\boldsymbol\omega)`,
input :math:`(\delta T,\boldsymbol\tau)`, optionally augmented with :math:`\dot{\mathbf x}_I=\delta\mathbf p`.
The gain :math:`K` solves the continuous (CARE) or, at the control period with a zero-order hold,
the discrete (DARE) Riccati equation (:func:`quadsim.control.tuning.lqr_gain`).

Tracking: errors are taken in the **heading frame** of the reference yaw, so that the
:math:`\psi_0=0` model applies at any heading: :math:`\delta\mathbf p = R_z(\psi_r)^T(\mathbf p-\mathbf p_r)`,
:math:`\delta\mathbf v = R_z(\psi_r)^T(\mathbf v_W-\mathbf v_r)`, angle errors
:math:`(\phi-\phi_r,\theta-\theta_r,\mathrm{wrap}(\psi-\psi_r))`, rate errors
:math:`\boldsymbol\omega-\boldsymbol\omega_r`, and the command is

.. math::
    T = m(g - a_{H,z}) + \delta T,\qquad \boldsymbol\tau = J(\ddot\phi_r,\ddot\theta_r,\ddot\psi_r) + \delta\boldsymbol\tau
        + \boldsymbol\omega\times J\boldsymbol\omega,
    \qquad (\delta T,\delta\boldsymbol\tau) = -K\,\mathbf e,

with the feed-forward of the *linear* model (spec 7: :math:`\delta\dot u=-g\delta\theta`,
:math:`\delta\dot v=g\delta\phi`): :math:`\phi_r=a_{H,y}/g`, :math:`\theta_r=-a_{H,x}/g`, their rates
from the jerk and accelerations from the snap (:math:`\mathbf a_H=R_z(\psi_r)^T\ddot{\mathbf p}_r`,
the yaw-rate coupling of the heading frame is neglected).

Validity: the hover linearization (spec section 9) — tilts up to about 10-15 deg, small rates.
It recovers from a 60 deg tilt (tested) but is **not** meant for large attitudes: the Euler
angles of the error are singular at 90 deg pitch and meaningless upside down. Use the geometric
or PID controller for those.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsim.control._math import attitude_and_world_velocity_into, clamp, cross, flat_matvec
from quadsim.control.layout import CS_INT_A, CS_SAT, G_DT, G_GRAV, G_HEAD, G_J, G_MASS, G_TMAX, G_TMIN
from quadsim.model.frames import wrap_pi
from quadsim.model.rotation import euler_from_quat
from quadsim.model.state import I_EULER, I_P, I_PITCH, I_V, I_W_EULER, I_W_QUAT, NX_EULER, Q_WB, W_B_QUAT
from quadsim.traj.flat import REF_ACC, REF_JERK, REF_POS, REF_SNAP, REF_VEL, REF_YAW, REF_YAWACC, REF_YAWRATE

#: Error-state size with integral action: 12 hover states + 3 position integrals.
NE_LQR = 15
LQ_K = slice(G_HEAD, G_HEAD + 4 * NE_LQR)  # gain K (4, 15) row-major; integral columns 0 without integral action
LQ_IMAX = slice(G_HEAD + 4 * NE_LQR, G_HEAD + 4 * NE_LQR + 3)  # integral clamp [m s]
LQ_TILT = G_HEAD + 4 * NE_LQR + 3  # limit of the feed-forward angles [rad]
LQ_SIZE = G_HEAD + 4 * NE_LQR + 4


@njit(cache=True, error_model="numpy")
def _heading(c: float, s: float, v: np.ndarray, out: np.ndarray) -> None:
    """``out = R_z(psi)^T v`` with c = cos psi, s = sin psi."""
    out[0] = c * v[0] + s * v[1]
    out[1] = -s * v[0] + c * v[1]
    out[2] = v[2]


#: :func:`lqr_step`'s scratch block: its temporary vectors one after the other, the error vector last.
_WS_E = 46
_WS_SIZE = _WS_E + NE_LQR


@njit(cache=True, error_model="numpy")
def lqr_step(t: float, x: np.ndarray, ref: np.ndarray, g: np.ndarray, cs: np.ndarray, wrench: np.ndarray) -> None:
    """One update of the LQR tracker (module docstring); ``cs`` is updated in place.

    Parameters are those of :func:`quadsim.control.geometric.geometric_step`; ``g`` is packed by
    :func:`quadsim.control.tuning.pack_lqr`.
    """
    m, grav, dt = g[G_MASS], g[G_GRAV], g[G_DT]
    J = g[G_J]
    ws = np.empty(_WS_SIZE)  # one scratch block for the temporary vectors (views below), not 13 allocations
    R = ws[0:9].reshape((3, 3))
    v = ws[9:12]
    attitude_and_world_velocity_into(x, R, v)
    eul = ws[12:15]
    euler_from_quat(x[Q_WB], eul)
    psi = ref[REF_YAW]
    c, s = math.cos(psi), math.sin(psi)
    d = ws[15:18]
    h = ws[18:21]
    e = ws[_WS_E:_WS_E + NE_LQR]
    for i in range(3):
        d[i] = x[I_P + i] - ref[REF_POS.start + i]
    _heading(c, s, d, h)
    for i in range(3):
        e[I_P + i] = h[i]
    for i in range(3):
        d[i] = v[i] - ref[REF_VEL.start + i]
    _heading(c, s, d, h)
    for i in range(3):
        e[I_V + i] = h[i]
    a_H = ws[21:24]
    j_H = ws[24:27]
    s_H = ws[27:30]
    _heading(c, s, ref[REF_ACC], a_H)
    _heading(c, s, ref[REF_JERK], j_H)
    _heading(c, s, ref[REF_SNAP], s_H)
    tilt = g[LQ_TILT]
    phi_r = clamp(a_H[1] / grav, -tilt, tilt)
    theta_r = clamp(-a_H[0] / grav, -tilt, tilt)
    e[I_EULER] = wrap_pi(eul[0] - phi_r)
    e[I_PITCH] = eul[1] - theta_r
    e[I_EULER + 2] = wrap_pi(eul[2] - psi)
    w_r0, w_r1, w_r2 = j_H[1] / grav, -j_H[0] / grav, ref[REF_YAWRATE]
    e[I_W_EULER] = x[I_W_QUAT] - w_r0  # e: the Euler-form state error (quadsim.model.state)
    e[I_W_EULER + 1] = x[I_W_QUAT + 1] - w_r1
    e[I_W_EULER + 2] = x[I_W_QUAT + 2] - w_r2
    eI = cs[CS_INT_A]
    for i in range(3):
        e[NX_EULER + i] = eI[i]
    u = ws[30:34]
    for k in range(4):
        acc = 0.0
        for i in range(NE_LQR):
            acc += g[LQ_K.start + k * NE_LQR + i] * e[i]
        u[k] = -acc
    wrench[0] = clamp(m * (grav - a_H[2]) + u[0], g[G_TMIN], g[G_TMAX])
    alpha_r = ws[34:37]
    alpha_r[0], alpha_r[1], alpha_r[2] = s_H[1] / grav, -s_H[0] / grav, ref[REF_YAWACC]
    tau_ff = ws[37:40]
    flat_matvec(J, alpha_r, tau_ff)
    Jw = ws[40:43]
    flat_matvec(J, x[W_B_QUAT], Jw)
    gyro = ws[43:46]
    cross(x[W_B_QUAT], Jw, gyro)
    for i in range(3):  # feed-forward + LQR + gyroscopic compensation (zero at hover)
        wrench[1 + i] = tau_ff[i] + u[1 + i] + gyro[i]
    if cs[CS_SAT] < 0.5:  # integral of the heading-frame position error, frozen while saturated
        for i in range(3):
            lim = g[LQ_IMAX.start + i]
            eI[i] = clamp(eI[i] + e[i] * dt, -lim, lim)
