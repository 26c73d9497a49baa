r"""The equations of motion: the one implementation, compiled with Numba (model-spec sections 2-4).

Everything that simulates or linearizes the vehicle calls these functions; nothing else in the
library restates them. Independent derivations (a separately written NumPy reference, MuJoCo)
live in the tests and prove them right.

The core functions take and return scalars (tuples), so they compile to straight-line code
without allocations and can be called per vehicle from vectorised batch loops; the array
wrappers :func:`rhs_quaternion` and :func:`rhs_euler` serve the single-vehicle paths.

Inputs are the body wrench :math:`(T,\boldsymbol\tau)`, from the squared rotor speeds through
the mixer (spec section 4, built from geometry in :mod:`quadsim.model.rotor`). Optional extra
forces and torques :math:`\mathbf f_e, \boldsymbol\tau_e` (spec section 5.1: linear drag and
rotational damping) are zero unless the vehicle sets them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from quadsim.model.effects import (EP_FLAP, EP_FLAP_LAT, EP_GE, EP_GROUND, EP_GROUND_Z, EP_IDRAG, EP_JR, EP_MASS,
                                   EP_MOTOR, EP_QDRAG, EP_RDRAG, EP_RR, EP_UREL, MASS_CHANGING, MASS_CONSTANT,
                                   MASS_PAPER000, fault_factor, ground_effect_factor, ground_force_W, mass_at, motor_rate,
                                   wind_at)
from quadsim.model.inputs import rotor_speed_and_rate
from quadsim.model.plant import EulerPlant, QuatPlant
from quadsim.model.precision import cast_like
from quadsim.model.params import PV_DAMP, PV_DRAG, PV_G, PV_J, PV_JINV, PV_MASS, PV_SIZE
from quadsim.model.rotation import rot9_from_euler, rot9_from_quat
from quadsim.model.rotor_aero import rotor_aero_wrench_ep
from quadsim.model.state import (EULER_CODE, I_EULER, I_Q, I_V, I_W_EULER, I_W_QUAT, I_Z, NX_EULER,
                                 NX_QUAT, QUAT_CODE)

#: Below this cos(pitch) the Euler kinematics are refused (spec section 2, "Singularity"); a pitch
#: integrated past +-90 deg has cos(pitch) < 0 and is refused as well.
EULER_COS_PITCH_MIN = 1e-6

_J0 = PV_J.start
_JI0 = PV_JINV.start
_D0 = PV_DRAG.start
_R0 = PV_DAMP.start


@njit(cache=True)
def body_wrench(omega_sq: np.ndarray, mixer: np.ndarray, wrench: np.ndarray) -> None:
    r"""Body wrench :math:`(T,\tau_x,\tau_y,\tau_z) = M\,\omega^2`, spec section 4.

    Parameters
    ----------
    omega_sq : ndarray, shape (N,)
        Squared rotor speeds [(rad/s)^2].
    mixer : ndarray, shape (4, N)
        Mixer matrix from :func:`quadsim.model.rotor.mixer_matrix`.
    wrench : ndarray, shape (4,)
        Output: total thrust T [N] along -z_B and body torque tau_B [N m].
    """
    for k in range(4):
        s = 0.0
        for i in range(omega_sq.shape[0]):
            s += mixer[k, i] * omega_sq[i]
        wrench[k] = s


@njit(cache=True, inline="always")  # inlined so that batch loops vectorise
def linear_and_angular(u, v, w, p, q, r, R, T, tx, ty, tz, P, i) -> tuple:
    r"""Translational and rotational accelerations shared by both attitude forms (spec section 2).

    .. math::
        \dot{\mathbf v}_B = -\boldsymbol\omega\times\mathbf v_B + g R^T\mathbf e_3
            - \tfrac{T}{m}\mathbf e_3 + \tfrac{\mathbf f_e}{m}, \qquad
        J\dot{\boldsymbol\omega} = \boldsymbol\tau - \boldsymbol\omega\times J\boldsymbol\omega
            + \boldsymbol\tau_e

    with :math:`\mathbf f_e=-R^T D_t R\,\mathbf v_B`, :math:`\boldsymbol\tau_e=-D_r\boldsymbol\omega`
    (spec 5.1; zero by default).

    Parameters
    ----------
    u, v, w : float
        Body velocity v_B [m/s].
    p, q, r : float
        Body rates w_B [rad/s].
    R : tuple of 9 floats
        R_WB, row-major.
    T, tx, ty, tz : float
        Thrust [N] along -z_B and body torque [N m].
    P : ndarray, shape (PV_SIZE, N)
        Packed parameters (:mod:`quadsim.model.params`) of N vehicles, one per column.
    i : int
        The vehicle's column in ``P`` (0 for a single vehicle).

    Returns
    -------
    tuple
        (du, dv, dw, dp, dq, dr): v_B dot [m/s^2] and w_B dot [rad/s^2].
    """
    m = P[PV_MASS, i]
    g = P[PV_G, i]
    # f_e = -R^T D_t R v_B  (spec 5.1, world-frame linear drag expressed in body axes)
    vW0 = R[0] * u + R[1] * v + R[2] * w
    vW1 = R[3] * u + R[4] * v + R[5] * w
    vW2 = R[6] * u + R[7] * v + R[8] * w
    dW0, dW1, dW2 = P[_D0, i] * vW0, P[_D0 + 1, i] * vW1, P[_D0 + 2, i] * vW2
    fe0 = -(R[0] * dW0 + R[3] * dW1 + R[6] * dW2)
    fe1 = -(R[1] * dW0 + R[4] * dW1 + R[7] * dW2)
    fe2 = -(R[2] * dW0 + R[5] * dW1 + R[8] * dW2)

    # v_B dot = -w x v + g R^T e3 - (T/m) e3 + f_e/m   (spec section 2; R^T e3 = third row of R)
    du = (r * v - q * w) + g * R[6] + fe0 / m
    dv = (p * w - r * u) + g * R[7] + fe1 / m
    dw = (q * u - p * v) + g * R[8] - T / m + fe2 / m

    # J w dot = tau - w x (J w) + tau_e,  tau_e = -D_r w   (spec section 2, 5.1)
    h0 = P[_J0, i] * p + P[_J0 + 1, i] * q + P[_J0 + 2, i] * r
    h1 = P[_J0 + 3, i] * p + P[_J0 + 4, i] * q + P[_J0 + 5, i] * r
    h2 = P[_J0 + 6, i] * p + P[_J0 + 7, i] * q + P[_J0 + 8, i] * r
    m0 = tx - (q * h2 - r * h1) - P[_R0, i] * p
    m1 = ty - (r * h0 - p * h2) - P[_R0 + 1, i] * q
    m2 = tz - (p * h1 - q * h0) - P[_R0 + 2, i] * r
    dp = P[_JI0, i] * m0 + P[_JI0 + 1, i] * m1 + P[_JI0 + 2, i] * m2
    dq = P[_JI0 + 3, i] * m0 + P[_JI0 + 4, i] * m1 + P[_JI0 + 5, i] * m2
    dr = P[_JI0 + 6, i] * m0 + P[_JI0 + 7, i] * m1 + P[_JI0 + 8, i] * m2
    return du, dv, dw, dp, dq, dr


@njit(cache=True, inline="always")  # inlined so that batch loops vectorise
def quaternion_rhs(u, v, w, q0, q1, q2, q3, p, q, r, T, tx, ty, tz, P, i) -> tuple:
    r"""Right-hand side of the 13-state quaternion form, spec section 3 (scalar core).

    .. math::
        \dot{\mathbf p}=R(\mathbf q)\mathbf v_B,\qquad
        \dot{\mathbf q}=\tfrac12\,\mathbf q\otimes(0,\boldsymbol\omega),

    with :math:`\dot{\mathbf v}_B, \dot{\boldsymbol\omega}` from :func:`linear_and_angular`.
    The position does not enter; returns the 13 derivatives in state order, in the float type of
    the inputs (float64, or float32 in a float32 batch: :mod:`quadsim.model.precision`).
    """
    R = rot9_from_quat(q0, q1, q2, q3)
    dx = R[0] * u + R[1] * v + R[2] * w  # p dot = R v_B
    dy = R[3] * u + R[4] * v + R[5] * w
    dz = R[6] * u + R[7] * v + R[8] * w
    half = cast_like(0.5, q0)  # the state's float type (float64, or float32 in a float32 batch)
    dq0 = half * (-p * q1 - q * q2 - r * q3)  # q dot = 1/2 Omega(w) q  (spec section 3)
    dq1 = half * (p * q0 + r * q2 - q * q3)
    dq2 = half * (q * q0 - r * q1 + p * q3)
    dq3 = half * (r * q0 + q * q1 - p * q2)
    du, dv, dw, dp, dq, dr = linear_and_angular(u, v, w, p, q, r, R, T, tx, ty, tz, P, i)
    return dx, dy, dz, du, dv, dw, dq0, dq1, dq2, dq3, dp, dq, dr


@njit(cache=True, inline="always")  # inlined so that batch loops vectorise
def euler_rhs(u, v, w, phi, theta, psi, p, q, r, T, tx, ty, tz, P, i) -> tuple:
    r"""Right-hand side of the 12-state ZYX-Euler form, spec section 2 (scalar core).

    .. math::
        \dot{\mathbf p}=R(\boldsymbol\Phi)\mathbf v_B,\qquad
        \dot{\boldsymbol\Phi}=W(\boldsymbol\Phi)\boldsymbol\omega,\quad
        W=\begin{bmatrix}1&s_\phi t_\theta&c_\phi t_\theta\\0&c_\phi&-s_\phi\\
        0&s_\phi/c_\theta&c_\phi/c_\theta\end{bmatrix}

    Undefined at :math:`\cos\theta=0`; the integrators stop before it
    (:data:`EULER_COS_PITCH_MIN`). Returns the 12 derivatives in state order.
    """
    R = rot9_from_euler(phi, theta, psi)
    dx = R[0] * u + R[1] * v + R[2] * w  # p dot = R v_B
    dy = R[3] * u + R[4] * v + R[5] * w
    dz = R[6] * u + R[7] * v + R[8] * w
    sf, cf = math.sin(phi), math.cos(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    qr = q * sf + r * cf
    dphi = p + qr * tt  # phi dot    (spec section 2, components)
    dtheta = q * cf - r * sf  # theta dot
    dpsi = qr / ct  # psi dot
    du, dv, dw, dp, dq, dr = linear_and_angular(u, v, w, p, q, r, R, T, tx, ty, tz, P, i)
    return dx, dy, dz, du, dv, dw, dphi, dtheta, dpsi, dp, dq, dr


@njit(cache=True, inline="always", error_model="numpy")  # inlined: called at every stage of the fixed-step loops
def rigid_body_quat(x: np.ndarray, T: float, tx: float, ty: float, tz: float, P: np.ndarray, xdot: np.ndarray) -> None:
    """Array form of :func:`quaternion_rhs` into ``xdot`` (see :func:`rigid_body`)."""
    d = quaternion_rhs(x[I_V], x[I_V + 1], x[I_V + 2], x[I_Q], x[I_Q + 1], x[I_Q + 2], x[I_Q + 3],
                       x[I_W_QUAT], x[I_W_QUAT + 1], x[I_W_QUAT + 2], T, tx, ty, tz, P, 0)
    for k in range(NX_QUAT):
        xdot[k] = d[k]


@njit(cache=True, inline="always", error_model="numpy")
def rigid_body_euler(x: np.ndarray, T: float, tx: float, ty: float, tz: float, P: np.ndarray, xdot: np.ndarray) -> None:
    """Array form of :func:`euler_rhs` into ``xdot`` (see :func:`rigid_body`)."""
    e = euler_rhs(x[I_V], x[I_V + 1], x[I_V + 2], x[I_EULER], x[I_EULER + 1], x[I_EULER + 2],
                  x[I_W_EULER], x[I_W_EULER + 1], x[I_W_EULER + 2], T, tx, ty, tz, P, 0)
    for k in range(NX_EULER):
        xdot[k] = e[k]


@njit(cache=True, inline="always", error_model="numpy")
def rigid_body(model: int, x: np.ndarray, T: float, tx: float, ty: float, tz: float, P: np.ndarray,
               xdot: np.ndarray) -> None:
    """Array form of :func:`quaternion_rhs` / :func:`euler_rhs` (by ``model``) into ``xdot``.

    ``x`` has the layout of :mod:`quadsim.model.state` (rigid-body states first); ``(T, tx, ty, tz)``
    is the body wrench [N, N m]; ``P`` the packed parameters as one column, shape (PV_SIZE, 1)
    (made once per run: a reshape per call cost the fixed-step loop two thirds of its speed).
    """
    if model == QUAT_CODE:
        rigid_body_quat(x, T, tx, ty, tz, P, xdot)
    else:
        rigid_body_euler(x, T, tx, ty, tz, P, xdot)


@njit(cache=True, inline="always", error_model="numpy")
def body_rhs(model: int, x: np.ndarray, wrench: np.ndarray, P: np.ndarray, xdot: np.ndarray) -> None:
    """:func:`rigid_body` for a wrench array ``(T, tau_x, tau_y, tau_z)`` (4,)."""
    rigid_body(model, x, wrench[0], wrench[1], wrench[2], wrench[3], P, xdot)


def plant_rhs_wrench(plant, x: np.ndarray, wrench: np.ndarray, xdot: np.ndarray) -> None:
    """:func:`body_rhs` of a :class:`~quadsim.model.plant.Plant` under ``wrench`` (4,).

    Compiled, a :class:`~quadsim.model.plant.QuatPlant` or :class:`~quadsim.model.plant.EulerPlant`
    selects its attitude form by type, so only that form is compiled.
    """
    body_rhs(plant.model, x, wrench, plant.P, xdot)


_FORM_RHS = {QuatPlant: rigid_body_quat, EulerPlant: rigid_body_euler}


@overload(plant_rhs_wrench, inline="always", jit_options={"error_model": "numpy"})
def _plant_rhs_wrench(plant, x, wrench, xdot):
    form = _FORM_RHS.get(getattr(plant, "instance_class", None))
    if form is None:
        def generic(plant, x, wrench, xdot):
            body_rhs(plant.model, x, wrench, plant.P, xdot)
        return generic

    def impl(plant, x, wrench, xdot):
        form(x, wrench[0], wrench[1], wrench[2], wrench[3], plant.P, xdot)
    return impl


@njit(cache=True)
def rhs_quaternion(x: np.ndarray, wrench: np.ndarray, pvec: np.ndarray, xdot: np.ndarray) -> None:
    """Array form of :func:`quaternion_rhs`: state ``x = [p_W, v_B, q_WB, w_B]`` (13,) -> ``xdot``."""
    body_rhs(QUAT_CODE, x, wrench, pvec.reshape((pvec.shape[0], 1)), xdot)


@njit(cache=True)
def rhs_euler(x: np.ndarray, wrench: np.ndarray, pvec: np.ndarray, xdot: np.ndarray) -> None:
    """Array form of :func:`euler_rhs`: state ``x = [p_W, v_B, (phi, theta, psi), w_B]`` (12,) -> ``xdot``."""
    body_rhs(EULER_CODE, x, wrench, pvec.reshape((pvec.shape[0], 1)), xdot)


# ---------------------------------------------------------------------------------------------
# The plant with the optional effects (docs/physics.md). Same equations of motion as above; the
# effects enter only as the spec's f_e, tau_e (and, for changing mass, as m(t), J(t)).


@njit(cache=True)
def extra_accelerations(fx, fy, fz, mx, my, mz, P, i) -> tuple:
    r"""Accelerations of extra body forces and torques: :math:`\mathbf f_e/m` and :math:`J^{-1}\boldsymbol\tau_e`
    (spec section 2, the terms :math:`\mathbf f_e`, :math:`\boldsymbol\tau_e`; vehicle column ``i`` of ``P``).

    Returns (du, dv, dw [m/s^2], dp, dq, dr [rad/s^2]) to add to :func:`linear_and_angular`'s.
    """
    m = P[PV_MASS, i]
    dp = P[_JI0, i] * mx + P[_JI0 + 1, i] * my + P[_JI0 + 2, i] * mz
    dq = P[_JI0 + 3, i] * mx + P[_JI0 + 4, i] * my + P[_JI0 + 5, i] * mz
    dr = P[_JI0 + 6, i] * mx + P[_JI0 + 7, i] * my + P[_JI0 + 8, i] * mz
    return fx / m, fy / m, fz / m, dp, dq, dr


@njit(cache=True)
def _set_mass(P: np.ndarray, dm: float, dj0: float, dj1: float, dj2: float, pv: np.ndarray) -> None:
    """``pv`` = the parameter column ``P`` (PV_SIZE, 1) with m - dm and J - diag(dJ) (and its inverse, by the adjugate)."""
    for k in range(P.shape[0]):
        pv[k] = P[k, 0]
    pv[PV_MASS] = P[PV_MASS, 0] - dm
    pv[_J0] -= dj0
    pv[_J0 + 4] -= dj1
    pv[_J0 + 8] -= dj2
    a, b, c = pv[_J0], pv[_J0 + 1], pv[_J0 + 2]
    d, e, f = pv[_J0 + 3], pv[_J0 + 4], pv[_J0 + 5]
    g, h, k = pv[_J0 + 6], pv[_J0 + 7], pv[_J0 + 8]
    A, B, C = e * k - f * h, -(d * k - f * g), d * h - e * g
    det = a * A + b * B + c * C
    inv = (A, -(b * k - c * h), b * f - c * e, B, a * k - c * g, -(a * f - c * d), C, -(a * h - b * g), a * e - b * d)
    for j in range(9):
        pv[_JI0 + j] = inv[j] / det


class EffectsWork(NamedTuple):
    """Scratch arrays of :func:`effects_rhs` (one set per running vehicle)."""

    pv: np.ndarray  # (PV_SIZE,) the packed parameters at t (changing mass)
    S: np.ndarray  # (3, N) rotor speeds [rad/s], their rates [rad/s^2], rotor force factors


def effects_work(n_rotors: int) -> EffectsWork:
    """Fresh :class:`EffectsWork` for a plant of ``n_rotors`` rotors."""
    return EffectsWork(np.empty(PV_SIZE), np.empty((3, n_rotors)))


@njit(cache=True)
def rotor_speeds(t: float, x: np.ndarray, nb: int, command, EP: np.ndarray, k_F: np.ndarray, S: np.ndarray,
                 xdot: np.ndarray) -> None:
    r"""Rotor speeds ``S[0]`` [rad/s] and their rates ``S[1]`` [rad/s^2] at ``t`` (docs/physics.md 1-2).

    With motor dynamics (spec 5.3) the speeds are the motor states ``x[nb:]``; their derivatives
    :math:`\dot\omega_i` (:func:`~quadsim.model.effects.motor_rate` toward the command table at ``t``)
    go to ``S[1]`` and ``xdot[nb:]``. Otherwise the speeds are the command table itself and the
    rates its slope (:func:`~quadsim.model.inputs.rotor_speed_and_rate`).
    """
    rotor_speed_and_rate(t, command.times, command.values, command.kind, k_F, S[0], S[1])
    if EP[EP_MOTOR] > 0.0:
        for i in range(k_F.shape[0]):
            wc = S[0, i]
            S[0, i] = x[nb + i]
            S[1, i] = motor_rate(x[nb + i], wc, EP)
            xdot[nb + i] = S[1, i]


@njit(cache=True)
def rotor_sums(spin: np.ndarray, S: np.ndarray) -> tuple:
    r""":math:`\sum_i\omega_i` (rotor drag), :math:`\Omega_r=\sum_i s_i\omega_i` and :math:`\dot\Omega_r` (spec 5.4)."""
    w_sum = 0.0
    omega_r = 0.0
    omega_r_dot = 0.0
    for i in range(spin.shape[0]):
        w_sum += S[0, i]
        omega_r += spin[i] * S[0, i]
        omega_r_dot += spin[i] * S[1, i]
    return w_sum, omega_r, omega_r_dot


@njit(cache=True)
def rotor_wrench(t: float, z: float, R: tuple, rotors, fx, S: np.ndarray) -> tuple:
    r"""Rotor forces and torques :math:`(\mathbf F_B,\boldsymbol\tau_B)=E\,(e_i\,g_i\,\omega_i^2)` (docs/physics.md 5, 7).

    :math:`E` is the full effectiveness (tilted rotors, spec section 4), :math:`e_i(t)` the fault
    efficiency (:func:`~quadsim.model.effects.fault_factor`), :math:`g_i(h_i)` the ground effect
    at the rotor's height above the plane, :math:`h_i=z_g-(z+(R\mathbf r_i)_z)`
    (:func:`~quadsim.model.effects.ground_effect_factor`, when on). The factors
    :math:`e_i g_i\omega_i^2` are left in ``S[2]``. Returns (F_x, F_y, F_z [N], tau_x, tau_y, tau_z [N m]).
    """
    EP = fx.EP
    E, p_B = rotors.E, rotors.p_B
    ge = EP[EP_GROUND] > 0.0 and EP[EP_GE] > 0.0
    n = E.shape[1]
    for i in range(n):
        wi = S[0, i]
        f = fault_factor(t, fx.FAULTS, i) * wi * wi
        if ge:  # rotor height above the plane: z_g - (z + (R r_i)_z)
            zr = z + R[6] * p_B[i, 0] + R[7] * p_B[i, 1] + R[8] * p_B[i, 2]
            f *= ground_effect_factor(EP[EP_GROUND_Z] - zr, EP[EP_RR])
        S[2, i] = f
    F0 = F1 = F2 = M0 = M1 = M2 = 0.0
    for i in range(n):
        F0 += E[0, i] * S[2, i]
        F1 += E[1, i] * S[2, i]
        F2 += E[2, i] * S[2, i]
        M0 += E[3, i] * S[2, i]
        M1 += E[4, i] * S[2, i]
        M2 += E[5, i] * S[2, i]
    return F0, F1, F2, M0, M1, M2


@njit(cache=True)
def mass_now(t: float, P: np.ndarray, fx, pv: np.ndarray):
    r"""Mass and inertia at ``t`` (spec 5.2, docs/physics.md 6): the parameter column and the rates.

    With a mass model (``EP_MASS`` > 0) the shed mass and inertia of
    :func:`~quadsim.model.effects.mass_at` are taken off ``P`` into ``pv`` (its inverse inertia by
    the adjugate). Returns (parameter column (PV_SIZE, 1), mass model code, :math:`\dot m` [kg/s],
    :math:`\dot J_{x,y,z}` [kg m^2/s]).
    """
    mass_model = int(fx.EP[EP_MASS])
    P2 = P
    m_dot = jd0 = jd1 = jd2 = 0.0
    if mass_model != MASS_CONSTANT:
        dm, dj0, dj1, dj2, m_dot, jd0, jd1, jd2 = mass_at(t, fx.EP, fx.DROPS)
        _set_mass(P, dm, dj0, dj1, dj2, pv)
        P2 = pv.reshape((pv.shape[0], 1))
    return P2, mass_model, m_dot, jd0, jd1, jd2


@njit(cache=True)
def aero_forces(fe: tuple, t: float, R: tuple, v_B: tuple, P: np.ndarray, fx, w_sum: float) -> tuple:
    r"""Add the air forces to the body force :math:`\mathbf f_e` (docs/physics.md 3-4).

    Returns :math:`\mathbf f_e` and the air-relative velocity :math:`\mathbf v_a` (6 floats).

    Air-relative velocity :math:`\mathbf v_a=\mathbf v_B-R^T\mathbf w_W(t)`
    (:func:`~quadsim.model.effects.wind_at`). Terms: the wind correction :math:`+R^TD_t\mathbf w_W`
    of the linear drag (so spec 5.1's :math:`-R^TD_tR\mathbf v_B` acts on :math:`\mathbf v_a`),
    quadratic drag :math:`-c_k|\mathbf v_a|v_{a,k}`, rotor drag :math:`-K_k(\sum_i\omega_i)v_{a,k}`
    (Foerster 2015).
    """
    EP = fx.EP
    fe0, fe1, fe2 = fe
    u, v, w = v_B
    ww0, ww1, ww2 = wind_at(t, EP, fx.WIND_EV, fx.TURB)
    wb0 = R[0] * ww0 + R[3] * ww1 + R[6] * ww2
    wb1 = R[1] * ww0 + R[4] * ww1 + R[7] * ww2
    wb2 = R[2] * ww0 + R[5] * ww1 + R[8] * ww2
    va0, va1, va2 = u - wb0, v - wb1, w - wb2
    # linear drag on the air-relative velocity: the base adds -R^T D_t R v_B, so add R^T D_t w_W
    d0, d1, d2 = P[_D0, 0] * ww0, P[_D0 + 1, 0] * ww1, P[_D0 + 2, 0] * ww2
    fe0 += R[0] * d0 + R[3] * d1 + R[6] * d2
    fe1 += R[1] * d0 + R[4] * d1 + R[7] * d2
    fe2 += R[2] * d0 + R[5] * d1 + R[8] * d2
    c0, c1, c2 = EP[EP_QDRAG.start], EP[EP_QDRAG.start + 1], EP[EP_QDRAG.start + 2]
    if c0 != 0.0 or c1 != 0.0 or c2 != 0.0:  # quadratic drag -c_k |v_a| v_a,k
        sp = math.sqrt(va0 * va0 + va1 * va1 + va2 * va2)
        fe0 -= c0 * sp * va0
        fe1 -= c1 * sp * va1
        fe2 -= c2 * sp * va2
    fe0 -= EP[EP_RDRAG.start] * w_sum * va0  # rotor drag -K (sum omega) v_a (Foerster 2015)
    fe1 -= EP[EP_RDRAG.start + 1] * w_sum * va1
    fe2 -= EP[EP_RDRAG.start + 2] * w_sum * va2
    return fe0, fe1, fe2, va0, va1, va2


@njit(cache=True)
def ground_contact(fe: tuple, z: float, R: tuple, v_B: tuple, EP: np.ndarray) -> tuple:
    r"""Add the ground plane's contact force :math:`R^T\mathbf F_{g,W}` to :math:`\mathbf f_e` (docs/physics.md 5)."""
    fe0, fe1, fe2 = fe
    u, v, w = v_B
    vW0 = R[0] * u + R[1] * v + R[2] * w
    vW1 = R[3] * u + R[4] * v + R[5] * w
    vW2 = R[6] * u + R[7] * v + R[8] * w
    g0, g1, g2 = ground_force_W(z, vW0, vW1, vW2, EP)
    fe0 += R[0] * g0 + R[3] * g1 + R[6] * g2
    fe1 += R[1] * g0 + R[4] * g1 + R[7] * g2
    fe2 += R[2] * g0 + R[5] * g1 + R[8] * g2
    return fe0, fe1, fe2


@njit(cache=True)
def mass_flow_terms(fe: tuple, te: tuple, mass_model: int, m_dot: float, jd: tuple, v_B: tuple, w_B: tuple,
                    EP: np.ndarray) -> tuple:
    r"""Add the mass-flow terms of spec 5.2 to :math:`(\mathbf f_e,\boldsymbol\tau_e)`; returns both.

    Default model (MASS_CHANGING): ejection with relative velocity :math:`\mathbf u_{rel}`,
    :math:`\mathbf f_e \mathrel{+}= \dot m\,\mathbf u_{rel}`. ``paper000`` (MASS_PAPER000, P000 eqs. 7-8):
    :math:`\mathbf f_e \mathrel{-}= \dot m\,\mathbf v_B`, :math:`\boldsymbol\tau_e \mathrel{-}= \dot J\boldsymbol\omega`.
    """
    fe0, fe1, fe2 = fe
    te0, te1, te2 = te
    if mass_model == MASS_CHANGING:  # ejection with relative velocity u_rel: + m_dot u_rel (spec 5.2)
        fe0 += m_dot * EP[EP_UREL.start]
        fe1 += m_dot * EP[EP_UREL.start + 1]
        fe2 += m_dot * EP[EP_UREL.start + 2]
    elif mass_model == MASS_PAPER000:  # paper000: v dot += -(m_dot/m) v, w dot += -J^-1 J_dot w (P000 eqs. 7-8)
        fe0 -= m_dot * v_B[0]
        fe1 -= m_dot * v_B[1]
        fe2 -= m_dot * v_B[2]
        te0 -= jd[0] * w_B[0]
        te1 -= jd[1] * w_B[1]
        te2 -= jd[2] * w_B[2]
    return (fe0, fe1, fe2), (te0, te1, te2)


@njit(cache=True)
def effects_rhs(t: float, x: np.ndarray, command, plant, work, xdot: np.ndarray) -> None:
    r"""Right-hand side of the plant with the optional effects (docs/physics.md), into ``xdot``.

    State: the rigid-body states of the plant's form (13 quaternion / 12 Euler,
    :mod:`quadsim.model.state`), then, with motor dynamics on, one rotor speed [rad/s] per rotor.
    The effects enter the one set of equations of motion only as the spec's extra force
    :math:`\mathbf f_e` and torque :math:`\boldsymbol\tau_e` (spec section 2) and, for changing
    mass, as :math:`m(t)`, :math:`J(t)`. In order:

    1. :func:`rotor_speeds`: motor states or the command table, and their rates;
    2. :func:`rotor_wrench`: :math:`(\mathbf F_B,\boldsymbol\tau_B)` with faults and ground effect;
       :math:`T=-F_z`, the lateral :math:`F_x, F_y` start :math:`\mathbf f_e`, :math:`\boldsymbol\tau_B`
       starts :math:`\boldsymbol\tau+\boldsymbol\tau_e`;
    3. :func:`mass_now`: :math:`m(t)`, :math:`J(t)` (spec 5.2);
    4. :func:`aero_forces` (wind, drag) and :func:`ground_contact` into :math:`\mathbf f_e`;
    5. the rotor gyroscopic and acceleration torques :math:`J_r\Omega_r(q,-p,0)^T+J_r\dot\Omega_r\mathbf e_3`
       (spec 5.4) and :func:`mass_flow_terms`;
    6. the rigid-body core :func:`rigid_body` with :math:`(T,\boldsymbol\tau_B+\boldsymbol\tau_e)`, plus
       :func:`extra_accelerations` of :math:`\mathbf f_e`.

    Parameters
    ----------
    t : float
        Time [s].
    x : ndarray, shape (nx [+ N],)
        State.
    command : quadsim.model.plant.Command
        Rotor command table: the motor command with motor dynamics, else the rotor speeds themselves.
    plant : quadsim.model.plant.EffectsPlant
        Plant (initial mass and inertia in its parameter column), rotors and packed effects.
    work : EffectsWork
        Scratch.
    xdot : ndarray, like ``x``
        Output.
    """
    model = plant.plant.model
    P = plant.plant.P
    EP = plant.fx.EP
    quat = model == QUAT_CODE
    nb = NX_QUAT if quat else NX_EULER
    S = work.S
    rotor_speeds(t, x, nb, command, EP, plant.rotors.k_F, S, xdot)  # 1.
    u, v, w = x[I_V], x[I_V + 1], x[I_V + 2]
    if quat:
        R = rot9_from_quat(x[I_Q], x[I_Q + 1], x[I_Q + 2], x[I_Q + 3])
        p, q, r = x[I_W_QUAT], x[I_W_QUAT + 1], x[I_W_QUAT + 2]
    else:
        R = rot9_from_euler(x[I_EULER], x[I_EULER + 1], x[I_EULER + 2])
        p, q, r = x[I_W_EULER], x[I_W_EULER + 1], x[I_W_EULER + 2]
    z = x[I_Z]
    w_sum, omega_r, omega_r_dot = rotor_sums(plant.rotors.spin, S)
    F0, F1, F2, M0, M1, M2 = rotor_wrench(t, z, R, plant.rotors, plant.fx, S)  # 2.
    T = -F2
    P2, mass_model, m_dot, jd0, jd1, jd2 = mass_now(t, P, plant.fx, work.pv)  # 3.
    fe0, fe1, fe2, va0, va1, va2 = aero_forces((F0, F1, 0.0), t, R, (u, v, w), P, plant.fx, w_sum)  # 4.
    if EP[EP_GROUND] > 0.0:
        fe0, fe1, fe2 = ground_contact((fe0, fe1, fe2), z, R, (u, v, w), EP)
    te0, te1, te2 = M0, M1, M2
    if EP[EP_IDRAG] != 0.0 or EP[EP_FLAP] != 0.0 or EP[EP_FLAP_LAT] != 0.0:  # 4b. rotor aerodynamics
        ro = plant.rotors  # induced drag and blade flapping on the air-relative velocity (docs/physics.md 3a)
        ra = rotor_aero_wrench_ep(va0, va1, va2, p, q, r, S[0], ro.spin, ro.p_B, ro.axis_B, EP)
        fe0, fe1, fe2 = fe0 + ra[0], fe1 + ra[1], fe2 + ra[2]
        te0, te1, te2 = te0 + ra[3], te1 + ra[4], te2 + ra[5]
    jr = EP[EP_JR]
    if jr > 0.0:  # 5. rotor gyroscopic and acceleration torques (spec 5.4)
        te0 += jr * omega_r * q
        te1 -= jr * omega_r * p
        te2 += jr * omega_r_dot
    (fe0, fe1, fe2), (te0, te1, te2) = mass_flow_terms((fe0, fe1, fe2), (te0, te1, te2), mass_model, m_dot,
                                                       (jd0, jd1, jd2), (u, v, w), (p, q, r), EP)
    rigid_body(model, x, T, te0, te1, te2, P2, xdot)  # 6.
    a = extra_accelerations(fe0, fe1, fe2, 0.0, 0.0, 0.0, P2, 0)
    xdot[I_V] += a[0]
    xdot[I_V + 1] += a[1]
    xdot[I_V + 2] += a[2]
