"""Closed loop: hover equilibrium, figure-8 accuracy, tilt recovery, Python loop == kernel, scenarios."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim

from quadsim.io.errors import ScenarioError
from quadsim.run import simulate as simulate_closed_loop
from quadsim.sim.metrics import closed_loop_violations
from quadsim.traj import setpoint
from quadsim.viz.compare import compare_controllers

from control_helpers import OMEGA_MAX, fly

#: Hover from the exact equilibrium: drift from round-off only (10 s at 1 kHz).
HOVER_DRIFT = 1e-9  # m
#: Done criterion of issue 4: figure-8, Crazyflie, geometric, 1 m/s peak.
FIGURE8_RMS = 0.02  # m
#: A recovered vehicle is back within this distance of its setpoint [m] and this tilt [deg].
RECOVERED_POSITION = 0.02
RECOVERED_TILT_DEG = 1.0


@pytest.mark.parametrize("kind", ["pid", "lqr", "geometric"])
def test_hover_at_equilibrium_stays_exact(kind, crazyflie, controllers_cf):
    # GIVEN the vehicle at rest at its setpoint WHEN flown 10 s THEN the error stays at round-off
    x0 = np.zeros(13)
    x0[2], x0[6] = -1.0, 1.0
    st, t, X, REF, OM, SAT = fly(crazyflie, controllers_cf[kind], setpoint([0, 0, -1]), x0, 10.0,
                                 omega_max=OMEGA_MAX["crazyflie2"])
    assert st == 0
    assert np.abs(X[:, :3] - [0, 0, -1]).max() < HOVER_DRIFT
    assert np.abs(X[:, 10:13]).max() < 1e-9 and not SAT.any()


def test_figure8_geometric_crazyflie_rms_below_2cm():
    r = simulate_closed_loop("figure8-geometric")
    assert r.completed
    assert r.metrics["rms_position_error"] < FIGURE8_RMS
    assert closed_loop_violations(r) == []
    assert r.columns[-4:] == ("x_ref", "y_ref", "z_ref", "yaw_ref")
    assert r.units["x_ref"] == "m" and r.summary()["metrics"]["limits_violated"] == 0.0


@pytest.mark.parametrize("kind", ["pid", "lqr", "geometric"])
def test_recovers_from_60_degree_tilt(kind):
    r = simulate_closed_loop(f"tilt60-{kind}")
    assert r.completed and closed_loop_violations(r) == []
    f = r.final_state()
    assert np.hypot(np.hypot(f["x"], f["y"]), f["z"] + 2.0) < RECOVERED_POSITION
    assert np.degrees(np.arccos(1 - 2 * (f["qx"] ** 2 + f["qy"] ** 2))) < RECOVERED_TILT_DEG


def closed_loop_builtin_names():
    return [n for n in quadsim.builtin_names() if quadsim.load_scenario(n).closed_loop]


@pytest.mark.parametrize("name", closed_loop_builtin_names())
def test_builtin_closed_loop_scenarios_pass_their_limits(name):
    r = simulate_closed_loop(name)
    assert r.completed, r.reason
    assert closed_loop_violations(r) == []


def test_python_loop_equals_kernel(controllers_cf):
    # GIVEN a built-in controller WHEN flown by the Python loop THEN the result equals the kernel's bitwise
    fast = simulate_closed_loop("tilt60-pid", overrides=["simulation.duration=0.5"])
    slow = simulate_closed_loop("tilt60-pid", overrides=["simulation.duration=0.5"],
                                controller=_builtin("tilt60-pid"))
    assert np.array_equal(fast.data, slow.data)


def _builtin(name):
    from quadsim.assemble import assemble

    return assemble(quadsim.load_scenario(name)).control.controller


def test_step_metrics_present():
    r = simulate_closed_loop("step-geometric")
    for k in ("rise_time", "settling_time", "overshoot", "steady_state_error"):
        assert f"step1.x.{k}" in r.metrics and f"step2.z.{k}" in r.metrics
    assert r.metrics["step1.x.overshoot"] < 15.0


def test_limit_violation_is_reported():
    r = simulate_closed_loop("figure8-pid-f450", overrides=["limits.max_rms_position_error=0.001"])
    v = closed_loop_violations(r)
    assert len(v) == 1 and v[0].startswith("max_rms_position_error") and r.metrics["limits_violated"] == 1.0


def test_euler_form_and_enu_frame_fly_the_same_flight():
    ned = simulate_closed_loop("tilt60-geometric", overrides=["simulation.duration=2.0"])
    eul = simulate_closed_loop("tilt60-geometric", overrides=["simulation.duration=2.0",
                                                                 'simulation.attitude_model="euler"'])
    assert np.allclose(ned["x"], eul["x"], atol=1e-9) and np.allclose(ned["z"], eul["z"], atol=1e-9)
    enu = simulate_closed_loop("figure8-geometric", overrides=[
        'simulation.frame="ENU"', "initial.position=[0.0, 0.0, 1.0]", "reference.center=[0.0, 0.0, 1.0]",
        "simulation.duration=5.0"])
    assert enu.completed and enu.metrics["rms_position_error"] < FIGURE8_RMS
    assert enu["z_ref"].max() == pytest.approx(1.0)


def test_comparison_writes_one_figure_and_a_table(tmp_path):
    out = compare_controllers("compare-figure8", tmp_path, overrides=["simulation.duration=6.0"])
    assert out["figure"].stat().st_size > 10_000
    md = out["markdown"].read_text().splitlines()
    assert len(md) == 5 and md[2].startswith("| pid") and "rms_position_error" in md[0]
    assert out["csv"].read_text().count("\n") == 4


@pytest.mark.parametrize("data, key", [
    ({"controller": {"type": "pdi"}}, "controller.type"),
    ({"controller": {"type": "pid", "rate": 5}}, "controller.rate"),
    ({"controller": {"type": "pid", "rate_hz": 300}}, "controller.rate_hz"),
    ({"controller": {"type": "pid", "lqr": {}}}, "controller"),
    ({"reference": {"type": "figure8", "center": [0, 0, -1], "speed": 1.0}}, "reference.size"),
    ({"reference": {"type": "setpoint", "position": [0, 0, -1], "radius": 2.0}}, "reference.radius"),
    ({"actuators": {"efficiency": [1.0, 1.0]}}, "actuators.efficiency"),
    ({"input": {"hover": True}}, "input"),
])
def test_bad_closed_loop_input_names_the_key(data, key):
    base = {"vehicle": {"preset": "crazyflie2"}, "simulation": {"duration": 1.0},
            "controller": {"type": "pid"}, "reference": {"type": "setpoint", "position": [0, 0, -1]}}
    for k, v in data.items():
        base[k] = v
    with pytest.raises(ScenarioError) as exc:
        simulate_closed_loop(base)
    assert str(exc.value).startswith(key), str(exc.value)
