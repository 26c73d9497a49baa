"""Robustness: attitude convergence over a grid (incl. upside down) and +-30 % model errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from control_helpers import OMEGA_MAX, fly, vehicle
from quadsim.control import make_controller
from quadsim.model.rotation import quat_from_euler
from quadsim.run import simulate as simulate_closed_loop
from quadsim.traj import setpoint

#: Converged: attitude within this angle of the goal [deg] after the run.
CONVERGED_DEG = 1.0
#: Start attitudes (roll, pitch, yaw) [deg]: a grid including upside down and near-singular pitch.
STARTS = [(0, 0, 0), (60, 0, 0), (0, -75, 0), (120, 30, 45), (180, 0, 0), (0, 179, 0), (-150, -40, 170),
          (90, 89, -90)]
#: Goal yaw angles [deg] (the goal attitude is upright with this heading).
GOALS = [0, 45, 90, 135, 180, -135, -90, -45]
#: LQR is a near-hover design: its grid stays within 60 deg of the goal (model-spec section 9).
LQR_STARTS = [(0, 0, 0), (30, 0, 0), (0, -30, 20), (45, 30, 0), (-60, 0, 0), (0, 60, -30), (20, -20, 60), (40, 40, 0)]
LQR_GOALS = [0, 30, -30, 60]


def _angle_to_goal(q, yaw_goal):
    qg = np.empty(4)
    quat_from_euler(np.array([0.0, 0.0, yaw_goal]), qg)
    return np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(q, qg))))))


def _grid(kind, starts, goals, duration):
    cf = vehicle("crazyflie2")
    ctrl = make_controller(kind, cf, OMEGA_MAX["crazyflie2"])
    worst = 0.0
    for k, (s, gy) in enumerate(itertools.product(starts, goals)):
        x0 = np.zeros(13)
        x0[2] = -50.0
        quat_from_euler(np.radians(np.array(s, float)), x0[6:10])
        if k % 2:
            x0[6:10] *= -1.0  # q and -q are the same attitude: the controller must not care
        st, t, X, *_ = fly(cf, ctrl, setpoint([0, 0, -50], np.radians(gy)), x0, duration,
                           omega_max=OMEGA_MAX["crazyflie2"])
        assert st == 0, (s, gy)
        err = _angle_to_goal(X[-1, 6:10], np.radians(gy))
        worst = max(worst, err)
        assert err < CONVERGED_DEG, (kind, s, gy, err)
    return worst


@pytest.mark.parametrize("kind", ["geometric", "pid"])
def test_attitude_grid_converges_including_upside_down(kind):
    # GIVEN 8 x 8 start/goal attitudes (starts upside down too, alternating quaternion sign)
    # WHEN flown 5 s THEN every run ends within 1 deg of the goal attitude
    _grid(kind, STARTS, GOALS, 5.0)


def test_attitude_grid_lqr_near_hover():
    _grid("lqr", LQR_STARTS, LQR_GOALS, 5.0)


@pytest.mark.parametrize("kind", ["pid", "lqr", "geometric"])
@pytest.mark.parametrize("mass_scale, inertia_scale", [(0.7, 0.7), (1.3, 1.3), (0.7, 1.3), (1.3, 0.7)])
def test_bounded_under_mass_and_inertia_errors(kind, mass_scale, inertia_scale):
    # GIVEN a controller that believes the nominal Crazyflie while the plant's mass and inertia differ
    m, J = 0.028, [16.571710e-6, 16.655602e-6, 29.261652e-6]
    data = {"vehicle": {"preset": "crazyflie2", "mass": m * mass_scale, "inertia": [j * inertia_scale for j in J]},
            "initial": {"position": [0.0, 0.0, -1.0]}, "simulation": {"duration": 12.0},
            "controller": {"type": kind, "nominal_mass": m, "nominal_inertia": J},
            "reference": {"type": "figure8", "center": [0.0, 0.0, -1.0], "size": [1.0, 0.5], "speed": 1.0}}
    r = simulate_closed_loop(data)
    # THEN the flight completes and stays bounded near the reference
    assert r.completed
    assert r.metrics["max_position_error"] < 0.5
    assert r.metrics["max_tilt_deg"] < 45.0


@pytest.mark.parametrize("controller", [
    {"type": "lqr", "lqr": {"integral": True, "discrete": True}},
    {"type": "geometric", "geometric": {"ki": [10.0, 10.0, 10.0]}},
    {"type": "pid"},
])
def test_integral_action_removes_the_hover_offset_of_a_heavier_plant(controller):
    # GIVEN a plant 30 % heavier than the controller believes, hovering at a setpoint
    data = {"vehicle": {"preset": "crazyflie2", "mass": 0.028 * 1.3}, "initial": {"position": [0.0, 0.0, -1.0]},
            "simulation": {"duration": 25.0}, "controller": {**controller, "nominal_mass": 0.028},
            "reference": {"type": "setpoint", "position": [0.0, 0.0, -1.0]}}
    r = simulate_closed_loop(data)
    # THEN integral action brings it back to the setpoint
    assert r.completed and r.metrics["final_position_error"] < 2e-3
