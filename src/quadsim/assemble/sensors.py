"""The sensors and the event log of a scenario: ``[sensors]``, ``[ground]``, drops and faults, NED/FRD."""

from __future__ import annotations

import math

import numpy as np

from quadsim.model.frames import Frame, body_vectors
from quadsim.model.rotation import rotation_matrix_from_euler
from quadsim.sim.setup import MOCAP_STREAM, TURBULENCE_STREAM, EventSetup, ImuSetup, MocapSetup, SensorSetup  # noqa: F401



def ground_z_ned(scenario) -> float:
    """NED z [m] of the ground plane of ``[ground]`` (its ``level`` is in the scenario's world axes)."""
    g = scenario.ground
    return float(g.level) if Frame(scenario.simulation.frame) is Frame.NED else -float(g.level)


def imu_setup(imu, frame: Frame) -> ImuSetup:
    """``[sensors.imu]`` in body FRD: mounting point, sensor axes, biases and noise densities."""
    R_BS = rotation_matrix_from_euler(*np.radians(imu.orientation_deg))  # sensor axes in body (scenario axes)
    if frame is Frame.ENU:  # the orientation is given in FLU: R_BS(FRD) = T_B R T_B
        Tb = np.diag([1.0, -1.0, -1.0])
        R_BS = Tb @ R_BS @ Tb
    return ImuSetup(rate_hz=imu.rate_hz, r_B=body_vectors(np.array(imu.position, dtype=float), frame), R_BS=R_BS,
                    accel_bias=body_vectors(np.array(imu.accel_bias, dtype=float), frame),
                    gyro_bias=body_vectors(np.array(imu.gyro_bias, dtype=float), frame),
                    accel_bias_random_walk=imu.accel_bias_random_walk,
                    gyro_bias_random_walk=imu.gyro_bias_random_walk,
                    accel_noise_density=imu.accel_noise_density, gyro_noise_density=imu.gyro_noise_density)


def mocap_setup(mocap) -> MocapSetup:
    """``[sensors.mocap]``: rate, position noise [m] and attitude noise [rad] per axis."""
    return MocapSetup(rate_hz=mocap.rate_hz, position_noise=mocap.position_noise,
                      attitude_noise=math.radians(mocap.attitude_noise_deg))


def sensor_setup(scenario) -> SensorSetup | None:
    """The sensors of ``[sensors]`` (None without that table)."""
    sn = scenario.sensors
    if sn is None:
        return None
    frame = Frame(scenario.simulation.frame)
    return SensorSetup(seed=0 if scenario.seed is None else int(scenario.seed),
                       imu=None if sn.imu is None else imu_setup(sn.imu, frame),
                       mocap=None if sn.mocap is None else mocap_setup(sn.mocap))


def event_setup(scenario) -> EventSetup:
    """What the event log watches: the ground plane, the payload drops and the rotor faults."""
    g, mc = scenario.ground, scenario.mass_change
    return EventSetup(
        ground_z=None if g is None else ground_z_ned(scenario),
        crash_speed=float("inf") if g is None else float(g.crash_speed),
        drops=tuple((float(d.time), float(d.mass)) for d in (mc.drops or [])) if mc is not None else (),
        faults=tuple((float(f.time), int(f.rotor), float(f.efficiency)) for f in scenario.faults or []))


def random_stream(scenario, stream: int) -> np.random.Generator:
    """The scenario's random stream ``stream`` (1 turbulence, 2 IMU, 3 mocap): ``default_rng([seed, stream])``."""
    seed = 0 if scenario.seed is None else int(scenario.seed)
    return np.random.default_rng([seed, stream])
