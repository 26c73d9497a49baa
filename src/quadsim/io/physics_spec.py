"""Scenario tables of the optional physics (docs/physics.md): ``[motors]``, ``[aero]``, ``[wind]``,
``[ground]``, ``[mass_change]``, ``[[faults]]``, ``[sensors]``.

Every table is optional and absent means off, so the papers' models stay the default. Same
strictness as the other tables (:class:`~quadsim.io.schema.StrictModel`: unknown keys are errors, no
NaN/inf, strict types). Validators name keys relative to their table.
Vectors are in the scenario's frame (``simulation.frame``): world vectors in its world axes,
body vectors in its body axes; angles with ``_deg`` are degrees, everything else SI.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from quadsim.io.errors import KeyedValueError
from quadsim.io.limits import MAX_ROTORS
from quadsim.io.schema import NonNeg, NonNegVec3, Pos, PosVec3, Rows, StrictModel, Vec3

#: Throttle maps of ``[motors] throttle_map`` (model-spec section 10): throttle sigma in [0, 1].
#: Crazyflie: PWM u = 65535 sigma; speed map omega = 0.04076521 u + 380.8359 rad/s; thrust map
#: f = 2.130295e-11 u^2 + 1.032633e-6 u + 5.484560e-4 N per motor (Foerster 2015).
#: F450: omega = 1148 sigma - 141.4 rad/s (RflySim / Quan 2017). Linear: omega = sigma speed_max.
THROTTLE_MAPS = ("linear", "f450", "crazyflie2-speed", "crazyflie2-thrust")


class MotorSpec(StrictModel):
    """``[motors]``: first-order motor dynamics, limits, throttle map, rotor inertia.

    Motor dynamics are on when a time constant is given (``time_constant`` for both directions,
    or ``time_constant_up`` and ``time_constant_down``); the rotor speeds then become states.
    ``rotor_inertia`` turns on the rotor gyroscopic and acceleration torques (spec 5.4).
    """

    time_constant: Pos | None = None  # s
    time_constant_up: Pos | None = None  # s, spin-up
    time_constant_down: Pos | None = None  # s, spin-down
    speed_min: NonNeg = 0.0  # rad/s
    speed_max: Pos | None = None  # rad/s
    slew_rate_max: Pos | None = None  # rad/s^2
    initial_speeds: Annotated[list[NonNeg], Field(max_length=MAX_ROTORS)] | None = None  # rad/s, motor states at t = 0
    throttle_map: Literal["linear", "f450", "crazyflie2-speed", "crazyflie2-thrust"] | None = None
    rotor_inertia: Pos | None = None  # kg m^2 (rotor + motor bell), J_r of spec 5.4

    @model_validator(mode="after")
    def _check(self) -> MotorSpec:
        if self.time_constant is not None and (self.time_constant_up is not None or self.time_constant_down is not None):
            raise KeyedValueError("time_constant", "give either time_constant or time_constant_up and "
                                                   "time_constant_down, not both")
        if (self.time_constant_up is None) != (self.time_constant_down is None):
            missing = "time_constant_down" if self.time_constant_down is None else "time_constant_up"
            raise KeyedValueError(missing, "missing: give both spin-up and spin-down time constants")
        if not self.dynamics:
            for key in ("slew_rate_max", "initial_speeds"):
                if getattr(self, key) is not None:
                    raise KeyedValueError(key, "only used with motor dynamics (give motors.time_constant)")
        if self.speed_max is not None and self.speed_max <= self.speed_min:
            raise KeyedValueError("speed_max", f"({self.speed_max:g} rad/s) must be > motors.speed_min "
                                               f"({self.speed_min:g} rad/s)")
        if self.throttle_map == "linear" and self.speed_max is None:
            raise KeyedValueError("speed_max", "missing: required with throttle_map = 'linear'")
        return self

    @property
    def dynamics(self) -> bool:
        """True if the rotor speeds are states (a time constant is given)."""
        return self.time_constant is not None or self.time_constant_up is not None


class AeroSpec(StrictModel):
    """``[aero]``: drag beyond P001's linear drag (``vehicle.linear_drag`` / ``angular_damping`` stay)."""

    quadratic_drag: NonNegVec3 | None = None  # N s^2/m^2, body axes: f_k = -c_k |v_a| v_a,k
    rotor_drag: NonNegVec3 | None = None  # kg/rad, body axes: f = -diag(K) (sum_i omega_i) v_a (Foerster 2015)
    # rotor aerodynamics in translational flight, per rotor (quadsim.model.rotor_aero, docs/physics.md 3a):
    induced_drag: NonNeg | None = None  # kg/rad, force at each hub: F_i = -c_D omega_i v_h,i
    flapping_moment: NonNeg | None = None  # N m/((m/s)(rad/s)): tau_i = c_beta omega_i (v_h,i x n_i)
    flapping_lateral: float | None = None  # N m/((m/s)(rad/s)): tau_i = c_lat s_i omega_i v_h,i


class WindStepSpec(StrictModel):
    """``[[wind.steps]]``: the wind changes by ``velocity`` at ``time`` and stays."""

    time: NonNeg  # s
    velocity: Vec3  # m/s, world


class WindGustSpec(StrictModel):
    """``[[wind.gusts]]``: 1-cosine gust, w = A/2 (1 - cos(2 pi (t - start)/duration)) (MIL-F-8785C 3.7.5)."""

    start: NonNeg  # s
    duration: Pos  # s
    amplitude: Vec3  # m/s, world, peak


class TurbulenceSpec(StrictModel):
    """``[wind.turbulence]``: Dryden turbulence (MIL-F-8785C), sampled outside the loop from ``seed``.

    Give ``sigma`` and ``length_scale`` (u, v, w: u along the mean horizontal wind, or north if there
    is none; w vertical), or ``wind_speed_20ft`` and ``altitude`` for the low-altitude model.
    """

    model: Literal["dryden"] = "dryden"
    sigma: NonNegVec3 | None = None  # m/s
    length_scale: PosVec3 | None = None  # m
    wind_speed_20ft: Pos | None = None  # m/s
    altitude: Pos | None = None  # m
    airspeed: Pos | None = None  # m/s, Taylor's frozen-turbulence speed; default: the mean wind speed
    sample_time: Pos = 0.01  # s

    @model_validator(mode="after")
    def _check(self) -> TurbulenceSpec:
        explicit = self.sigma is not None or self.length_scale is not None
        low = self.wind_speed_20ft is not None or self.altitude is not None
        if explicit == low:
            raise KeyedValueError("", "give sigma and length_scale, or wind_speed_20ft and altitude")
        for a, b in (("sigma", "length_scale"), ("length_scale", "sigma"), ("wind_speed_20ft", "altitude"),
                     ("altitude", "wind_speed_20ft")):
            if getattr(self, a) is not None and getattr(self, b) is None:
                raise KeyedValueError(b, f"missing: required with {a}")
        return self


class WindSpec(StrictModel):
    """``[wind]``: constant wind, steps, gusts and turbulence, added; drag acts on the air-relative velocity."""

    velocity: Vec3 = [0.0, 0.0, 0.0]  # m/s, world
    steps: Annotated[list[WindStepSpec], Rows] | None = None
    gusts: Annotated[list[WindGustSpec], Rows] | None = None
    turbulence: TurbulenceSpec | None = None


class GroundSpec(StrictModel):
    """``[ground]``: a ground plane with compliant contact (spring-damper normal force, friction)."""

    level: float = 0.0  # m, world z of the plane in the scenario's axes (NED: down, ENU: up)
    natural_frequency: Pos = 100.0  # rad/s, k = m omega_n^2 (static deflection g / omega_n^2)
    damping_ratio: NonNeg = 1.0  # c = 2 zeta m omega_n
    friction: NonNeg = 0.5  # Coulomb coefficient mu
    friction_speed: Pos = 0.01  # m/s, regularisation: viscous below this sliding speed
    crash_speed: Pos = 2.0  # m/s, a touchdown faster than this is a crash event
    ground_effect: bool = False  # Cheeseman-Bennett thrust increase near the ground
    rotor_radius: Pos | None = None  # m, required with ground_effect

    @model_validator(mode="after")
    def _check(self) -> GroundSpec:
        if self.ground_effect and self.rotor_radius is None:
            raise KeyedValueError("rotor_radius", "missing: required with ground_effect = true")
        return self


class DropSpec(StrictModel):
    """``[[mass_change.drops]]``: release ``mass`` (and ``inertia``) at ``time``."""

    time: NonNeg  # s
    mass: Pos  # kg released
    inertia: NonNegVec3 = [0.0, 0.0, 0.0]  # kg m^2, principal moments released


class MassChangeSpec(StrictModel):
    """``[mass_change]``: mass and inertia as functions of time (P000; spec 5.2)."""

    model: Literal["default", "paper000"] = "default"
    drops: Annotated[list[DropSpec], Rows] | None = None
    flow_rate: NonNeg = 0.0  # kg/s, battery / spray consumption
    flow_start: NonNeg = 0.0  # s
    flow_stop: Pos | None = None  # s, default: the end of the run
    inertia_flow_rate: NonNegVec3 = [0.0, 0.0, 0.0]  # kg m^2/s
    ejection_velocity: Vec3 | None = None  # m/s, body axes, relative velocity of the flow (default model)

    @model_validator(mode="after")
    def _check(self) -> MassChangeSpec:
        if self.flow_stop is not None and self.flow_stop <= self.flow_start:
            raise KeyedValueError("flow_stop", f"({self.flow_stop:g} s) must be > flow_start "
                                               f"({self.flow_start:g} s)")
        if self.model == "paper000" and self.ejection_velocity is not None:
            raise KeyedValueError("ejection_velocity", "not used with model = 'paper000' "
                                                       "(P000 eqs. 7-8 have no ejection term)")
        return self


class FaultSpec(StrictModel):
    """``[[faults]]``: from ``time`` on, rotor ``rotor`` (1-based) gives ``efficiency`` of its thrust
    and torque (0: stopped)."""

    rotor: Annotated[int, Field(ge=1)]
    time: NonNeg  # s
    efficiency: Annotated[float, Field(ge=0, le=1)] = 0.0


class ImuSpec(StrictModel):
    """``[sensors.imu]``: accelerometer (specific force) and gyro (body rates), body FRD/FLU axes."""

    rate_hz: Pos = 500.0
    accel_noise_density: NonNeg = 0.0  # m/s^2/sqrt(Hz)
    gyro_noise_density: NonNeg = 0.0  # rad/s/sqrt(Hz)
    accel_bias_random_walk: NonNeg = 0.0  # m/s^3/sqrt(Hz)
    gyro_bias_random_walk: NonNeg = 0.0  # rad/s^2/sqrt(Hz)
    accel_bias: Vec3 = [0.0, 0.0, 0.0]  # m/s^2, at t = 0
    gyro_bias: Vec3 = [0.0, 0.0, 0.0]  # rad/s, at t = 0
    position: Vec3 = [0.0, 0.0, 0.0]  # m, body axes: mounting offset from the centre of mass
    orientation_deg: Vec3 = [0.0, 0.0, 0.0]  # deg, ZYX angles of the sensor axes in the body axes


class MocapSpec(StrictModel):
    """``[sensors.mocap]``: noisy position and attitude (motion capture)."""

    rate_hz: Pos = 100.0
    position_noise: NonNeg = 0.0  # m, standard deviation per axis
    attitude_noise_deg: NonNeg = 0.0  # deg, standard deviation per axis (small rotation)


class SensorSpec(StrictModel):
    """``[sensors]``: sensor models, sampled from the trajectory; seeded by the scenario ``seed``."""

    imu: ImuSpec | None = None
    mocap: MocapSpec | None = None
    feed_controller: bool = False  # closed loop: the controller sees the mocap measurement (see docs)

    @model_validator(mode="after")
    def _check(self) -> SensorSpec:
        if self.imu is None and self.mocap is None:
            raise KeyedValueError("", "give [sensors.imu] and/or [sensors.mocap]")
        if self.feed_controller and self.mocap is None:
            raise KeyedValueError("feed_controller", "needs [sensors.mocap]")
        return self
