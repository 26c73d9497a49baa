"""Synthetic flight logs made by quadsim itself (closed-loop steps with sensors), and the shared data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import quadsim
from quadsim.flightlog import FlightData

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "crazyflie21-brushed"
if not SHARED.is_dir():
    SHARED = Path("/work/shared/data/crazyflie21-brushed")

#: The "true" vehicle of the synthetic logs: the crazyflie2 preset with decks (a Crazyflie 2.1-like
#: set of values, none of them the preset's own), in NED/FRD.
TRUTH = {"mass": 0.0347, "inertia": [1.9e-5, 2.0e-5, 3.4e-5], "thrust_coefficient": 2.0e-8,
         "torque_coefficient": 1.2e-10, "com_offset": [0.0012, -0.0008, 0.0], "rotor_inertia": 4.7e-8,
         "rotor_drag": [1.8e-6, 2.0e-6, 0.0]}
RPM_NOISE = 5.0  # rad/s, white, on each rotor speed sample
MOTOR_TAU = 0.03  # s: first-order motors, so that the rotor speeds (and their acceleration torque) are smooth


def synthetic_flight(seed: int, duration: float = 16.0, com_offset=None, name: str | None = None) -> FlightData:
    """A closed-loop flight of the TRUTH vehicle through random position and yaw steps, logged at
    500 Hz: motion capture (0.5 mm, 0.1 deg), IMU with noise, rotor speeds with white noise."""
    rng = np.random.default_rng(seed)
    n = int(duration)
    pos = [[0.0, 0.0, -1.0]] + [[float(rng.uniform(-0.4, 0.4)), float(rng.uniform(-0.4, 0.4)),
                                  float(rng.uniform(-1.2, -0.8))] for _ in range(n - 1)]
    yaws = [0.0] + [float(rng.uniform(-90, 90)) for _ in range(n - 1)]
    v = {"preset": "crazyflie2", **{k: TRUTH[k] for k in ("mass", "inertia", "thrust_coefficient",
                                                          "torque_coefficient", "com_offset")}}
    if com_offset is not None:
        v["com_offset"] = list(com_offset)
    s = {"vehicle": v, "seed": seed, "initial": {"position": [0.0, 0.0, -1.0]},
         "controller": {"type": "geometric"},
         "reference": {"type": "steps", "times": [float(k) for k in range(n)], "positions": pos, "yaws_deg": yaws},
         "motors": {"rotor_inertia": TRUTH["rotor_inertia"], "time_constant": MOTOR_TAU},
         "aero": {"rotor_drag": TRUTH["rotor_drag"]},
         "sensors": {"imu": {"rate_hz": 500.0, "accel_noise_density": 2e-3, "gyro_noise_density": 2e-4},
                     "mocap": {"rate_hz": 500.0, "position_noise": 5e-4, "attitude_noise_deg": 0.1}},
         "simulation": {"duration": duration, "dt": 0.001}}
    res = quadsim.simulate(s)
    assert res.completed
    imu, mocap = res.sensors["imu"], res.sensors["mocap"]
    t = imu["t"]
    idx = np.searchsorted(res.t, t - 1e-9)
    om = np.column_stack([res[f"omega_{i}"][idx] for i in range(1, 5)]) + RPM_NOISE * rng.standard_normal((len(t), 4))
    tm = mocap["t"]
    pick = np.searchsorted(tm, t - 1e-9).clip(0, len(tm) - 1)
    return FlightData(name=name or f"synthetic{seed}", source="csv", t=t,
                      p_W=np.column_stack([mocap[c] for c in ("x", "y", "z")])[pick],
                      q_WB=np.column_stack([mocap[c] for c in ("qw", "qx", "qy", "qz")])[pick],
                      w_B=np.column_stack([imu[c] for c in ("gyro_x", "gyro_y", "gyro_z")]),
                      f_B=np.column_stack([imu[c] for c in ("acc_x", "acc_y", "acc_z")]), omega=om,
                      meta={"synthetic": True})


@pytest.fixture(scope="session")
def synthetic_flights():
    """Three synthetic flights of the TRUTH vehicle (the third with another centre-of-mass offset)."""
    return [synthetic_flight(1), synthetic_flight(2), synthetic_flight(3, com_offset=[0.0006, -0.0014, 0.0])]


@pytest.fixture(scope="session")
def shared_flights():
    """The five real Crazyflie 2.1 flights of ../shared/data (skipped with a message where absent)."""
    import warnings

    if not SHARED.is_dir():
        pytest.skip(f"real flight data not found at {SHARED} (../shared/data/crazyflie21-brushed)")
    from quadsim.flightlog import read_crazyflie_sd

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {p.name: read_crazyflie_sd(p) for p in sorted(SHARED.glob("jana*"))}
