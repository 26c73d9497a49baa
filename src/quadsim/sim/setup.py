"""The assembled inputs of a run: everything the simulation layer needs, built once, frozen.

The simulation layer (:mod:`quadsim.sim`) takes a :class:`Setup` and never sees a scenario
file, a :class:`~quadsim.io.scenario.Scenario` or the command line. :func:`quadsim.assemble.assemble`
is the one place where a validated scenario becomes a :class:`Setup`; everything in it is NED/FRD
and SI (the scenario's frame is kept only to write the results back in it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadsim.control.base import BuiltinController
from quadsim.model.effects import Effects
from quadsim.model.frames import Frame
from quadsim.model.inputs import RotorCommand
from quadsim.model.params import VehicleParams
from quadsim.model.precision import DEFAULT_PRECISION
from quadsim.model.state import AttitudeModel
from quadsim.traj import Reference


#: Random streams of a run (``numpy.random.default_rng([seed, stream])``).
TURBULENCE_STREAM, IMU_STREAM, MOCAP_STREAM = 1, 2, 3


@dataclass(frozen=True, kw_only=True)
class ControlSetup:
    """The closed loop around the plant: controller, reference, allocation and actuator limits.

    The controller allocates with the *nominal* vehicle (what it believes) while the plant of
    :class:`Setup` is what is simulated (``actuators.efficiency`` applied).
    """

    nominal: VehicleParams  # what the controller believes
    controller: BuiltinController
    reference: Reference
    omega_min: np.ndarray = field(repr=False)  # rad/s, (N,)
    omega_max: np.ndarray = field(repr=False)  # rad/s, (N,)
    omega_hover: float  # rad/s, nominal
    P_alloc: np.ndarray = field(repr=False)  # (N, 4) inverse / pseudo-inverse of the nominal mixer
    alloc_scheme: int  # quadsim.sim.closedloop.ALLOC_PRIORITIZED or ALLOC_CLIP
    n_sub: int  # physics steps per control update
    limits: dict[str, Any] = field(default_factory=dict, repr=False)  # [limits] (name -> bound)
    mocap: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)), repr=False)  # feed_controller noise
    mocap_every: int = 1  # physics steps per mocap sample


@dataclass(frozen=True, kw_only=True)
class ImuSetup:
    """The IMU of ``[sensors.imu]`` in body FRD (docs/physics.md, "Sensors")."""

    rate_hz: float
    r_B: np.ndarray = field(repr=False)  # mounting point [m], body FRD
    R_BS: np.ndarray = field(repr=False)  # sensor axes in body FRD (3, 3)
    accel_bias: np.ndarray = field(repr=False)  # initial accelerometer bias [m/s^2], body FRD
    gyro_bias: np.ndarray = field(repr=False)  # initial gyro bias [rad/s], body FRD
    accel_bias_random_walk: float
    gyro_bias_random_walk: float
    accel_noise_density: float
    gyro_noise_density: float


@dataclass(frozen=True, kw_only=True)
class MocapSetup:
    """The motion capture of ``[sensors.mocap]``: per-axis noise, own rate."""

    rate_hz: float
    position_noise: float  # [m], per axis
    attitude_noise: float  # [rad], per axis of the body rotation vector


@dataclass(frozen=True, kw_only=True)
class SensorSetup:
    """Sensors sampled from the trajectory; their noise comes from the run's seeded streams
    (``numpy.random.default_rng([seed, stream])``: 2 IMU, 3 mocap; 1 is the turbulence)."""

    seed: int
    imu: ImuSetup | None = None
    mocap: MocapSetup | None = None


@dataclass(frozen=True, kw_only=True)
class EventSetup:
    """What the event log of a run watches: the ground plane and the scheduled drops and faults."""

    ground_z: float | None = None  # NED z [m] of the ground plane, None without [ground]
    crash_speed: float = float("inf")  # vertical touchdown speed above which it is a crash [m/s]
    drops: tuple[tuple[float, float], ...] = ()  # (time [s], mass dropped [kg])
    faults: tuple[tuple[float, int, float], ...] = ()  # (time [s], rotor (1-based), efficiency)


@dataclass(frozen=True, kw_only=True)
class Setup:
    """Everything one run needs, open or closed loop (NED/FRD, SI).

    Exactly one of :attr:`command` (open loop: a rotor command table) and :attr:`control`
    (closed loop) is set. :attr:`scenario` and :attr:`scenario_hash` are the provenance written
    into the result.
    """

    name: str
    frame: Frame  # the scenario's frame: results are written back in it
    model: AttitudeModel
    plant: VehicleParams  # what is simulated
    effects: Effects = field(repr=False)
    x0: np.ndarray = field(repr=False)  # initial state (rigid body [+ rotor speeds with motor dynamics])
    t_grid: np.ndarray = field(repr=False)  # output (and fixed-step) times [s]
    dt: float  # step [s] (the grid's last step is shorter when dt does not divide the duration)
    duration: float  # simulated time span [s]
    integrator: str
    rtol: float
    atol: float
    precision: str = DEFAULT_PRECISION  # simulation.precision: the float type of the kernels that offer float32
    command: RotorCommand | None = None
    control: ControlSetup | None = None
    sensors: SensorSetup | None = None
    events: EventSetup = field(default_factory=EventSetup)
    scenario: dict[str, Any] = field(default_factory=dict, repr=False)
    scenario_hash: str = ""

    def __post_init__(self) -> None:
        if (self.command is None) == (self.control is None):
            raise ValueError("a Setup has either a rotor command (open loop) or a control setup (closed loop)")

    @property
    def closed_loop(self) -> bool:
        """True if a controller flies the plant."""
        return self.control is not None
