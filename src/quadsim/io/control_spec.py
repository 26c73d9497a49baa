"""Scenario tables of a closed-loop flight: ``[controller]``, ``[reference]``, ``[limits]``, ``[actuators]``.

Same strictness as the other tables (:class:`~quadsim.io.schema.StrictModel`: unknown keys are
errors, no NaN/inf, strict types); validators name keys relative to their table. Positions,
velocities and yaw angles are in the scenario's frame (``simulation.frame``,
NED by default) and converted at build time (:mod:`quadsim.assemble.control`). Angles with a
``_deg`` suffix are in degrees, all other values SI.

They are fields of :class:`~quadsim.io.scenario.Scenario` (a closed-loop scenario has them instead
of ``[input]``) and are validated with it; :func:`check_closed_loop` holds the cross-table checks.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from quadsim.io.errors import KeyedValueError, ScenarioError
from quadsim.io.limits import MAX_ROTORS, MAX_TABLE_ROWS, MAX_WAYPOINTS
from quadsim.io.schema import NonNeg, NonNegVec3, Pos, Rows, StrictModel, Vec3

#: Default rotor speed limits [rad/s] of the presets, from model-spec section 10:
#: Crazyflie PWM map at u = 65535 (0.04076521 * 65535 + 380.8359), F450 throttle map at sigma = 1
#: (1148 - 141.4); OS4 has no published map: twice the hover speed (thrust-to-weight 4), a choice.
PRESET_ROTOR_SPEED_MAX = {"crazyflie2": 0.04076521 * 65535 + 380.8359, "f450": 1148.0 - 141.4,
                          "hexacopter": 1148.0 - 141.4, "octocopter": 1148.0 - 141.4}  # the last two: F450 propulsion
#: Relative tolerance for "the control period is a whole number of physics steps".
PERIOD_TOL = 1e-9
#: Rotor speed limit of any other vehicle (and OS4): this multiple of the hover speed.
HOVER_SPEED_FACTOR = 2.0


class PIDSpec(StrictModel):
    """``[controller.pid]``: any subset of :class:`quadsim.control.tuning.PIDGains`; the rest default."""

    kp_pos: NonNegVec3 | None = None  # 1/s
    kp_vel: NonNegVec3 | None = None  # 1/s
    ki_vel: NonNegVec3 | None = None  # 1/s^2
    kd_vel: NonNegVec3 | None = None  # 1
    i_vel_max: NonNegVec3 | None = None  # m/s^2
    v_max_xy: Pos | None = None  # m/s
    v_max_z: Pos | None = None  # m/s
    ff_vel: Annotated[float, Field(ge=0, le=1)] | None = None
    ff_acc: Annotated[float, Field(ge=0, le=1)] | None = None
    tilt_max_deg: Annotated[float, Field(gt=0, lt=90)] | None = None  # deg
    kp_att: NonNegVec3 | None = None  # 1/s
    rate_max: NonNegVec3 | None = None  # rad/s
    kp_rate: NonNegVec3 | None = None  # 1/s
    ki_rate: NonNegVec3 | None = None  # 1/s^2
    kd_rate: NonNegVec3 | None = None  # 1
    i_rate_max: NonNegVec3 | None = None  # rad/s^2


class GeometricSpec(StrictModel):
    """``[controller.geometric]``: any subset of :class:`quadsim.control.tuning.GeometricGains`."""

    kx: NonNegVec3 | None = None  # 1/s^2
    kv: NonNegVec3 | None = None  # 1/s
    ki: NonNegVec3 | None = None  # 1/s^3
    i_max: NonNegVec3 | None = None  # m/s^2
    kR: NonNegVec3 | None = None  # 1/s^2
    kw: NonNegVec3 | None = None  # 1/s
    attitude_error: Literal["quaternion", "lee2010"] | None = None


class LQRSpec(StrictModel):
    """``[controller.lqr]``: weights and options of the LQR design."""

    q: Annotated[list[Annotated[float, Field(ge=0)]], Field(min_length=12, max_length=15)] | None = None
    r: Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=4, max_length=4)] | None = None
    discrete: bool = False  # DARE at the control period (ZOH) instead of the CARE
    integral: bool = False  # integral action on the position error
    i_max: NonNegVec3 | None = None  # m s, integral clamp


class ControllerSpec(StrictModel):
    """``[controller]``: which built-in controller, its rate and optional gains."""

    type: Literal["pid", "lqr", "geometric"]
    rate_hz: Pos = 500.0  # Hz; the physics step (simulation.dt) must divide the control period
    nominal_mass: Pos | None = None  # kg, what the controller believes (default: vehicle.mass)
    nominal_inertia: NonNegVec3 | None = None  # kg m^2 principal moments believed (default: the vehicle's)
    pid: PIDSpec | None = None
    lqr: LQRSpec | None = None
    geometric: GeometricSpec | None = None

    @model_validator(mode="after")
    def _one_table(self) -> ControllerSpec:
        for other in ("pid", "lqr", "geometric"):
            if other != self.type and getattr(self, other) is not None:
                raise KeyedValueError(other, f"given but controller.type = '{self.type}'")
        if self.lqr is not None and self.lqr.q is not None:
            want = 15 if self.lqr.integral else 12
            if len(self.lqr.q) != want:
                raise KeyedValueError("lqr.q", f"needs {want} weights (integral = {str(self.lqr.integral).lower()}), "
                                               f"got {len(self.lqr.q)}")
        return self


class ReferenceSpec(StrictModel):
    """``[reference]``: what to fly. Keys by type:

    * ``setpoint``: ``position`` [m], ``yaw_deg``;
    * ``steps``: ``times`` [s], ``positions`` [m], ``yaws_deg`` (optional);
    * ``waypoints`` (minimum snap): ``positions`` [m], ``speed`` (peak, m/s) or ``durations`` [s],
      ``yaws_deg`` (optional), ``start_time`` [s];
    * ``circle``: ``center`` [m], ``radius`` [m], ``speed`` (m/s), ``ramp_time`` [s], ``yaw_deg``;
    * ``figure8``: ``center`` [m], ``size`` = [half-extent along world axis 1, along axis 2] [m],
      ``speed`` (peak, m/s), ``ramp_time`` [s], ``yaw_deg``;
    * ``csv``: ``file`` (columns t, x, y, z[, yaw]; s, m, rad in the scenario's frame).
    """

    type: Literal["setpoint", "steps", "waypoints", "circle", "figure8", "csv"]
    position: Vec3 | None = None
    positions: Annotated[list[Vec3], Field(min_length=1, max_length=MAX_TABLE_ROWS)] | None = None
    times: Annotated[list[float], Rows] | None = None
    durations: Annotated[list[Pos], Rows] | None = None
    yaw_deg: float = 0.0
    yaws_deg: Annotated[list[float], Rows] | None = None
    speed: Pos | None = None
    start_time: NonNeg = 0.0
    center: Vec3 | None = None
    radius: Pos | None = None
    size: Annotated[list[Pos], Field(min_length=2, max_length=2)] | None = None
    ramp_time: NonNeg = 2.0
    file: str | None = None

    @model_validator(mode="after")
    def _keys(self) -> ReferenceSpec:
        need = {"setpoint": ("position",), "steps": ("times", "positions"), "waypoints": ("positions",),
                "circle": ("center", "radius", "speed"), "figure8": ("center", "size", "speed"), "csv": ("file",)}
        used = {"setpoint": {"position", "yaw_deg"}, "steps": {"times", "positions", "yaws_deg"},
                "waypoints": {"positions", "speed", "durations", "yaws_deg", "start_time"},
                "circle": {"center", "radius", "speed", "ramp_time", "yaw_deg"},
                "figure8": {"center", "size", "speed", "ramp_time", "yaw_deg"}, "csv": {"file"}}[self.type]
        for key in need[self.type]:
            if getattr(self, key) is None:
                raise KeyedValueError(key, f"missing (required with type = '{self.type}')")
        for key in self.model_fields_set - used - {"type"}:
            raise KeyedValueError(key, f"not used with type = '{self.type}' "
                                       f"(keys: {', '.join(sorted(used))})")
        if self.type == "steps":
            if len(self.times) != len(self.positions):
                raise KeyedValueError("times", f"has {len(self.times)} entries, reference.positions "
                                               f"{len(self.positions)}")
            if any(b <= a for a, b in zip(self.times, self.times[1:])):
                raise KeyedValueError("times", "must increase strictly")
        if self.type == "waypoints":
            if len(self.positions) < 2:
                raise KeyedValueError("positions", "needs at least 2 waypoints")
            if len(self.positions) > MAX_WAYPOINTS:
                raise KeyedValueError("positions", f"has {len(self.positions)} waypoints, more than {MAX_WAYPOINTS} "
                                                   "(the minimum-snap solve is dense; use type = 'csv' for long paths)")
            if (self.speed is None) == (self.durations is None):
                raise KeyedValueError("", "give exactly one of speed and durations with type = 'waypoints'")
            if self.durations is not None and len(self.durations) != len(self.positions) - 1:
                raise KeyedValueError("durations", f"needs {len(self.positions) - 1} entries (one per segment), "
                                                   f"got {len(self.durations)}")
        if self.yaws_deg is not None and self.positions is not None and len(self.yaws_deg) != len(self.positions):
            raise KeyedValueError("yaws_deg", f"has {len(self.yaws_deg)} entries, reference.positions "
                                              f"{len(self.positions)}")
        return self


class LimitsSpec(StrictModel):
    """``[limits]``: pass/fail thresholds on the metrics (:mod:`quadsim.sim.metrics`); unset = not checked."""

    max_position_error: Pos | None = None  # m, max over the run of |p - p_ref|
    max_rms_position_error: Pos | None = None  # m
    max_final_position_error: Pos | None = None  # m, at the last row
    max_tilt_deg: Annotated[float, Field(gt=0, le=180)] | None = None  # deg
    max_saturation_time: NonNeg | None = None  # s
    max_settling_time: Pos | None = None  # s, any stepped axis (2 % band)
    max_overshoot: NonNeg | None = None  # percent of the step
    max_steady_state_error: Pos | None = None  # m
    min_altitude: float | None = None  # m above the NED origin (-z) at any time


class ActuatorSpec(StrictModel):
    """``[actuators]``: rotor speed limits, per-rotor plant efficiency, allocation scheme."""

    rotor_speed_min: NonNeg = 0.0  # rad/s
    rotor_speed_max: Pos | None = None  # rad/s; default: PRESET_ROTOR_SPEED_MAX or 2 x hover speed
    efficiency: Annotated[list[Annotated[float, Field(gt=0, le=2)]], Field(max_length=MAX_ROTORS)] | None = None  # per rotor, scales k_F, k_M of the PLANT only
    allocation: Literal["prioritized", "clip"] = "prioritized"

    @model_validator(mode="after")
    def _range(self) -> ActuatorSpec:
        if self.rotor_speed_max is not None and self.rotor_speed_max <= self.rotor_speed_min:
            raise KeyedValueError("rotor_speed_max", f"({self.rotor_speed_max:g} rad/s) must be > "
                                                      f"rotor_speed_min ({self.rotor_speed_min:g} rad/s)")
        return self


class ClosedLoopSpec(StrictModel):
    """The four closed-loop tables of a scenario."""

    controller: ControllerSpec
    reference: ReferenceSpec
    limits: LimitsSpec = LimitsSpec()
    actuators: ActuatorSpec = ActuatorSpec()

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for ``summary.json``)."""
        return self.model_dump(mode="json", exclude_none=True)


def default_rotor_speed_max(preset: str | None, hover_speed: float) -> float:
    """Default ``actuators.rotor_speed_max`` [rad/s] (:data:`PRESET_ROTOR_SPEED_MAX`, else 2 x hover)."""
    if preset in PRESET_ROTOR_SPEED_MAX:
        return PRESET_ROTOR_SPEED_MAX[preset]
    return HOVER_SPEED_FACTOR * hover_speed


def deg(x: float) -> float:
    """Degrees to radians (the loaders' one conversion)."""
    return math.radians(x)


def check_closed_loop(simulation: Any, n_rotors: int, spec: ClosedLoopSpec) -> None:
    """Cross-table checks of a closed loop: fixed-step physics, a control period that is a whole
    number of physics steps, one efficiency per rotor. Raises :class:`ScenarioError`."""
    fixed = ("rk4", "euler")
    if simulation.integrator not in fixed:
        raise ScenarioError("simulation.integrator", f"closed loop needs a fixed-step integrator "
                                                     f"({', '.join(fixed)}), got '{simulation.integrator}'")
    ratio = 1.0 / (spec.controller.rate_hz * simulation.dt)
    if abs(ratio - round(ratio)) > PERIOD_TOL * ratio or round(ratio) < 1:
        raise ScenarioError("controller.rate_hz", f"the control period 1/{spec.controller.rate_hz:g} s must be a whole "
                                                  f"number of physics steps (simulation.dt = {simulation.dt:g} s)")
    eff = spec.actuators.efficiency
    if eff is not None and len(eff) != n_rotors:
        raise ScenarioError("actuators.efficiency", f"has {len(eff)} entries, the vehicle has {n_rotors} rotors")
