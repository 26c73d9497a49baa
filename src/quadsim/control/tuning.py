r"""Gains of the built-in controllers: typed gain sets, default tuning, packing for compiled code.

Default gains are derived from the vehicle (mass, inertia, rotor geometry and speed limits), so
every preset flies without hand tuning:

1. **Actuator authority** (:func:`authority`): by linear programming on the mixer, the largest
   roll, pitch and yaw torques reachable while holding the hover thrust with every rotor inside
   :math:`[\omega_{\min},\omega_{\max}]`, hence the angular-acceleration authority
   :math:`\alpha_k=\tau_{k,\max}/J_k` [rad/s^2], and the thrust range.
2. **Bandwidths:** attitude :math:`\omega_a=\sqrt{\min(\alpha_x,\alpha_y)/\vartheta_d}` with the
   design tilt step :math:`\vartheta_d` = :data:`DESIGN_TILT_STEP` (a step of that size
   just reaches the authority), capped at the control rate (:data:`SAMPLE_RATE_FACTOR`); yaw
   :math:`\omega_\psi=\min(\omega_a,\sqrt{\alpha_z/\vartheta_d})`; translation
   :math:`\omega_p=\omega_a/`:data:`BANDWIDTH_SEPARATION`.
3. **Pole placement** on the hover model (spec section 7: decoupled double integrators once
   the gains are normalized by :math:`m` and :math:`J`): PD loops get a double pole at
   :math:`-\omega`; a loop with integral action gets :math:`(s+\omega)^2(s+\beta\omega)` with
   :math:`\beta` = :data:`INTEGRAL_POLE_RATIO`.
4. **LQR:** Bryson's rule (:func:`default_lqr_weights`) with the input scales set from the
   same authority, solved by :func:`lqr_gain` (CARE or DARE, scipy.linalg).
"""

from __future__ import annotations

import functools

import math
from dataclasses import dataclass, field, fields

import numpy as np

from quadsim.control import geometric as _ge
from quadsim.control import lqr as _lq
from quadsim.control import pid as _pi
from quadsim.control.layout import G_DT, G_GRAV, G_J, G_MASS, G_TMAX, G_TMIN, CtrlKind
from quadsim.model.params import VehicleParams
from quadsim.model.state import EULER, I_EULER, I_PITCH, I_V, P_W, V_B, W_B_EULER

#: Tilt step [rad] that uses the full roll/pitch authority at the default attitude bandwidth.
DESIGN_TILT_STEP = 1.0
#: Attitude bandwidth is at most the control rate [rad/s] divided by this.
SAMPLE_RATE_FACTOR = 25.0
#: Attitude bandwidth / translational bandwidth.
BANDWIDTH_SEPARATION = 5.0
#: Slow integral pole as a fraction of the loop bandwidth, (s + w)^2 (s + beta w).
INTEGRAL_POLE_RATIO = 0.2
#: Default thrust-vector tilt limit (PX4 MPC_TILTMAX_AIR = 45 deg) [rad].
TILT_MAX = math.radians(45.0)
#: Bryson scale of the LQR position integral [m s] (larger: slower integral, less overshoot).
LQR_INTEGRAL_MAX = 0.3
#: Smallest collective thrust a controller asks for, as a fraction of the hover thrust.
THRUST_MIN_FRACTION = 0.05


@dataclass(frozen=True)
class Authority:
    """What the rotors can do about hover (see :func:`authority`)."""

    thrust_min: float  # N, every rotor at omega_min
    thrust_max: float  # N, every rotor at omega_max
    torque_max: np.ndarray  # N m, per body axis, holding T = m g
    alpha_max: np.ndarray  # rad/s^2, torque_max / J_kk


def authority(params: VehicleParams, omega_min: np.ndarray, omega_max: np.ndarray) -> Authority:
    """Thrust range and the torque reachable per axis at hover thrust (linear programs on the mixer).

    For each body axis k: maximize :math:`|\\tau_k|` over :math:`\\omega_i^2\\in[\\omega_{\\min}^2,
    \\omega_{\\max}^2]` with :math:`T=mg` and the other torques zero (the smaller of the two
    directions). The result depends only on the mixer, the limits, the hover thrust and the
    inertia, and is memoised on them (six LPs cost more than a 10 s closed-loop flight).
    """
    M = np.ascontiguousarray(params.rotors.mixer, dtype=float)
    lo = np.ascontiguousarray(omega_min, dtype=float)
    hi = np.ascontiguousarray(omega_max, dtype=float)
    J = np.ascontiguousarray(np.diag(params.J_B), dtype=float)
    return _authority(M.tobytes(), M.shape, lo.tobytes(), hi.tobytes(), float(params.hover_thrust), J.tobytes())


@functools.lru_cache(maxsize=256)
def _authority(M_bytes: bytes, shape: tuple, lo_bytes: bytes, hi_bytes: bytes, hover_thrust: float,
               J_bytes: bytes) -> Authority:
    from scipy.optimize import linprog

    M = np.frombuffer(M_bytes).reshape(shape)
    omega_min, omega_max = np.frombuffer(lo_bytes), np.frombuffer(hi_bytes)
    n = M.shape[1]
    lo, hi = np.asarray(omega_min, float) ** 2, np.asarray(omega_max, float) ** 2
    k_F = M[0]
    Ms = M * hi[None, :]  # unknowns y = omega^2 / omega_max^2 in [lo/hi, 1] (conditioning)
    tau = np.zeros(3)
    for k in range(3):
        scale = float(np.abs(Ms[1 + k]).sum())  # torque unit: all rotors at full speed on one arm
        best = []
        for sign in (1.0, -1.0):
            A_eq = np.hstack([Ms, np.zeros((4, 1))])
            A_eq[1 + k, -1] = -sign * scale
            b_eq = np.array([hover_thrust, 0.0, 0.0, 0.0])
            rows = np.abs(A_eq).max(axis=1, keepdims=True)
            c = np.zeros(n + 1)
            c[-1] = -1.0
            res = linprog(c, A_eq=A_eq / rows, b_eq=b_eq / rows[:, 0], bounds=list(zip(lo / hi, np.ones(n))) + [(0, None)],
                          method="highs")
            best.append(res.x[-1] * scale if res.success else 0.0)
        tau[k] = min(best)
    J = np.frombuffer(J_bytes)
    tau.setflags(write=False)
    return Authority(thrust_min=float(k_F @ lo), thrust_max=float(k_F @ hi), torque_max=tau, alpha_max=tau / J)


def _pid_triple(w: float, beta: float) -> tuple[float, float, float]:
    """(K_outer, K_inner, K_int) of a P -> PI cascade with poles (s + w)^2 (s + beta w)."""
    c2, c1, c0 = (2.0 + beta) * w, (1.0 + 2.0 * beta) * w * w, beta * w ** 3
    k_in = c2
    disc = max(c1 * c1 - 4.0 * k_in * c0, 0.0)
    k_out = (c1 + math.sqrt(disc)) / (2.0 * k_in)
    return k_out, k_in, c0 / k_out


@dataclass(frozen=True)
class Bandwidths:
    """Design bandwidths [rad/s]."""

    attitude: float
    yaw: float
    position: float


def bandwidths(auth: Authority, rate_hz: float) -> Bandwidths:
    """Design bandwidths from the authority and the control rate [Hz] (module docstring, item 2)."""
    w_cap = 2.0 * math.pi * rate_hz / SAMPLE_RATE_FACTOR
    w_a = min(math.sqrt(min(auth.alpha_max[0], auth.alpha_max[1]) / DESIGN_TILT_STEP), w_cap)
    w_y = min(w_a, math.sqrt(auth.alpha_max[2] / DESIGN_TILT_STEP))
    return Bandwidths(attitude=w_a, yaw=w_y, position=w_a / BANDWIDTH_SEPARATION)


# ---------------------------------------------------------------------------------------------
# Gain sets


@dataclass(frozen=True, kw_only=True)
class PIDGains:
    """Cascaded-PID gains (:mod:`quadsim.control.pid`), normalized by the nominal m and J."""

    kp_pos: tuple[float, float, float]  # 1/s
    kp_vel: tuple[float, float, float]  # 1/s
    ki_vel: tuple[float, float, float]  # 1/s^2
    kd_vel: tuple[float, float, float] = (0.0, 0.0, 0.0)  # 1
    i_vel_max: tuple[float, float, float]  # m/s^2
    v_max_xy: float = 12.0  # m/s (PX4 MPC_XY_VEL_MAX)
    v_max_z: float = 3.0  # m/s (PX4 MPC_Z_VEL_MAX_UP)
    ff_vel: float = 1.0  # 1
    ff_acc: float = 1.0  # 1
    tilt_max: float = TILT_MAX  # rad
    kp_att: tuple[float, float, float]  # 1/s (roll, pitch, yaw)
    rate_max: tuple[float, float, float]  # rad/s
    kp_rate: tuple[float, float, float]  # 1/s
    ki_rate: tuple[float, float, float]  # 1/s^2
    kd_rate: tuple[float, float, float] = (0.0, 0.0, 0.0)  # 1
    i_rate_max: tuple[float, float, float]  # rad/s^2


@dataclass(frozen=True, kw_only=True)
class GeometricGains:
    """Geometric-controller gains (:mod:`quadsim.control.geometric`), normalized by m and J."""

    kx: tuple[float, float, float]  # 1/s^2
    kv: tuple[float, float, float]  # 1/s
    ki: tuple[float, float, float] = (0.0, 0.0, 0.0)  # 1/s^3
    i_max: tuple[float, float, float] = (2.0, 2.0, 2.0)  # m/s^2
    kR: tuple[float, float, float]  # 1/s^2
    kw: tuple[float, float, float]  # 1/s
    attitude_error: str = "quaternion"  # or "lee2010"


@dataclass(frozen=True, kw_only=True)
class LQRGains:
    """LQR gain and its design data (:mod:`quadsim.control.lqr`)."""

    K: np.ndarray = field(repr=False)  # (4, 15): columns 12..14 zero without integral action
    Q: np.ndarray = field(repr=False)  # diagonal weights used (12 or 15)
    R: np.ndarray = field(repr=False)  # diagonal input weights (4)
    discrete: bool
    integral: bool
    i_max: tuple[float, float, float] = (1.0, 1.0, 1.0)  # m s
    tilt_max: float = TILT_MAX  # rad, limit of the feed-forward angles


def default_pid(auth: Authority, params: VehicleParams, rate_hz: float) -> PIDGains:
    """Pole-placement PID gains (module docstring)."""
    bw = bandwidths(auth, rate_hz)
    b = INTEGRAL_POLE_RATIO
    kp, kv, kiv = _pid_triple(bw.position, b)
    ka, kr, kir = _pid_triple(bw.attitude, b)
    kay, kry, kiry = _pid_triple(bw.yaw, b)
    g = params.gravity
    return PIDGains(
        kp_pos=(kp, kp, kp), kp_vel=(kv, kv, kv), ki_vel=(kiv, kiv, kiv), i_vel_max=(0.3 * g,) * 3,
        kp_att=(ka, ka, kay), rate_max=(0.5 * bw.attitude, 0.5 * bw.attitude, 0.5 * bw.yaw),
        kp_rate=(kr, kr, kry), ki_rate=(kir, kir, kiry), i_rate_max=tuple(0.3 * auth.alpha_max),
    )


def default_geometric(auth: Authority, params: VehicleParams, rate_hz: float) -> GeometricGains:
    """Pole-placement geometric gains: a double pole at -w_p per position axis and at -w_a (-w_psi) per
    attitude axis; no integral (Lee et al. 2010 as published; set ``ki`` for offset-free hover
    under model errors)."""
    bw = bandwidths(auth, rate_hz)
    w, wa, wy = bw.position, bw.attitude, bw.yaw
    return GeometricGains(kx=(w * w,) * 3, kv=(2.0 * w,) * 3, ki=(0.0,) * 3, i_max=(0.3 * params.gravity,) * 3,
                          kR=(wa * wa, wa * wa, wy * wy), kw=(2.0 * wa, 2.0 * wa, 2.0 * wy))


# ---------------------------------------------------------------------------------------------
# LQR


def hover_linearization(mass: float, J_B: np.ndarray, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact hover Jacobians (A 12x12, B 12x4) of model-spec section 7 at psi_0 = 0.

    State (x, y, z, u, v, w, phi, theta, psi, p, q, r), input (delta T, tau_x, tau_y, tau_z).
    (To be swapped for ``quadsim.analysis.linearize`` once available; the two must agree.)
    """
    A = np.zeros((12, 12))
    A[P_W, V_B] = np.eye(3)  # p dot = R_z(0) v_B
    A[I_V, I_PITCH] = -gravity  # u dot = -g theta
    A[I_V + 1, I_EULER] = gravity  # v dot = g phi
    A[EULER, W_B_EULER] = np.eye(3)  # Phi dot = omega
    B = np.zeros((12, 4))
    B[I_V + 2, 0] = -1.0 / mass  # w dot = -delta T / m
    B[W_B_EULER, 1:4] = np.linalg.inv(J_B)  # columns 1:4: the torque of the input (delta T, tau_B)
    return A, B


def default_lqr_weights(auth: Authority, params: VehicleParams, integral: bool) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's rule: Q = diag(1/x_max^2), R = diag(1/u_max^2).

    x_max: position 0.1 m, velocity 0.5 m/s, roll/pitch 0.3 rad, yaw 0.5 rad, rates 2 rad/s
    (yaw rate 1 rad/s), integral :data:`LQR_INTEGRAL_MAX`; u_max: thrust 0.5 m g, torques half the authority.
    """
    x_max = [0.1] * 3 + [0.5] * 3 + [0.3, 0.3, 0.5] + [2.0, 2.0, 1.0] + ([LQR_INTEGRAL_MAX] * 3 if integral else [])
    u_max = [0.5 * params.hover_thrust] + list(0.5 * auth.torque_max)
    return 1.0 / np.square(x_max), 1.0 / np.square(u_max)


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, dt: float | None = None) -> np.ndarray:
    """LQR gain K (u = -K x): CARE if ``dt`` is None, else DARE of the zero-order-hold discretization.

    Q, R may be diagonals (1-D) or full matrices.
    """
    from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q)
    R = np.diag(R) if np.ndim(R) == 1 else np.asarray(R)
    if dt is None:
        P = solve_continuous_are(A, B, Q, R)
        return np.linalg.solve(R, B.T @ P)
    n, m = B.shape
    E = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    Ad, Bd = E[:n, :n], E[:n, n:]
    P = solve_discrete_are(Ad, Bd, Q, R)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)


def design_lqr(params: VehicleParams, auth: Authority, rate_hz: float, integral: bool = False,
               discrete: bool = False, Q=None, R=None, i_max=(1.0, 1.0, 1.0)) -> LQRGains:
    """LQR on the hover model of the *nominal* ``params`` (weights default to :func:`default_lqr_weights`)."""
    A, B = hover_linearization(params.mass, params.J_B, params.gravity)
    if integral:
        A = np.block([[A, np.zeros((12, 3))], [np.eye(3, 12), np.zeros((3, 3))]])
        B = np.vstack([B, np.zeros((3, 4))])
    Qd, Rd = default_lqr_weights(auth, params, integral)
    Q = Qd if Q is None else np.asarray(Q, dtype=float)
    R = Rd if R is None else np.asarray(R, dtype=float)
    K = lqr_gain(A, B, Q, R, 1.0 / rate_hz if discrete else None)
    K15 = np.zeros((4, _lq.NE_LQR))
    K15[:, : K.shape[1]] = K
    return LQRGains(K=K15, Q=np.asarray(Q), R=np.asarray(R), discrete=discrete, integral=integral,
                    i_max=tuple(float(v) for v in i_max))


# ---------------------------------------------------------------------------------------------
# Packing


def _header(size: int, params: VehicleParams, rate_hz: float, auth: Authority) -> np.ndarray:
    g = np.zeros(size)
    g[G_MASS] = params.mass
    g[G_GRAV] = params.gravity
    g[G_J] = np.asarray(params.J_B).ravel()
    g[G_DT] = 1.0 / rate_hz
    g[G_TMIN] = max(auth.thrust_min, THRUST_MIN_FRACTION * params.hover_thrust)
    g[G_TMAX] = auth.thrust_max
    return g


def pack_pid(gains: PIDGains, params: VehicleParams, rate_hz: float, auth: Authority) -> np.ndarray:
    """Gain vector of the PID (layout ``PI_*`` of :mod:`quadsim.control.pid`)."""
    g = _header(_pi.PI_SIZE, params, rate_hz, auth)
    g[_pi.PI_KP], g[_pi.PI_KV], g[_pi.PI_KIV], g[_pi.PI_KDV] = gains.kp_pos, gains.kp_vel, gains.ki_vel, gains.kd_vel
    g[_pi.PI_IVMAX] = gains.i_vel_max
    g[_pi.PI_VMAX_XY], g[_pi.PI_VMAX_Z] = gains.v_max_xy, gains.v_max_z
    g[_pi.PI_FF_VEL], g[_pi.PI_FF_ACC], g[_pi.PI_TILT] = gains.ff_vel, gains.ff_acc, gains.tilt_max
    g[_pi.PI_KATT], g[_pi.PI_RATEMAX] = gains.kp_att, gains.rate_max
    g[_pi.PI_KR], g[_pi.PI_KIR], g[_pi.PI_KDR] = gains.kp_rate, gains.ki_rate, gains.kd_rate
    g[_pi.PI_IRMAX] = gains.i_rate_max
    return g


def pack_geometric(gains: GeometricGains, params: VehicleParams, rate_hz: float, auth: Authority) -> np.ndarray:
    """Gain vector of the geometric controller (layout ``GE_*``)."""
    g = _header(_ge.GE_SIZE, params, rate_hz, auth)
    g[_ge.GE_KX], g[_ge.GE_KV], g[_ge.GE_KI], g[_ge.GE_IMAX] = gains.kx, gains.kv, gains.ki, gains.i_max
    g[_ge.GE_KR], g[_ge.GE_KW] = gains.kR, gains.kw
    if gains.attitude_error not in ("quaternion", "lee2010"):
        raise ValueError("attitude_error must be 'quaternion' or 'lee2010'")
    g[_ge.GE_ERR] = 1.0 if gains.attitude_error == "quaternion" else 0.0
    return g


def pack_lqr(gains: LQRGains, params: VehicleParams, rate_hz: float, auth: Authority) -> np.ndarray:
    """Gain vector of the LQR (layout ``LQ_*``)."""
    g = _header(_lq.LQ_SIZE, params, rate_hz, auth)
    g[_lq.LQ_K] = np.asarray(gains.K, dtype=float).ravel()
    g[_lq.LQ_IMAX] = gains.i_max if gains.integral else (0.0, 0.0, 0.0)
    g[_lq.LQ_TILT] = gains.tilt_max
    return g


def pack(kind: CtrlKind, gains, params: VehicleParams, rate_hz: float, auth: Authority) -> np.ndarray:
    """Gain vector of any built-in kind."""
    return {CtrlKind.PID: pack_pid, CtrlKind.LQR: pack_lqr, CtrlKind.GEOMETRIC: pack_geometric}[kind](
        gains, params, rate_hz, auth)


def default_gains(kind: CtrlKind, params: VehicleParams, auth: Authority, rate_hz: float):
    """Default gain set of ``kind`` for the nominal vehicle ``params``."""
    if kind is CtrlKind.PID:
        return default_pid(auth, params, rate_hz)
    if kind is CtrlKind.GEOMETRIC:
        return default_geometric(auth, params, rate_hz)
    return design_lqr(params, auth, rate_hz)


def gains_as_dict(gains) -> dict:
    """Plain-data view of a gain set (for summaries)."""
    out = {}
    for f in fields(gains):
        v = getattr(gains, f.name)
        out[f.name] = np.asarray(v).tolist() if isinstance(v, (np.ndarray, tuple)) else v
    return out
