"""Identification recovers the parameters of synthetic flights made by quadsim itself (with noise).

The flights (tests/ident/conftest.py) are closed-loop position and yaw steps of a known vehicle
with first-order motors, IMU noise, motion-capture noise and rotor-speed noise; the identified
values must match the truth to the tolerances below (systematic errors of the smoothing and of the
closed loop's zero-order hold, a few tenths of a per cent, plus noise).
"""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.ident import identify, write_vehicle
from quadsim.ident.validate import validate
from tests.ident.conftest import TRUTH

TOL = {"thrust_coefficient": 0.005, "inertia_x": 0.02, "inertia_y": 0.02, "torque_coefficient": 0.03,
       "rotor_inertia": 0.05, "rotor_drag_x": 0.02, "rotor_drag_y": 0.02}  # relative
TOL_JZ = 0.05  # relative: J_z comes from the preset's J_z / (J_x + J_y) (truth 0.872, preset 0.881)
TOL_COM = 5e-5  # m, per-flight centre-of-mass offset
FLAP_ABS = 3e-9  # N m/((m/s)(rad/s)): the synthetic vehicle has none (5 % of the Crazyflie's 6e-8)


@pytest.fixture(scope="module")
def identified(synthetic_flights):
    return identify(synthetic_flights, TRUTH["mass"], "crazyflie2")


def test_recovers_the_true_parameters(identified):
    v = identified.values
    truth = {"thrust_coefficient": TRUTH["thrust_coefficient"], "inertia_x": TRUTH["inertia"][0],
             "inertia_y": TRUTH["inertia"][1], "torque_coefficient": TRUTH["torque_coefficient"],
             "rotor_inertia": TRUTH["rotor_inertia"], "rotor_drag_x": TRUTH["rotor_drag"][0],
             "rotor_drag_y": TRUTH["rotor_drag"][1]}
    for name, want in truth.items():
        assert v[name].value == pytest.approx(want, rel=TOL[name]), name
        assert v[name].sigma > 0
    assert v["inertia_z"].value == pytest.approx(TRUTH["inertia"][2], rel=TOL_JZ)
    assert abs(v["flapping_moment"].value) < FLAP_ABS
    assert identified.diagnostics["imu_delay_behind_rotor_speeds_s"] == 0.0
    assert identified.diagnostics["physical_checks"]["all_ok"]


def test_per_flight_centre_of_mass_offsets_and_their_mean(identified):
    per = identified.diagnostics["com_offset_per_flight"]
    want = {"synthetic1": TRUTH["com_offset"], "synthetic2": TRUTH["com_offset"], "synthetic3": [0.0006, -0.0014]}
    for name, c in want.items():
        assert per["x"][name] == pytest.approx(c[0], abs=TOL_COM)
        assert per["y"][name] == pytest.approx(c[1], abs=TOL_COM)
    mean_x = np.mean([want[n][0] for n in want])
    assert identified.values["com_offset_x"].value == pytest.approx(mean_x, abs=TOL_COM)
    assert identified.values["com_offset_x"].sigma > 1e-4  # the flight-to-flight spread (0.35 mm)


def test_thrust_bias_per_flight_is_small(identified):
    for name, b in identified.diagnostics["thrust_bias_per_flight"].items():
        assert abs(b) < 0.002, name


def test_vehicle_file_is_a_preset_in_either_frame(identified, tmp_path):
    paths = write_vehicle(identified, tmp_path)
    preset = str(paths["vehicle"])
    base = {"vehicle": {"preset": preset}, "input": {"hover": True}, "simulation": {"duration": 0.01}}
    s = quadsim.load_scenario(base)
    assert s.vehicle.mass == TRUTH["mass"]
    assert s.motors.rotor_inertia == pytest.approx(identified.values["rotor_inertia"].value, rel=1e-5)
    assert s.aero.rotor_drag[0] == pytest.approx(identified.values["rotor_drag_x"].value, rel=1e-5)
    enu = quadsim.load_scenario({**base, "simulation": {"duration": 0.01, "frame": "ENU"}})
    # FRD -> FLU: y and z of the centre-of-mass offset change sign, x does not
    assert enu.vehicle.com_offset[0] == pytest.approx(s.vehicle.com_offset[0])
    assert enu.vehicle.com_offset[1] == pytest.approx(-s.vehicle.com_offset[1])
    # the scenario's own keys win over the preset file's tables
    own = quadsim.load_scenario({**base, "motors": {"rotor_inertia": 1e-9}})
    assert own.motors.rotor_inertia == 1e-9
    assert quadsim.simulate(s).completed


def test_prediction_on_a_held_out_synthetic_flight(synthetic_flights, identified):
    """Flight 3 has another centre-of-mass offset than the identified mean: with its per-flight trim
    the model predicts within millimetres at 0.2 s and beats constant velocity by far at 0.5 s; without
    it, the 0.6 mm offset error costs decimetres at 0.5 s (the reason for the trim)."""
    vr = validate(synthetic_flights[2:], identified, stride=0.5, trim_seconds=2.0)
    s = vr.summary()
    assert s["model_trimmed"]["0.2s"]["position_median_m"] < 0.005
    assert s["model_trimmed"]["0.5s"]["position_median_m"] < 0.02
    assert s["model_trimmed"]["0.5s"]["position_median_m"] < 0.2 * s["constant_velocity"]["0.5s"]["position_median_m"]
    assert s["model"]["0.5s"]["position_median_m"] > 5 * s["model_trimmed"]["0.5s"]["position_median_m"]
    # the trim finds this flight's own offset
    assert vr.trim["synthetic3"][0] == pytest.approx(0.0006, abs=TOL_COM)
    assert vr.trim["synthetic3"][1] == pytest.approx(-0.0014, abs=TOL_COM)
