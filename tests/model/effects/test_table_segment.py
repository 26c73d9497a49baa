"""Rotor command tables at their first row: the first segment (and its slope) applies (issue 12)."""

from __future__ import annotations

import numpy as np

import quadsim
from quadsim.model.inputs import rotor_speed_and_rate, table_segment

TIMES = np.array([0.0, 0.1, 0.3])
ROWS = np.array([[1000.0] * 4, [1100.0] * 4, [1100.0] * 4])


def test_first_row_time_is_inside_the_first_segment():
    assert table_segment(0.0, TIMES) == (0, 1, 0.0)
    assert table_segment(-1e-9, TIMES) == (0, 0, 0.0)  # before the table: the first row holds
    assert table_segment(0.3, TIMES) == (2, 2, 0.0)
    assert table_segment(0.05, TIMES) == (0, 1, 0.5)
    assert table_segment(0.0, TIMES[:1]) == (0, 0, 0.0)  # a one-row table


def test_rotor_acceleration_at_the_table_start_is_the_first_slope():
    w, rate = np.empty(4), np.empty(4)
    rotor_speed_and_rate(0.0, TIMES, ROWS, 0, np.full(4, 1e-8), w, rate)
    np.testing.assert_array_equal(w, ROWS[0])
    np.testing.assert_allclose(rate, 1000.0, rtol=1e-12)  # (1100 - 1000) / 0.1


def test_rotor_inertia_torque_acts_from_the_first_rk_stage():
    """Spin sums of a spin-up ramp on rotors 1, 3: yaw acceleration J_r dOmega/dt / J_z from t = 0 on.

    With the old boundary the first RK4 stage at t = 0 saw no rotor acceleration, so the yaw rate
    after one step was short by about a sixth of J_r dOmega dt / J_z."""
    jr, jz, dt = 1e-4, 0.0366, 0.01
    rows = [[600.0, 600.0, 600.0, 600.0], [700.0, 600.0, 700.0, 600.0]]
    s = {"vehicle": {"preset": "f450"}, "motors": {"rotor_inertia": jr},
         "input": {"rotor_speeds": rows, "times": [0.0, 1.0]}, "simulation": {"duration": dt, "dt": dt}}
    res = quadsim.simulate(s)
    # Omega_r = sum s_i w_i rises at 200 rad/s^2; the reaction k_M sum s w^2 adds a known part
    k_M = 1.779e-7
    spin = np.array([1.0, -1.0, 1.0, -1.0])

    def tz(t):
        w = np.array(rows[0]) + t * (np.array(rows[1]) - np.array(rows[0]))
        return k_M * np.dot(spin, w ** 2) + jr * 200.0

    expect = (tz(0.0) + 4 * tz(dt / 2) + tz(dt)) / 6 * dt / jz  # Simpson = RK4 for r dot(t) only
    np.testing.assert_allclose(res["r"][-1], expect, rtol=1e-9)
