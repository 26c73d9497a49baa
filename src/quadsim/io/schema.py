"""The scenario schema: the strict base model, shared field types and the core tables.

``[vehicle]`` (with ``[[vehicle.rotors]]``), ``[initial]``, ``[input]`` and ``[simulation]`` are
here; the closed-loop tables are in :mod:`quadsim.io.control_spec`, the optional physics in
:mod:`quadsim.io.physics_spec`, and :class:`~quadsim.io.scenario.Scenario` puts them together.
Types alone are checked here; checks across fields are in :mod:`quadsim.io.checks`. Units are
given beside each field and in :data:`UNITS` (shown in error messages).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag

from quadsim.io.errors import ROW_TAG, TABLE_TAG
from quadsim.io.limits import MAX_NAME, MAX_ROTORS, MAX_TABLE_ROWS, MAX_TEXT
from quadsim.model.params import STANDARD_GRAVITY


class StrictModel(BaseModel):
    """Base of every table of a scenario or sweep file: unknown keys are errors, types are strict
    (no "1" for 1), no NaN or inf, and a validated table is immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
NonNegVec3 = Annotated[list[Annotated[float, Field(ge=0)]], Field(min_length=3, max_length=3)]
PosVec3 = Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=3, max_length=3)]
Pos = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
Spin = Literal[-1, 1]


def _nested(value: Any) -> str:
    """Union discriminator: a list that holds a list is a matrix / table, anything else a vector / row."""
    return TABLE_TAG if isinstance(value, list) and any(isinstance(e, list) for e in value) else ROW_TAG


# A principal-moment vector [Jxx, Jyy, Jzz] or a full 3x3 matrix; the branch is chosen by shape so
# that an error is reported against the form the user meant.
Inertia = Annotated[Union[Annotated[Vec3, Tag(ROW_TAG)],
                          Annotated[list[Vec3], Field(min_length=3, max_length=3), Tag(TABLE_TAG)]],
                    Discriminator(_nested)]
# One command row (one value per rotor) or a table of rows (with ``times``).
Command = Annotated[Union[Annotated[list[float], Field(max_length=MAX_ROTORS), Tag(ROW_TAG)],
                          Annotated[list[Annotated[list[float], Field(max_length=MAX_ROTORS)]],
                                    Field(max_length=MAX_TABLE_ROWS), Tag(TABLE_TAG)]],
                    Discriminator(_nested)]
#: A text value of a scenario (``description``), at most :data:`~quadsim.io.limits.MAX_TEXT` characters.
Text = Annotated[str, Field(max_length=MAX_TEXT)]
#: A list of table rows (waypoints, steps, wind steps, drops), at most ``MAX_TABLE_ROWS`` of them.
Rows = Field(max_length=MAX_TABLE_ROWS)

#: Tightest tolerances of the adaptive integrators: SciPy raises a smaller rtol to 100 machine epsilons
#: (with a warning), and an atol far below the round-off of the states (~1e-16 m, rad) makes
#: the solvers shrink their steps without end.
RTOL_MIN = 100 * 2.0**-52
ATOL_MIN = 1e-15

#: Vehicle presets (``quadsim/io/presets/NAME.toml``), for ``vehicle.preset``.
PRESETS = ("crazyflie2", "crazyflie21", "f450", "os4", "hexacopter", "octocopter")
#: Rotors of each ``vehicle.layout``.
LAYOUT_ROTORS = {"+": 4, "x": 4, "hex+": 6, "hexx": 6, "octo+": 8, "octox": 8, "coax-x": 8}


class RotorSpec(StrictModel):
    """One rotor of ``[[vehicle.rotors]]`` (positions in the scenario's body axes)."""

    position: Vec3  # m
    spin: Spin  # +1 counter-clockwise seen from above
    thrust_coefficient: NonNeg | None = None  # N/(rad/s)^2
    torque_coefficient: NonNeg | None = None  # N m/(rad/s)^2
    axis: Vec3 | None = None  # thrust direction in the scenario's body axes (default: up); normalized


class VehicleSpec(StrictModel):
    """``[vehicle]``: rigid body and rotors."""

    preset: Annotated[str, Field(max_length=MAX_NAME)] | None = None
    description: Text | None = None
    mass: Pos  # kg
    inertia: Inertia  # kg m^2
    layout: Literal["+", "x", "hex+", "hexx", "octo+", "octox", "coax-x"] | None = None
    coax_spacing: Pos | None = None  # m, layout = "coax-x": upper to lower rotor
    rotors: Annotated[list[RotorSpec], Field(min_length=1, max_length=MAX_ROTORS)] | None = None
    arm_length: Pos | None = None  # m
    thrust_coefficient: NonNeg | None = None  # N/(rad/s)^2
    torque_coefficient: NonNeg | None = None  # N m/(rad/s)^2
    spin: Annotated[list[Spin], Field(max_length=MAX_ROTORS)] | None = None
    gravity: Pos = STANDARD_GRAVITY  # m/s^2
    linear_drag: NonNegVec3 = [0.0, 0.0, 0.0]  # N s/m, world axes (spec 5.1)
    angular_damping: NonNegVec3 = [0.0, 0.0, 0.0]  # N m s/rad, body axes (spec 5.1)
    com_offset: Vec3 | None = None  # m, body axes: centre of mass relative to the rotor geometry's origin


class InitialSpec(StrictModel):
    """``[initial]``: the starting state, in the scenario's frame."""

    position: Vec3 = [0.0, 0.0, 0.0]  # m, world
    velocity: Vec3 = [0.0, 0.0, 0.0]  # m/s, world
    attitude: Vec3 | None = None  # rad, ZYX (roll, pitch, yaw)
    attitude_deg: Vec3 | None = None  # deg
    angular_velocity: Vec3 = [0.0, 0.0, 0.0]  # rad/s, body


class InputSpec(StrictModel):
    """``[input]``: open-loop rotor commands (exactly one of the three kinds)."""

    rotor_speeds: Command | None = None  # rad/s
    rotor_thrusts: Command | None = None  # N
    hover: bool | None = None  # constant hover command from the allocation (spec section 6)
    throttle: Command | None = None  # 1, normalised throttle in [0, 1] through motors.throttle_map
    times: Annotated[list[float], Field(max_length=MAX_TABLE_ROWS)] | None = None  # s, rows of a table


class SimulationSpec(StrictModel):
    """``[simulation]``: horizon, step, integrator, attitude form, frame, batch precision."""

    duration: Pos  # s
    dt: Pos = 0.001  # s
    integrator: Literal["rk4", "euler", "RK45", "DOP853", "LSODA"] = "rk4"
    attitude_model: Literal["quaternion", "euler"] = "quaternion"
    frame: Literal["NED", "ENU"] = "NED"
    rtol: Annotated[float, Field(ge=RTOL_MIN, lt=1)] = 1e-10  # adaptive integrators only
    atol: Annotated[float, Field(ge=ATOL_MIN)] = 1e-12  # adaptive integrators only
    # Float type of the open-loop batch kernel (quadsim.simulate_batch); absent = "float64", the only
    # precision of every other path (absent rather than a default so that resolved scenarios and
    # their hashes stay those of files written before the key existed).
    precision: Literal["float64", "float32"] | None = None


#: Units of the scenario's keys (indices left out), shown with bounds in error messages.
UNITS = {
    "vehicle.mass": "kg", "vehicle.inertia": "kg m^2", "vehicle.arm_length": "m",
    "vehicle.thrust_coefficient": "N/(rad/s)^2", "vehicle.torque_coefficient": "N m/(rad/s)^2",
    "vehicle.rotors.thrust_coefficient": "N/(rad/s)^2", "vehicle.rotors.torque_coefficient": "N m/(rad/s)^2",
    "vehicle.rotors.position": "m", "vehicle.gravity": "m/s^2", "vehicle.linear_drag": "N s/m",
    "vehicle.angular_damping": "N m s/rad", "initial.position": "m", "initial.velocity": "m/s",
    "initial.attitude": "rad", "initial.attitude_deg": "deg", "initial.angular_velocity": "rad/s",
    "input.rotor_speeds": "rad/s", "input.rotor_thrusts": "N", "input.times": "s",
    "motors.time_constant": "s", "motors.time_constant_up": "s", "motors.time_constant_down": "s",
    "motors.speed_min": "rad/s", "motors.speed_max": "rad/s", "motors.slew_rate_max": "rad/s^2",
    "motors.rotor_inertia": "kg m^2", "aero.quadratic_drag": "N s^2/m^2", "aero.rotor_drag": "kg/rad",
    "aero.induced_drag": "kg/rad",
    "wind.velocity": "m/s", "ground.natural_frequency": "rad/s", "ground.friction_speed": "m/s",
    "ground.crash_speed": "m/s", "ground.rotor_radius": "m", "mass_change.flow_rate": "kg/s",
    "mass_change.drops.mass": "kg", "faults.time": "s", "sensors.imu.rate_hz": "Hz", "sensors.mocap.rate_hz": "Hz",
    "simulation.duration": "s", "simulation.dt": "s",
}

#: The accepted forms of keys that take more than one shape, added to their "expected a list" errors.
HINTS = {
    "vehicle.inertia": "[Jxx, Jyy, Jzz] or a 3x3 matrix",
    "input.rotor_speeds": "one speed per rotor, or a table of rows with input.times",
    "input.rotor_thrusts": "one thrust per rotor, or a table of rows with input.times",
    "input.throttle": "one throttle in [0, 1] per rotor, or a table of rows with input.times",
    "vehicle.rotors": "[[vehicle.rotors]] tables",
}

#: Added to "missing (required)" for a key of these tables.
MISSING_HINTS = {"vehicle": f"set it or choose a vehicle.preset: {', '.join(PRESETS)}"}
