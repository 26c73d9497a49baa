"""The physics built-ins: closed loops meet their limits; other attitude forms and integrators agree."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from tests.model.effects.conftest import G

EULER_VS_QUAT = 1e-9  # m: the same flight in both attitude forms, 9 s at 1 ms (RK4 round-off and truncation)
ADAPTIVE = 1e-6  # relative: DOP853 at rtol 1e-10 vs the analytic drift

CLOSED = ["wind-gust-geometric", "dryden-hover", "payload-drop-geometric", "octocopter-geometric", "mocap-geometric",
          "motors-geometric"]


@pytest.mark.parametrize("name", CLOSED)
def test_closed_loop_physics_builtins_meet_their_limits(name):
    res = quadsim.simulate(name)
    assert res.completed and not res.violations, res.violations


def test_motors_geometric_logs_actual_rotor_speeds_below_the_limit():
    res = quadsim.simulate("motors-geometric")
    W = np.column_stack([res[f"omega_{i + 1}"] for i in range(4)])
    assert W.max() <= 1006.6 + 1e-9
    assert np.abs(np.diff(W, axis=0)).max() <= 20000.0 * 0.001 * (1 + 1e-9)  # slew limit per step


def test_ground_takeoff_landing_in_euler_form_matches_the_quaternion_form():
    q = quadsim.simulate("ground-takeoff-landing")
    e = quadsim.simulate(quadsim.load_scenario("ground-takeoff-landing", ['simulation.attitude_model="euler"']))
    np.testing.assert_allclose(e["z"], q["z"], rtol=0, atol=EULER_VS_QUAT)
    assert [x["type"] for x in e.events] == [x["type"] for x in q.events]


def test_adaptive_integrator_runs_the_effects_plant():
    res = quadsim.simulate(quadsim.load_scenario("wind-drift-hover", ['simulation.integrator="DOP853"']))
    np.testing.assert_allclose(res["vx"][1:], 5.0 * (1.0 - np.exp(-res.t[1:] / 4.0)), rtol=ADAPTIVE)


def test_physics_tables_work_in_enu():
    n = quadsim.simulate("ground-takeoff-landing")
    e = quadsim.simulate(quadsim.load_scenario("ground-takeoff-landing", ['simulation.frame="ENU"']))
    np.testing.assert_allclose(e["z"], -n["z"], rtol=0, atol=1e-12)
    assert e.events == n.events


def test_cli_fly_writes_events_and_sensors(tmp_path):
    from quadsim.cli import main

    assert main(["fly", "imu-rest", "-o", str(tmp_path), "--no-figures"]) == 0
    assert (tmp_path / "sensors.csv").exists() and (tmp_path / "sensors_mocap.csv").exists()
    import json

    assert json.loads((tmp_path / "summary.json").read_text())["events"] == []
    assert G > 0
