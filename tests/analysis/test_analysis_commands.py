"""``quadsim equations | trim | linearize``: exit codes, one-line errors, JSON contract."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from quadsim.cli import main
from quadsim.cli.analysis import register


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def spec7_blocks(data, m, g, J):
    A, B = np.array(data["A"]), np.array(data["B"])
    assert A[3, 7] == pytest.approx(-g, rel=1e-15) and A[4, 6] == pytest.approx(g, rel=1e-15)
    assert B[5, 0] == pytest.approx(-1 / m, rel=1e-15)
    np.testing.assert_allclose(B[9:12, 1:4], np.linalg.inv(J), rtol=1e-14)
    return A, B


@pytest.mark.parametrize("preset,layout", [("os4", "+"), ("crazyflie2", "x"), ("f450", "x")])
def test_linearize_json_hover_is_spec_7(capsys, make_vehicle, preset, layout):
    code, out, err = run(capsys, "linearize", "--vehicle", preset, "--at", "hover", "--format", "json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert set(data) >= {"states", "inputs", "outputs", "A", "B", "C", "D", "trim", "residual"}
    assert data["states"] == ["x", "y", "z", "u", "v", "w", "roll", "pitch", "yaw", "p", "q", "r"]
    assert data["inputs"] == ["thrust", "tau_x", "tau_y", "tau_z"]
    p = make_vehicle(preset)
    A, B = spec7_blocks(data, p.mass, p.gravity, p.J_B)
    expected = np.zeros((12, 12))
    expected[0:3, 3:6] = np.eye(3)
    expected[3, 7], expected[4, 6] = -p.gravity, p.gravity
    expected[6:9, 9:12] = np.eye(3)
    np.testing.assert_array_equal(A, expected)  # exact at hover
    assert np.count_nonzero(B) == 4
    assert data["trim"]["inputs"]["thrust"] == pytest.approx(p.mass * p.gravity, rel=1e-15)
    assert data["residual"] < 1e-12


def test_linearize_json_rotor_inputs_with_drag_and_motor_lag(capsys, make_vehicle):
    code, out, _ = run(capsys, "linearize", "--vehicle", "os4", "--inputs", "rotor", "--motor-lag", "0.05",
                       "--set", "vehicle.linear_drag=[0.25,0.3,0.4]", "--set", "vehicle.angular_damping=[1e-3,2e-3,3e-3]",
                       "--format", "json")
    assert code == 0
    data = json.loads(out)
    A, B = np.array(data["A"]), np.array(data["B"])
    assert data["inputs"] == ["omega_cmd_1", "omega_cmd_2", "omega_cmd_3", "omega_cmd_4"]
    assert data["states"][12:] == ["omega_1", "omega_2", "omega_3", "omega_4"]
    m = 0.65
    np.testing.assert_allclose(np.diag(A)[3:6], [-0.25 / m, -0.3 / m, -0.4 / m], rtol=1e-15)
    np.testing.assert_allclose(np.diag(A)[9:12], [-1e-3 / 7.5e-3, -2e-3 / 7.5e-3, -3e-3 / 1.3e-2], rtol=1e-15)
    np.testing.assert_allclose(np.diag(A)[12:], -20.0, rtol=1e-15)
    wh = math.sqrt(m * 9.80665 / (4 * 3.13e-5))
    np.testing.assert_allclose(A[5, 12:], -2 * 3.13e-5 * wh / m, rtol=1e-13)  # dT = 2 kF wh sum(d omega)
    np.testing.assert_allclose(A[10, 12:], 2 * 0.23 * 3.13e-5 * wh / 7.5e-3 * np.array([1, 0, -1, 0]), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(B[12:], np.eye(4) / 0.05, rtol=1e-15)
    assert data["trim"]["states"]["omega_1"] == pytest.approx(wh, rel=1e-13)


def test_trim_forward_with_drag(capsys):
    code, out, _ = run(capsys, "trim", "--vehicle", "os4", "--at", "forward:6", "--heading-deg", "30",
                       "--set", "vehicle.linear_drag=[0.25,0.3,0.4]", "--format", "json")
    assert code == 0
    data = json.loads(out)
    assert data["residual"] < 1e-10
    assert data["states"]["yaw"] == pytest.approx(math.radians(30))
    assert data["states"]["pitch"] < 0 and data["inputs"]["omega_1"] > 0


def test_trim_beyond_the_vehicles_own_rotor_limit_is_refused_without_omega_max(capsys):
    # a 100 rad/s turn at 1 m/s banks the Crazyflie 84 deg on 6,500 rad/s rotors (its limit: 3,052)
    code, out, err = run(capsys, "trim", "--vehicle", "crazyflie2", "--at", "turn:100", "--speed", "1")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith("quadsim: error: --at: turn 100 rad/s at 1 m/s needs omega_") and "3052.4 rad/s" in err
    assert "--omega-max sets another" in err
    # within the limit the same vehicle trims, and --omega-max still overrides the limit
    assert run(capsys, "trim", "--vehicle", "crazyflie2", "--at", "turn:3", "--speed", "1")[0] == 0
    assert run(capsys, "trim", "--vehicle", "crazyflie2", "--at", "turn:100", "--speed", "1", "--omega-max", "1e4")[0] == 0


def test_trim_beyond_rotor_limit_is_one_line_exit_2(capsys):
    code, out, err = run(capsys, "trim", "--vehicle", "os4", "--at", "forward:30", "--omega-max", "250",
                         "--set", "vehicle.linear_drag=[0.25,0.3,0.4]")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("quadsim: error: --omega-max: forward 30 m/s")
    assert "> omega_max = 250 rad/s" in err


@pytest.mark.parametrize("argv,key", [
    (["linearize", "--vehicle", "os4", "--at", "forward:x"], "--at"),
    (["linearize", "--vehicle", "os4", "--at", "sideways:2"], "--at"),
    (["linearize", "--vehicle", "nope"], "vehicle.preset"),
    (["linearize"], "scenario"),
    (["linearize", "--vehicle", "os4", "--outputs", "x,zz"], "--outputs"),
    (["linearize", "--vehicle", "os4", "--motor-lag", "-1"], "--motor-lag"),
    (["trim", "--vehicle", "os4", "--at", "climb:-60", "--set", "vehicle.linear_drag=[0.2,0.2,0.3]"], "--at"),
    (["linearize", "--vehicle", "os4", "--set", "vehicle.mass=-1"], "vehicle.mass"),
    (["equations", "--numbers"], "--numbers"),
    (["trim", "--vehicle", "os4", "--yaw-deg", "inf"], "--yaw-deg"),  # once an internal error (exit 1)
    (["linearize", "--vehicle", "os4", "--at", "forward:2", "--yaw-deg", "nan"], "--yaw-deg"),
    # options the condition does not use were once ignored without a word
    (["trim", "--vehicle", "os4", "--at", "turn:0.5", "--speed", "1", "--yaw-deg", "30"], "--yaw-deg"),
    (["trim", "--vehicle", "os4", "--at", "forward:5", "--speed", "3"], "--speed"),
    (["trim", "--vehicle", "os4", "--at", "hover", "--heading-deg", "90"], "--heading-deg"),
    (["linearize", "--vehicle", "os4", "--at", "climb:1", "--heading-deg", "45"], "--heading-deg"),
    (["trim", "--vehicle", "os4", "--omega-min", "nan"], "--omega-min"),  # once accepted without a word
    (["trim", "--vehicle", "os4", "--omega-min", "-5"], "--omega-min"),
    (["trim", "--vehicle", "os4", "--at", "turn:0.5", "--speed", "nan"], "--speed"),  # once blamed --at
])
def test_bad_input_one_line_exit_2(capsys, argv, key):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"quadsim: error: {key}: "), err


def test_enu_scenario_states_in_scenario_frame(capsys):
    """medke-1 is an ENU scenario: states in ENU/FLU, hover A through the spec 1.6 adapter."""
    code, out, _ = run(capsys, "linearize", "medke-1", "--format", "json", "--yaw-deg", "0")
    assert code == 0
    data = json.loads(out)
    A, B = np.array(data["A"]), np.array(data["B"])
    g = 9.81
    assert A[3, 7] == pytest.approx(g) and A[4, 6] == pytest.approx(-g)  # z up: du/dt = g pitch'
    assert B[5, 0] == pytest.approx(1 / 0.65)
    assert data["trim"]["states"]["yaw"] == pytest.approx(0.0, abs=1e-15)
    assert data["frame"] == "ENU"


def test_linearize_text_validate_and_plots(capsys, tmp_path):
    code, out, _ = run(capsys, "linearize", "--vehicle", "crazyflie2", "--at", "turn:0.5", "--speed", "1",
                       "--validate", "--plots", str(tmp_path))
    assert code == 0
    assert "controllable: True" in out and "validity (relative error <= 0.05" in out
    assert (tmp_path / "bode.png").exists() and (tmp_path / "step.png").exists()


def test_equations_command_formats(capsys):
    code, out, _ = run(capsys, "equations", "--format", "latex")
    assert code == 0 and out.startswith(r"\dot{x} = ")
    code, out, _ = run(capsys, "equations", "--vehicle", "os4", "--numbers", "--form", "quaternion")
    assert code == 0 and "dq_0/dt" in out and "9.80665" in out


def test_register_adds_subcommands_to_a_parser():
    p = argparse.ArgumentParser(prog="quadsim")
    register(p.add_subparsers(dest="command"))
    args = p.parse_args(["linearize", "--vehicle", "os4", "--at", "climb:1", "--format", "json"])
    assert args.command == "linearize" and callable(args.handler) and args.at == "climb:1"
    for name in ("equations", "trim"):
        assert callable(p.parse_args([name, "--vehicle", "os4"]).handler)


@pytest.mark.parametrize("at, extra, label", [
    ("forward:5", ["--heading-deg", "0"], "forward 5 m/s, heading 0 deg"),
    ("forward:5", ["--heading-deg", "30"], "forward 5 m/s, heading 30 deg"),
    ("turn:0.5", ["--speed", "1"], "turn 0.5 rad/s at 1 m/s"),
])
def test_enu_trim_label_is_in_the_asked_frame(capsys, at, extra, label):
    """The heading and turn rate that label a trim are the ones asked for, in the frame asked in
    (ENU heading 0 = east once printed as 'heading 90 deg [ENU]', an ENU turn:0.5 as 'turn -0.5')."""
    code, out, _ = run(capsys, "trim", "--vehicle", "crazyflie2", "--frame", "ENU", "--at", at, *extra,
                       "--format", "json")
    assert code == 0
    assert json.loads(out)["at"] == label
    code, out, _ = run(capsys, "linearize", "--vehicle", "crazyflie2", "--frame", "ENU", "--at", at, *extra)
    assert code == 0 and out.startswith(f"linear model at {label} [ENU]")


def test_enu_trim_error_names_the_asked_heading(capsys):
    code, _, err = run(capsys, "trim", "--vehicle", "os4", "--frame", "ENU", "--at", "forward:30",
                       "--set", "vehicle.linear_drag=[0.25,0.3,0.4]", "--omega-max", "250")
    assert code == 2 and err.startswith("quadsim: error: --omega-max: forward 30 m/s, heading 0 deg needs "), err


@pytest.mark.parametrize("at", ["hover", "climb:1"])
@pytest.mark.parametrize("frame", ["NED", "ENU"])
def test_default_yaw_is_zero_in_the_asked_frame(capsys, at, frame):
    """Without --yaw-deg a hover or a climb has yaw 0 in the frame the angles are read in (ENU
    hover once came out at yaw 90 deg, NED's 0, unlike forward flight's default in ENU)."""
    code, out, _ = run(capsys, "trim", "--vehicle", "os4", "--frame", frame, "--at", at, "--format", "json")
    assert code == 0
    assert json.loads(out)["states"]["yaw"] == pytest.approx(0.0, abs=1e-15)
