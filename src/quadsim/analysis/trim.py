r"""Trim: steady operating points of the nonlinear model (model-spec sections 2, 5.1, 6).

A trim is a state and a body wrench for which the constrained part of :math:`\dot{\mathbf x}` takes
its steady value: body velocity, attitude and body rates constant, the position moving with
the commanded world velocity (and the yaw with the commanded turn rate). The root is found
with :func:`scipy.optimize.least_squares` (Levenberg-Marquardt, scaled unknowns and residuals)
on the compiled right-hand side :func:`quadsim.model.dynamics.rhs_euler`, and reported with its
residual :math:`\lVert\dot{\mathbf x}-\dot{\mathbf x}_{\text{steady}}\rVert`. An infeasible request
(no steady solution, a rotor speed outside :math:`[\omega_{\min},\omega_{\max}]`, a negative
:math:`\omega_i^2`, the Euler singularity) raises :class:`TrimError` naming the offending quantity.

Conditions (NED world, FRD body, spec 1.2):

* **hover** (spec 6): :math:`\mathbf v=0`, :math:`\boldsymbol\omega=0`, any yaw.
* **forward** (level or climbing): world velocity
  :math:`\mathbf v_W=(V\cos\chi,\,V\sin\chi,\,-\dot h)` with heading :math:`\chi` (from north toward
  east) and climb rate :math:`\dot h` (positive up); yaw defaults to the heading (nose along track).
* **climb**: the forward condition with :math:`V=0`.
* **turn**: constant yaw rate :math:`\dot\psi=\Omega` (positive clockwise seen from above) at
  horizontal speed :math:`V`; body rates :math:`\boldsymbol\omega=W^{-1}(\phi,\theta)(0,0,\Omega)` keep roll
  and pitch constant; *coordinated* means zero sideslip (body lateral velocity :math:`v=0`),
  solved for with the yaw offset from the track as an extra unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from scipy.optimize import least_squares

from quadsim.model.dynamics import EULER_COS_PITCH_MIN, rhs_euler
from quadsim.model.frames import wrap_angle
from quadsim.model.params import VehicleParams
from quadsim.model.rotation import quat_from_euler, rotation_matrix_from_euler
from quadsim.model.rotor import allocate
from quadsim.model.state import EULER, I_EULER, I_PITCH, I_V, P_W, V_B, W_B_EULER

#: Names of the 12 Euler-form states (NED/FRD), as the trajectory columns (spec section 2).
STATE_NAMES = ("x", "y", "z", "u", "v", "w", "roll", "pitch", "yaw", "p", "q", "r")
STATE_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s")
#: Names of the body wrench (P002's U1..U4 with U1 = thrust).
WRENCH_NAMES = ("thrust", "tau_x", "tau_y", "tau_z")
WRENCH_UNITS = ("N", "N m", "N m", "N m")

#: A trim whose residual exceeds this is refused as "no steady solution" [SI rates].
RESIDUAL_MAX = 1e-9
#: Squared rotor speeds above -this * omega_h^2 count as zero (round-off of the allocation).
_OMEGA_SQ_ROUNDOFF = 1e-12
#: Scaled trim unknowns smaller than this are set to zero (no effect on the residual above 1e-15).
_ZERO_SNAP = 1e-15


class TrimError(ValueError):
    """An infeasible or unsolvable trim request; ``str()`` is ``"<key>: <reason>"``."""

    def __init__(self, key: str, reason: str) -> None:
        self.key, self.reason = key, reason
        super().__init__(f"{key}: {reason}")


class Maneuver(str, Enum):
    """Kinds of steady flight."""

    HOVER = "hover"
    FORWARD = "forward"
    CLIMB = "climb"
    TURN = "turn"


@dataclass(frozen=True, kw_only=True)
class TrimCondition:
    """A requested steady flight condition (NED/FRD, SI).

    Attributes
    ----------
    maneuver : Maneuver
        Hover, forward, climb or turn.
    speed : float
        Horizontal ground speed V [m/s] (forward, turn).
    climb_rate : float
        Vertical speed, positive up [m/s] (forward, climb).
    turn_rate : float
        Yaw rate, positive clockwise seen from above [rad/s] (turn).
    heading : float
        Direction of the horizontal velocity, from north toward east [rad].
    yaw : float or None
        Yaw angle [rad]; None: the heading when moving horizontally, else 0. For a
        coordinated turn the yaw is solved for (zero sideslip) and this is ignored.
    position : tuple of 3 floats
        Position p_W [m] (does not affect the dynamics).
    """

    maneuver: Maneuver = Maneuver.HOVER
    speed: float = 0.0
    climb_rate: float = 0.0
    turn_rate: float = 0.0
    heading: float = 0.0
    yaw: float | None = None
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def label(self) -> str:
        """Short description, e.g. ``forward 5 m/s``."""
        m = self.maneuver
        if m is Maneuver.HOVER:
            return "hover"
        if m is Maneuver.CLIMB:
            return f"climb {self.climb_rate:g} m/s"
        if m is Maneuver.FORWARD:
            extra = f", climb {self.climb_rate:g} m/s" if self.climb_rate else ""
            return f"forward {self.speed:g} m/s, heading {math.degrees(self.heading):g} deg{extra}"
        return f"turn {self.turn_rate:g} rad/s at {self.speed:g} m/s"


@dataclass(frozen=True, kw_only=True)
class OperatingPoint:
    """A solved trim (NED/FRD, SI).

    Attributes
    ----------
    condition : TrimCondition
        What was asked for.
    x : ndarray, shape (12,)
        Euler-form state :data:`STATE_NAMES` [m, m/s, rad, rad/s].
    x_quat : ndarray, shape (13,)
        The same state in the quaternion form (spec 3).
    wrench : ndarray, shape (4,)
        Body wrench (T [N], tau [N m]).
    omega : ndarray, shape (N,)
        Rotor speeds [rad/s] from the allocation :math:`\\omega^2=M^{-1}(T,\\tau)` (spec 4).
    xdot : ndarray, shape (12,)
        The steady state derivative (world velocity in the position rows, the turn rate in
        the yaw row, zero elsewhere).
    residual : float
        :math:`\\lVert\\dot{\\mathbf x}(\\mathbf x,\\mathbf u)-\\dot{\\mathbf x}_{\\text{steady}}\\rVert_2`
        from the compiled right-hand side [SI rates].
    nfev : int
        Right-hand-side evaluations used by the solver.
    """

    condition: TrimCondition
    x: np.ndarray = field(repr=False)
    x_quat: np.ndarray = field(repr=False)
    wrench: np.ndarray = field(repr=False)
    omega: np.ndarray = field(repr=False)
    xdot: np.ndarray = field(repr=False)
    residual: float
    nfev: int

    def state_dict(self) -> dict[str, float]:
        """State values by name."""
        return dict(zip(STATE_NAMES, (float(v) for v in self.x)))

    def wrench_dict(self) -> dict[str, float]:
        """Wrench values by name."""
        return dict(zip(WRENCH_NAMES, (float(v) for v in self.wrench)))

    def omega_dict(self) -> dict[str, float]:
        """Rotor speeds by name ``omega_1 .. omega_N``."""
        return {f"omega_{i + 1}": float(w) for i, w in enumerate(self.omega)}


def _xdot(x: np.ndarray, wrench: np.ndarray, params: VehicleParams) -> np.ndarray:
    out = np.empty(12)
    rhs_euler(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(wrench, dtype=np.float64),
              params.pvec, out)
    return out


def _thrust_attitude_guess(F_W: np.ndarray, yaw: float) -> tuple[float, float, float]:
    """Roll, pitch and thrust that point -z_B along the force ``F_W`` [N] at ``yaw`` (a start value)."""
    T = float(np.linalg.norm(F_W))
    if T == 0.0:
        return 0.0, 0.0, 0.0
    c, s = math.cos(yaw), math.sin(yaw)
    Fh = np.array([c * F_W[0] + s * F_W[1], -s * F_W[0] + c * F_W[1], F_W[2]])  # R_z(yaw)^T F
    d = -Fh / T  # = R_y R_x e3 = (c_phi s_theta, -s_phi, c_phi c_theta)
    return -math.asin(max(-1.0, min(1.0, d[1]))), math.atan2(d[0], d[2]), T


def _body_rates_for_yaw_rate(roll: float, pitch: float, yaw_rate: float) -> np.ndarray:
    r""":math:`\boldsymbol\omega=W^{-1}(\phi,\theta)\,(0,0,\dot\psi)` from the derived kinematics (spec 2)."""
    from quadsim.analysis.symbolic import numeric_euler_rate_inverse

    return numeric_euler_rate_inverse(roll, pitch) @ np.array([0.0, 0.0, yaw_rate])


def trim(params: VehicleParams, condition: TrimCondition, *, omega_max: float | None = None,
         omega_min: float = 0.0) -> OperatingPoint:
    r"""Solve for a steady operating point.

    Parameters
    ----------
    params : VehicleParams
        The vehicle (NED/FRD, SI), drag and damping included (spec 5.1).
    condition : TrimCondition
        Hover, forward, climb or turn.
    omega_max : float, optional
        Largest rotor speed [rad/s]; a trim that needs more is refused.
    omega_min : float
        Smallest rotor speed [rad/s] (default 0).

    Returns
    -------
    OperatingPoint
        With the residual of the compiled right-hand side.

    Raises
    ------
    TrimError
        Bad condition values, no steady solution, or rotor speeds out of range.
    """
    _check_condition(condition)
    m, g = params.mass, params.gravity
    arm = float(np.max(np.linalg.norm(params.rotors.p_BRi_B, axis=1))) or 1.0
    T0 = m * g
    tau_scale = T0 * arm
    J = np.diag(params.J_B)
    cond = condition
    V, chi = cond.speed, cond.heading
    turn = cond.maneuver is Maneuver.TURN
    rate = cond.turn_rate if turn else 0.0
    climb = 0.0 if turn else cond.climb_rate
    v_W = np.array([V * math.cos(chi), V * math.sin(chi), -climb])
    coordinated = turn and V > 0.0
    if cond.yaw is not None and not coordinated:
        yaw0 = cond.yaw
    else:
        yaw0 = chi if V > 0.0 else 0.0
    target = np.zeros(12)
    target[0:3] = v_W
    target[8] = rate
    # residual weights: accelerations in g, angular accelerations in units of tau_scale / J
    weight = np.ones(12)
    weight[0:6] = 1.0 / g
    weight[6:9] = 1.0
    weight[9:12] = J / tau_scale

    def unpack(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        roll, pitch = z[0], z[1]
        yaw = yaw0 + (z[6] if coordinated else 0.0)
        wrench = np.array([T0 * (1.0 + z[2]), tau_scale * z[3], tau_scale * z[4], tau_scale * z[5]])
        R = rotation_matrix_from_euler(roll, pitch, yaw)
        x = np.zeros(12)
        x[P_W] = cond.position
        x[V_B] = R.T @ v_W
        x[EULER] = roll, pitch, yaw
        if rate:
            x[W_B_EULER] = _body_rates_for_yaw_rate(roll, pitch, rate)
        return x, wrench

    def residual(z: np.ndarray) -> np.ndarray:
        x, wrench = unpack(z)
        if abs(math.cos(x[I_PITCH])) < EULER_COS_PITCH_MIN:
            return np.full(12 + coordinated, 1e6)
        r = (_xdot(x, wrench, params) - target) * weight
        if coordinated:
            r = np.append(r, x[I_V + 1] / max(V, 1.0))
        return r

    # start: the attitude that points the thrust against gravity, drag and the centripetal force
    a_c = np.cross([0.0, 0.0, rate], v_W)
    F_W = m * a_c - m * g * np.array([0.0, 0.0, 1.0]) + params.linear_drag * v_W
    roll0, pitch0, Tg = _thrust_attitude_guess(F_W, yaw0)
    z0 = np.zeros(7 if coordinated else 6)
    z0[0:3] = roll0, pitch0, Tg / T0 - 1.0
    sol = least_squares(residual, z0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=4000)
    z = np.where(np.abs(sol.x) < _ZERO_SNAP, 0.0, sol.x)  # solver noise (1e-30 rad) -> exact zeros
    x, wrench = unpack(z)
    res = float(np.linalg.norm(_xdot(x, wrench, params) - target))
    if not np.isfinite(res) or res > RESIDUAL_MAX or (coordinated and abs(x[I_V + 1]) > 1e-9 * max(V, 1.0)):
        raise TrimError(_condition_key(cond), f"no steady solution found for {cond.label} "
                                              f"(residual {res:.3g} after {sol.nfev} evaluations)")
    if abs(math.cos(x[I_PITCH])) < 1e-3:
        raise TrimError(_condition_key(cond), f"{cond.label} needs pitch near +-90 deg (Euler singularity)")
    if math.cos(x[I_EULER]) * math.cos(x[I_PITCH]) <= 0.0 or wrench[0] <= 0.0:  # thrust must not point down
        T_up = wrench[0] * math.cos(x[I_EULER]) * math.cos(x[I_PITCH])
        raise TrimError(_condition_key(cond), f"{cond.label} needs an upward thrust of {T_up:.4g} N <= 0 "
                                              "(only inverted flight or negative thrust would hold it)")
    if wrench[0] <= 0.0:
        raise TrimError(_condition_key(cond), f"{cond.label} needs thrust {wrench[0]:.4g} N <= 0")
    x[I_EULER], x[I_EULER + 2] = _wrap(x[I_EULER]), _wrap(x[I_EULER + 2])
    x += 0.0  # no negative zeros in reports
    omega = _rotor_speeds(params, wrench, cond, omega_min, omega_max)
    q = np.empty(4)
    quat_from_euler(x[EULER].copy(), q)
    x_quat = np.concatenate([x[P_W], x[V_B], q, x[W_B_EULER]])
    for arr in (x, x_quat, wrench, omega, target):
        arr.setflags(write=False)
    return OperatingPoint(condition=cond, x=x, x_quat=x_quat, wrench=wrench, omega=omega, xdot=target,
                          residual=res, nfev=int(sol.nfev))


def _wrap(a: float) -> float:
    """``a`` [rad] into (-pi, pi] (:func:`quadsim.model.frames.wrap_angle`); an angle inside is kept as it is."""
    return float(wrap_angle(a)) if abs(a) > math.pi else float(a)


def _rotor_speeds(params: VehicleParams, wrench: np.ndarray, cond: TrimCondition, omega_min: float,
                  omega_max: float | None) -> np.ndarray:
    omega_sq = allocate(wrench, params.rotors.mixer)
    scale = float(np.max(np.abs(omega_sq))) or 1.0
    bad = np.flatnonzero(omega_sq < -_OMEGA_SQ_ROUNDOFF * scale)
    if bad.size:
        i = int(bad[0])
        raise TrimError(_condition_key(cond), f"{cond.label} needs omega_{i + 1}^2 = {omega_sq[i]:.4g} (rad/s)^2 < 0: "
                                              "the rotors cannot produce this wrench")
    omega = np.sqrt(np.maximum(omega_sq, 0.0))
    if omega_max is not None:
        i = int(np.argmax(omega))
        if omega[i] > omega_max:
            raise TrimError("omega_max", f"{cond.label} needs omega_{i + 1} = {omega[i]:.5g} rad/s > "
                                         f"omega_max = {omega_max:.5g} rad/s")
    i = int(np.argmin(omega))
    if omega[i] < omega_min:
        raise TrimError("omega_min", f"{cond.label} needs omega_{i + 1} = {omega[i]:.5g} rad/s < "
                                     f"omega_min = {omega_min:.5g} rad/s")
    return omega


def _condition_key(cond: TrimCondition) -> str:
    return {Maneuver.HOVER: "hover", Maneuver.FORWARD: "speed", Maneuver.CLIMB: "climb_rate",
            Maneuver.TURN: "turn_rate"}[cond.maneuver]


def _check_condition(cond: TrimCondition) -> None:
    for name in ("speed", "climb_rate", "turn_rate", "heading"):
        value = getattr(cond, name)
        if not math.isfinite(value):
            raise TrimError(name, f"must be a finite number, got {value}")
    if cond.yaw is not None and not math.isfinite(cond.yaw):
        raise TrimError("yaw", f"must be a finite number, got {cond.yaw}")
    if cond.speed < 0:
        raise TrimError("speed", f"must be >= 0 m/s (use heading for the direction), got {cond.speed:g}")
    if cond.maneuver is Maneuver.HOVER and (cond.speed or cond.climb_rate or cond.turn_rate):
        raise TrimError("hover", "hover has zero speed, climb rate and turn rate")


def hover(params: VehicleParams, yaw: float = 0.0, **kw) -> OperatingPoint:
    """Hover trim at ``yaw`` [rad] (spec section 6). Keywords as :func:`trim`."""
    return trim(params, TrimCondition(maneuver=Maneuver.HOVER, yaw=yaw), **kw)


def forward_flight(params: VehicleParams, speed: float, heading: float = 0.0, climb_rate: float = 0.0,
                   yaw: float | None = None, **kw) -> OperatingPoint:
    """Steady straight flight at ``speed`` [m/s] toward ``heading`` [rad], climbing at ``climb_rate`` [m/s]."""
    return trim(params, TrimCondition(maneuver=Maneuver.FORWARD, speed=speed, heading=heading,
                                      climb_rate=climb_rate, yaw=yaw), **kw)


def climb(params: VehicleParams, rate: float, yaw: float = 0.0, **kw) -> OperatingPoint:
    """Steady vertical climb (``rate`` > 0) or descent (< 0) [m/s]."""
    return trim(params, TrimCondition(maneuver=Maneuver.CLIMB, climb_rate=rate, yaw=yaw), **kw)


def coordinated_turn(params: VehicleParams, turn_rate: float, speed: float = 0.0, heading: float = 0.0,
                     yaw: float | None = None, **kw) -> OperatingPoint:
    """Steady level turn at ``turn_rate`` [rad/s] and ``speed`` [m/s], zero sideslip."""
    return trim(params, TrimCondition(maneuver=Maneuver.TURN, turn_rate=turn_rate, speed=speed,
                                      heading=heading, yaw=yaw), **kw)
