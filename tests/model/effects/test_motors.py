"""Motor dynamics, limits, throttle maps, rotor gyroscopic and acceleration torques (docs/physics.md)."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.model.inputs import CF_PWM_MAX, CF_THRUST_MAP, F450_SPEED_MAP
from tests.model.effects.conftest import G, scenario

RK4_STEP_RESPONSE = 2e-6  # rad/s on 557 rad/s: RK4 global error ~ (h/tau)^4/120 t/tau at h/tau = 0.025
STEP_EDGE = 2e-3  # relative: a step given as a 1 us ramp, sampled at the RK4 stage times
ROUND_OFF = 1e-9  # relative


def test_spin_up_follows_one_minus_exp():
    res = quadsim.simulate("motors-step")
    t, w = res.t, res["omega_1"]
    k = t <= 0.5
    np.testing.assert_allclose(w[k], 557.33 * (1.0 - np.exp(-t[k] / 0.02)), rtol=0, atol=RK4_STEP_RESPONSE)


def test_spin_down_uses_its_own_time_constant():
    res = quadsim.simulate("motors-step")
    t, w = res.t, res["omega_1"]
    k = t >= 0.5 + 0.01
    w05 = np.interp(0.5, t, w)
    expected = 501.6 + (w05 - 501.6) * np.exp(-(t[k] - 0.5) / 0.04)
    np.testing.assert_allclose(w[k], expected, rtol=STEP_EDGE)


def test_speed_limit_clips_the_command_and_slew_limit_ramps():
    s = scenario(input={"rotor_speeds": [900.0, 900.0, 900.0, 900.0]},
                 motors={"time_constant": 0.02, "speed_max": 700.0, "slew_rate_max": 5000.0,
                         "initial_speeds": [500.0] * 4}, simulation={"duration": 0.3, "dt": 0.001})
    res = quadsim.simulate(s)
    w = res["omega_1"]
    t = res.t
    # while the first-order rate (700 - w)/tau exceeds the slew limit the speed ramps at 5000 rad/s^2
    ramp = t <= 0.02
    np.testing.assert_allclose(w[ramp], 500.0 + 5000.0 * t[ramp], rtol=ROUND_OFF)
    assert w.max() <= 700.0 + 1e-9 and abs(w[-1] - 700.0) < 1e-3


def test_f450_throttle_map_sets_the_speed():
    sigma = 0.6
    s = scenario(input={"throttle": [sigma] * 4}, motors={"time_constant": 0.02, "throttle_map": "f450"})
    res = quadsim.simulate(s)
    a, b = F450_SPEED_MAP
    np.testing.assert_allclose(res["omega_1"][-1], a * sigma + b, rtol=ROUND_OFF)


def test_crazyflie_thrust_map_gives_the_measured_thrust():
    """Initial vertical acceleration of the Crazyflie at throttle sigma: g - 4 f(u)/m (Foerster map)."""
    sigma = 0.57
    s = {"vehicle": {"preset": "crazyflie2"}, "initial": {"position": [0, 0, -1.0]}, "input": {"throttle": [sigma] * 4},
         "motors": {"throttle_map": "crazyflie2-thrust"}, "simulation": {"duration": 0.01, "dt": 0.001}}
    res = quadsim.simulate(s)
    u = CF_PWM_MAX * sigma
    f = CF_THRUST_MAP[0] * u * u + CF_THRUST_MAP[1] * u + CF_THRUST_MAP[2]
    a = G - 4.0 * f / 0.028
    np.testing.assert_allclose(res["vz"][-1], a * res.t[-1], rtol=1e-9)


def _zdot_r(tables, t_end=0.05):
    res = quadsim.simulate(scenario(simulation={"duration": t_end, "dt": 0.0005}, **tables))
    return res


def test_rotor_acceleration_torque_from_the_command_slope():
    """Without motor states, Omega_r dot is the table's slope: yaw accel changes by J_r dOmega_r/dt / J_z."""
    k = 200.0  # rad/s^2 on the CCW rotors 1, 3 ("x" spins +1, -1, +1, -1)
    wh = 557.33
    cmd = {"rotor_speeds": [[wh, wh, wh, wh], [wh + k, wh, wh + k, wh]], "times": [0.0, 1.0]}
    jr = 1.287e-4
    with_jr = _zdot_r({"input": cmd, "motors": {"rotor_inertia": jr}})
    without = _zdot_r({"input": cmd})
    extra = with_jr["r"] - without["r"]
    Jz = 0.0366
    # from the second row on (at t = 0 the table has not started: the slope there is 0 by definition)
    t = with_jr.t
    np.testing.assert_allclose(extra[-1] - extra[1], jr * 2 * k / Jz * (t[-1] - t[1]), rtol=1e-6)


def test_gyroscopic_torque_matches_spec_5_4():
    """J w dot gains J_r Omega_r (q, -p, 0): check the right-hand side at a state with p, q != 0."""
    from quadsim.assemble.plant import build_command, build_effects, build_params
    from quadsim.model.dynamics import effects_rhs, effects_work
    from quadsim.model.plant import command_inputs, effects_plant_inputs
    from quadsim.model.state import AttitudeModel

    jr = 6e-5
    w = np.array([250.0, 200.0, 240.0, 210.0])
    s0 = quadsim.load_scenario({"vehicle": {"preset": "os4"}, "input": {"rotor_speeds": list(w)},
                                "simulation": {"duration": 1.0}})
    s1 = quadsim.load_scenario({**s0.to_dict(), "motors": {"rotor_inertia": jr}})
    x = np.array([0, 0, -1, 0.3, -0.2, 0.1, 1, 0, 0, 0, 0.4, -0.7, 0.2])
    x[6:10] /= np.linalg.norm(x[6:10])
    out = []
    for s in (s0, s1):
        p = build_params(s)
        c = build_command(s, p)
        fx = build_effects(s, p)
        xd = np.empty(13)
        effects_rhs(0.0, x, command_inputs(c), effects_plant_inputs(p, AttitudeModel.QUATERNION, fx),
                    effects_work(4), xd)
        out.append(xd)
    spin = np.array([-1.0, 1.0, -1.0, 1.0])  # "+" layout
    Om = spin @ w
    tau = jr * Om * np.array([x[11], -x[10], 0.0])
    J = np.diag([7.5e-3, 7.5e-3, 1.3e-2])
    np.testing.assert_allclose(out[1][10:13] - out[0][10:13], np.linalg.solve(J, tau), rtol=1e-9, atol=1e-14)
    np.testing.assert_array_equal(out[1][:10], out[0][:10])


def test_motor_states_drive_the_acceleration_torque():
    """With motor dynamics the rotor acceleration torque uses the motor states' derivative."""
    s = scenario(input={"rotor_speeds": [600.0, 557.33, 600.0, 557.33]},
                 motors={"time_constant": 0.05, "rotor_inertia": 1.287e-4, "initial_speeds": [557.33] * 4},
                 simulation={"duration": 0.002, "dt": 0.0001})
    res = quadsim.simulate(s)
    ref = quadsim.simulate({**s, "motors": {"time_constant": 0.05, "initial_speeds": [557.33] * 4}})
    # at t -> 0: Omega_r dot = 2 (600 - 557.33) / 0.05, yaw accel difference J_r Omega_r dot / J_z
    rdot = (res["r"][1] - ref["r"][1]) / res.t[1]
    expected = 1.287e-4 * 2 * (600.0 - 557.33) / 0.05 / 0.0366
    np.testing.assert_allclose(rdot, expected, rtol=2e-2)


def test_bad_motor_tables_fail_with_one_line_errors():
    with pytest.raises(quadsim.ScenarioError, match=r"^motors.time_constant_down: missing"):
        quadsim.load_scenario(scenario(motors={"time_constant_up": 0.02}))
    with pytest.raises(quadsim.ScenarioError, match=r"^motors.throttle_map: missing: required with input.throttle"):
        quadsim.load_scenario(scenario(input={"throttle": [0.5] * 4}))
    with pytest.raises(quadsim.ScenarioError, match=r"^motors.initial_speeds: has 3 entries"):
        quadsim.load_scenario(scenario(motors={"time_constant": 0.02, "initial_speeds": [1.0, 2.0, 3.0]}))
    with pytest.raises(quadsim.ScenarioError, match=r"^input.throttle\[0\]: must be <= 1"):
        quadsim.load_scenario(scenario(input={"throttle": [1.5] * 4}, motors={"throttle_map": "f450"}))
    with pytest.raises(quadsim.ScenarioError, match=r"^motors.tau: unknown key"):
        quadsim.load_scenario(scenario(motors={"tau": 0.02}))
