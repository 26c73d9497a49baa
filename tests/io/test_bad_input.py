"""Bad scenario input through the real CLI: exit 2, one line on stderr naming the key, nothing written.

Every case runs ``quadsim fly FILE.toml -o OUT`` in a subprocess (all cases run concurrently in one
module fixture, to keep the suite fast) and checks the contract of the issue: exit code 2, exactly
one stderr line ``quadsim: error: <key>: <reason>`` that names the dotted key path (with ``[i]``
indices) and a precise reason, no traceback, and the ``-o`` folder not created.

The property-based test at the end mutates a valid scenario at random (deleted keys, wrong types,
random strings, nan/inf, extra nesting, extra keys, garbage bytes) and checks that the CLI never
shows a traceback, always exits 0, 2 or 3, and on exit 2 prints one line and writes nothing.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadsim.cli import main

_SCRIPT = Path(sys.executable).with_name("quadsim")
QUADSIM = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "quadsim.cli"]

# A valid scenario (explicit keys over the os4 preset, constant rotor speeds, 10 steps).
BASE = '''name = "demo"
[vehicle]
preset = "os4"
mass = 0.65
inertia = [7.5e-3, 7.5e-3, 1.3e-2]
layout = "+"
arm_length = 0.23
thrust_coefficient = 3.13e-5
torque_coefficient = 7.5e-7
[initial]
position = [0, 0, 0]
attitude = [0, 0, 0]
[input]
rotor_speeds = [220, 220, 220, 220]
[simulation]
duration = 0.01
dt = 0.001
integrator = "rk4"
'''

# The same vehicle from explicit [[vehicle.rotors]] tables ("+" layout, FRD positions).
ROTORS = '''name = "rotors"
[vehicle]
mass = 0.65
inertia = [7.5e-3, 7.5e-3, 1.3e-2]
thrust_coefficient = 3.13e-5
torque_coefficient = 7.5e-7
[[vehicle.rotors]]
position = [0.23, 0, 0]
spin = 1
[[vehicle.rotors]]
position = [0, 0.23, 0]
spin = -1
[[vehicle.rotors]]
position = [-0.23, 0, 0]
spin = 1
[[vehicle.rotors]]
position = [0, -0.23, 0]
spin = -1
[input]
rotor_speeds = [220, 220, 220, 220]
[simulation]
duration = 0.01
dt = 0.001
'''

SPEEDS = "rotor_speeds = [220, 220, 220, 220]"
INERTIA = "inertia = [7.5e-3, 7.5e-3, 1.3e-2]"


def sub(old: str, new: str, base: str = BASE, count: int = -1) -> str:
    """``base`` with ``old`` replaced (which must be there)."""
    assert old in base, old
    return base.replace(old, new, count)


def first_rotor(line: str) -> str:
    """ROTORS with ``line`` added to the first [[vehicle.rotors]] table."""
    return sub("spin = 1\n[[vehicle.rotors]]", f"spin = 1\n{line}\n[[vehicle.rotors]]", ROTORS, 1)


# id -> (scenario: TOML text | bytes | ("name", builtin) | None for a missing file, extra args,
#        the key the line must name ("{file}" = the scenario path), fragments the reason must hold)
CASES: dict[str, tuple[Any, list[str], str, list[str]]] = {
    # unknown keys, with the nearest valid key suggested
    "unknown-top": (sub('name = "demo"', 'nmae = "demo"'), [], "nmae", ["unknown key (did you mean 'name'?)"]),
    "unknown-section": (BASE + "[foo]\na = 1\n", [], "foo", ["unknown key", "vehicle"]),
    "unknown-vehicle": (sub("mass = 0.65", "mas = 0.65"), [], "vehicle.mas", ["unknown key (did you mean 'mass'?)"]),
    "unknown-rotor": (sub("spin = 1\n[[", "spn = 1\n[[", ROTORS, 1), [], "vehicle.rotors[0].spn",
                      ["unknown key (did you mean 'spin'?)"]),
    "unknown-rotor-2": (ROTORS.replace("spin = -1", "spin = -1\nthrust_coeff = 1e-5", 1), [],
                        "vehicle.rotors[1].thrust_coeff", ["did you mean 'thrust_coefficient'?"]),
    "unknown-simulation": (sub('integrator = "rk4"', 'integrater = "rk4"'), [], "simulation.integrater",
                           ["unknown key (did you mean 'integrator'?)"]),
    "unknown-initial": (sub("attitude = [0, 0, 0]", "atitude = [0, 0, 0]"), [], "initial.atitude",
                        ["did you mean 'attitude'?"]),
    "unknown-odd-key": (sub("[vehicle]\n", '[vehicle]\n"ma\\nss" = 1\n'), [], 'vehicle."ma\\nss"',
                        ["unknown key"]),
    "unknown-input": (sub(SPEEDS, "rotor_speed = [220, 220, 220, 220]"), [], "input.rotor_speed",
                      ["did you mean 'rotor_speeds'?"]),
    # wrong types: what was expected and what was given
    "string-for-number": (sub("mass = 0.65", 'mass = "heavy"'), [], "vehicle.mass",
                          ["expected a number", "got the string 'heavy'"]),
    "bool-for-float": (sub("mass = 0.65", "mass = true"), [], "vehicle.mass",
                       ["expected a number", "got the boolean true"]),
    "date-for-float": (sub("dt = 0.001", "dt = 1979-05-27"), [], "simulation.dt", ["expected a number", "1979-05-27"]),
    "list-too-short": (sub("position = [0, 0, 0]", "position = [0, 0]"), [], "initial.position",
                       ["expected a list of 3 numbers", "got 2 items"]),
    "list-too-long": (sub("attitude = [0, 0, 0]", "attitude = [0, 0, 0, 0]"), [], "initial.attitude",
                      ["expected a list of 3 numbers", "got 4 items"]),
    "number-for-list": (sub("position = [0, 0, 0]", "position = 3"), [], "initial.position",
                        ["expected a list", "got the number 3"]),
    "string-in-list": (sub(SPEEDS, 'rotor_speeds = [220, "fast", 220, 220]'), [], "input.rotor_speeds[1]",
                       ["expected a number", "'fast'"]),
    "inertia-string": (sub(INERTIA, 'inertia = "big"'), [], "vehicle.inertia",
                       ["expected a list", "3x3", "got the string 'big'"]),
    "inertia-row-length": (sub(INERTIA, "inertia = [[1, 0, 0], [0, 1], [0, 0, 1]]"), [], "vehicle.inertia[1]",
                           ["expected a list of 3 numbers", "got 2 items"]),
    "inertia-rows": (sub(INERTIA, "inertia = [[1, 0, 0], [0, 1, 0]]"), [], "vehicle.inertia",
                     ["3x3", "got 2 items"]),
    "spin-value": (first_rotor("").replace("spin = 1\n\n", "spin = 2\n\n", 1), [], "vehicle.rotors[0].spin",
                   ["expected -1 or 1", "got the number 2"]),
    "spin-string": (sub("spin = -1", 'spin = "cw"', ROTORS, 1), [], "vehicle.rotors[1].spin",
                    ["expected -1 or 1", "'cw'"]),
    "integrator-name": (sub('integrator = "rk4"', 'integrator = "rk5"'), [], "simulation.integrator",
                        ["expected 'rk4'", "'rk5'", "did you mean 'rk4'?"]),
    "frame-case": (sub('integrator = "rk4"', 'frame = "ned"'), [], "simulation.frame",
                   ["expected 'NED' or 'ENU'", "did you mean 'NED'?"]),
    "precision-name": (sub('integrator = "rk4"', 'precision = "float16"'), [], "simulation.precision",
                       ["expected 'float64' or 'float32'", "did you mean 'float64'?"]),
    "precision-adaptive": (sub('integrator = "rk4"', 'integrator = "RK45"\nprecision = "float32"'), [],
                           "simulation.precision", ['"float32" needs a fixed-step integrator', '"RK45"']),
    "precision-single-run": (sub("rotor_speeds = [220, 220, 220, 220]",
                                 "times = [0.0, 0.005]\nrotor_speeds = [[220, 220, 220, 220], [230, 230, 230, 230]]",
                                 sub('integrator = "rk4"', 'precision = "float32"')), [], "simulation.precision",
                             ['"float32" is not available here', "quadsim.simulate_batch"]),
    "vehicle-not-table": (sub("[vehicle]\npreset", "vehicle = 3\n[vehicle_]\npreset").split("[vehicle_]")[0]
                          + "[input]\nhover = true\n[simulation]\nduration = 1.0\n", [], "vehicle",
                          ["expected a table", "got the number 3"]),
    "name-number": (sub('name = "demo"', "name = 7"), [], "name", ["expected a string", "got the number 7"]),
    "hover-string": (sub(SPEEDS, 'hover = "yes"'), [], "input.hover", ["expected true or false", "'yes'"]),
    "preset-number": (sub('preset = "os4"', "preset = 4"), [], "vehicle.preset", ["expected a preset name", "4"]),
    # non-positive mass, negative parameters: the bound, the unit and the value given
    "mass-negative": (sub("mass = 0.65", "mass = -1"), [], "vehicle.mass", ["must be > 0 kg, got -1"]),
    "mass-zero": (sub("mass = 0.65", "mass = 0.0"), [], "vehicle.mass", ["must be > 0 kg, got 0"]),
    "arm-length-zero": (sub("arm_length = 0.23", "arm_length = 0"), [], "vehicle.arm_length", ["must be > 0 m, got 0"]),
    "gravity-negative": (sub("mass = 0.65", "mass = 0.65\ngravity = -9.8"), [], "vehicle.gravity",
                         ["must be > 0 m/s^2, got -9.8"]),
    "drag-negative": (sub("mass = 0.65", "mass = 0.65\nlinear_drag = [0, -0.5, 0]"), [], "vehicle.linear_drag[1]",
                      ["must be >= 0", "got -0.5"]),
    # inertia
    "inertia-asymmetric": (sub(INERTIA, "inertia = [[1e-2, 1e-3, 0], [0, 1e-2, 0], [0, 0, 1.5e-2]]"), [],
                           "vehicle.inertia", ["must be symmetric", "[0][1] = 0.001", "[1][0] = 0"]),
    "inertia-not-positive-definite": (sub(INERTIA, "inertia = [[1, 2, 0], [2, 1, 0], [0, 0, 1]]"), [],
                                      "vehicle.inertia", ["must be positive definite", "eigenvalues -1"]),
    "inertia-negative-moment": (sub(INERTIA, "inertia = [7.5e-3, -7.5e-3, 1.3e-2]"), [], "vehicle.inertia",
                                ["must be positive definite", "-0.0075"]),
    "inertia-triangle": (sub(INERTIA, "inertia = [1e-3, 1e-3, 3e-3]"), [], "vehicle.inertia",
                         ["triangle inequality", "0.003 > 0.001 + 0.001"]),
    # negative rotor commands and coefficients
    "speed-negative": (sub(SPEEDS, "rotor_speeds = [220, 220, -5, 220]"), [], "input.rotor_speeds[2]",
                       ["must be >= 0 rad/s, got -5"]),
    "thrust-negative": (sub(SPEEDS, "rotor_thrusts = [1.5, -0.1, 1.5, 1.5]"), [], "input.rotor_thrusts[1]",
                        ["must be >= 0 N, got -0.1"]),
    "speed-table-negative": (sub(SPEEDS, "times = [0, 0.005]\nrotor_speeds = [[220, 220, 220, 220], "
                                         "[220, 220, 220, -1]]"), [], "input.rotor_speeds[1][3]", ["must be >= 0"]),
    "thrust-coefficient-negative": (sub("thrust_coefficient = 3.13e-5", "thrust_coefficient = -3.13e-5"), [],
                                    "vehicle.thrust_coefficient", ["must be >= 0 N/(rad/s)^2, got -3.13e-05"]),
    "torque-coefficient-negative": (sub("torque_coefficient = 7.5e-7", "torque_coefficient = -1e-7"), [],
                                    "vehicle.torque_coefficient", ["must be >= 0", "got -1e-07"]),
    "rotor-coefficient-negative": (first_rotor("thrust_coefficient = -1e-5"), [],
                                   "vehicle.rotors[0].thrust_coefficient", ["must be >= 0", "got -1e-05"]),
    # step and horizon
    "dt-zero": (sub("dt = 0.001", "dt = 0"), [], "simulation.dt", ["must be > 0 s, got 0"]),
    "dt-negative": (sub("dt = 0.001", "dt = -0.001"), [], "simulation.dt", ["must be > 0 s, got -0.001"]),
    "dt-over-duration": (sub("dt = 0.001", "dt = 0.5"), [], "simulation.dt",
                         ["must be <= simulation.duration (0.01 s), got 0.5 s"]),
    "duration-zero": (sub("duration = 0.01", "duration = 0"), [], "simulation.duration", ["must be > 0 s, got 0"]),
    "duration-negative": (sub("duration = 0.01", "duration = -2.5"), [], "simulation.duration",
                          ["must be > 0 s, got -2.5"]),
    "too-many-steps": (sub("dt = 0.001", "dt = 1e-12"), [], "simulation.dt", ["steps"]),
    # nan and inf anywhere
    "nan-scalar": (sub("mass = 0.65", "mass = nan"), [], "vehicle.mass", ["must be a finite number, got nan"]),
    "inf-scalar": (sub("duration = 0.01", "duration = inf"), [], "simulation.duration", ["finite", "got inf"]),
    "neg-inf-dt": (sub("dt = 0.001", "dt = -inf"), [], "simulation.dt", ["finite", "got -inf"]),
    "nan-in-list": (sub("position = [0, 0, 0]", "position = [0, nan, 0]"), [], "initial.position[1]",
                    ["finite", "nan"]),
    "inf-in-speeds": (sub(SPEEDS, "rotor_speeds = [220, 220, inf, 220]"), [], "input.rotor_speeds[2]",
                      ["finite", "inf"]),
    "nan-in-matrix": (sub(INERTIA, "inertia = [[1e-2, 0, 0], [0, nan, 0], [0, 0, 1.5e-2]]"), [],
                      "vehicle.inertia[1][1]", ["finite", "nan"]),
    "nan-in-table": (sub(SPEEDS, "times = [0, 0.005]\nrotor_speeds = [[220, 220, 220, 220], [220, nan, 220, 220]]"),
                     [], "input.rotor_speeds[1][1]", ["finite", "nan"]),
    "inf-in-times": (sub(SPEEDS, "times = [0, inf]\nrotor_speeds = [[220, 220, 220, 220], [220, 220, 220, 220]]"),
                     [], "input.times[1]", ["finite", "inf"]),
    "nan-in-rotor-table": (ROTORS.replace("position = [0, 0.23, 0]", "position = [0, 0.23, nan]"), [],
                           "vehicle.rotors[1].position[2]", ["finite", "nan"]),
    "nan-in-inline-table": (sub("[initial]\n", "[initial]\nvelocity = [0, 0, -inf]\n"), [], "initial.velocity[2]",
                            ["finite", "-inf"]),
    "nan-in-drag": (sub("mass = 0.65", "mass = 0.65\nangular_damping = [nan, 0, 0]"), [],
                    "vehicle.angular_damping[0]", ["finite"]),
    # input tables
    "times-not-increasing": (sub(SPEEDS, "times = [0, 0.5, 0.5]\nrotor_speeds = [[220, 220, 220, 220], "
                                         "[230, 230, 230, 230], [220, 220, 220, 220]]"), [], "input.times[2]",
                             ["must increase strictly", "0.5 s after 0.5 s"]),
    "times-decreasing": (sub(SPEEDS, "times = [1, 0]\nrotor_speeds = [[220, 220, 220, 220], [230, 230, 230, 230]]"),
                         [], "input.times[1]", ["must increase strictly"]),
    "table-row-rotors": (sub(SPEEDS, "times = [0, 1]\nrotor_speeds = [[220, 220, 220, 220], [230, 230, 230]]"),
                         [], "input.rotor_speeds[1]", ["has 3 entries, the vehicle has 4 rotors"]),
    "row-rotors": (sub(SPEEDS, "rotor_speeds = [220, 220, 220, 220, 220]"), [], "input.rotor_speeds",
                   ["has 5 entries, the vehicle has 4 rotors"]),
    "times-length": (sub(SPEEDS, "times = [0, 1, 2]\nrotor_speeds = [[220, 220, 220, 220], [230, 230, 230, 230]]"),
                     [], "input.times", ["has 3 entries", "2 rows"]),
    "times-missing": (sub(SPEEDS, "rotor_speeds = [[220, 220, 220, 220], [230, 230, 230, 230]]"), [],
                      "input.times", ["missing"]),
    "table-mixed-rows": (sub(SPEEDS, "times = [0, 1]\nrotor_speeds = [[220, 220, 220, 220], 230]"), [],
                         "input.rotor_speeds[1]", ["expected a list", "got the number 230"]),
    "input-two-kinds": (sub(SPEEDS, SPEEDS + "\nhover = true"), [], "input", ["exactly one of"]),
    # no thrust authority (mixer rank < 4)
    "rotors-at-centre": (ROTORS.replace("0.23", "0"), [], "vehicle.rotors", ["no thrust authority", "rank 2 < 4"]),
    "rotors-same-spin": (ROTORS.replace("spin = -1", "spin = 1"), [], "vehicle.rotors",
                         ["no thrust authority", "spins the same way", "rank 3"]),
    "rotors-in-a-line": (ROTORS.replace("[0, 0.23, 0]", "[0.1, 0, 0]").replace("[0, -0.23, 0]", "[-0.1, 0, 0]"),
                         [], "vehicle.rotors", ["no thrust authority", "rank 3 < 4"]),
    "rotors-three": (ROTORS.rsplit("[[vehicle.rotors]]", 1)[0] + "[input]\nrotor_speeds = [220, 220, 220]\n"
                     "[simulation]\nduration = 0.01\n", [], "vehicle.rotors",
                     ["no thrust authority", "at least 4"]),
    "thrust-coefficients-zero": (sub("thrust_coefficient = 3.13e-5", "thrust_coefficient = 0", ROTORS), [],
                                 "vehicle.rotors", ["no thrust authority", "every thrust coefficient is zero"]),
    "layout-thrust-coefficient-zero": (sub("thrust_coefficient = 3.13e-5", "thrust_coefficient = 0.0"), [],
                                       "vehicle", ["every thrust coefficient is zero"]),
    "torque-coefficients-zero": (sub("torque_coefficient = 7.5e-7", "torque_coefficient = 0", ROTORS), [],
                                 "vehicle.rotors", ["no yaw torque"]),
    "rotors-empty": (sub("[vehicle]\n", "[vehicle]\nrotors = []\n", ROTORS.split("[[vehicle.rotors]]")[0])
                     + "[input]\nhover = true\n[simulation]\nduration = 1.0\n", [], "vehicle.rotors",
                     ["at least 1 rotor"]),
    # files and names
    "toml-syntax": ('name = "demo"\n[vehicle\nmass = 1\n', [], "{file}", ["invalid TOML", "line 2"]),
    "toml-duplicate-key": (sub("mass = 0.65", "mass = 0.65\nmass = 0.7"), [], "{file}", ["invalid TOML"]),
    "garbage-bytes": (b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe\xfd", [], "{file}", ["not a UTF-8 text file"]),
    "nul-bytes": (b"name = \"a\x00b\"\n", [], "{file}", ["invalid TOML"]),
    "missing-file": (None, [], "{file}", ["cannot read", "No such file"]),
    "unknown-builtin": (("name", "flipp"), [], "flipp", ["no such file or built-in scenario", "did you mean 'flip'?"]),
    "unknown-builtin-far": (("name", "zzzz"), [], "zzzz", ["no such file or built-in scenario", "quadsim examples"]),
    "unknown-preset": (sub('preset = "os4"', 'preset = "os5"'), [], "vehicle.preset",
                       ["unknown preset 'os5'", "did you mean 'os4'?"]),
    # bad --set overrides
    "set-not-a-number": (BASE, ["--set", "vehicle.mass=abc"], "vehicle.mass", ["expected a number", "'abc'"]),
    "set-no-equals": (BASE, ["--set", "nokey"], "nokey", ["key.path=value"]),
    "set-empty-key": (BASE, ["--set", "=3"], "--set", ["missing key"]),
    "set-index-out-of-range": (BASE, ["--set", "initial.position[3]=1"], "initial.position[3]",
                               ["index 3 is out of range", "has 3 entries"]),
    "set-index-missing-list": (BASE, ["--set", "vehicle.rotors[0].spin=1"], "vehicle.rotors[0].spin",
                               ["not set", "no entry [0]"]),
    "set-index-scalar": (BASE, ["--set", "vehicle.mass[0]=1"], "vehicle.mass[0]", ["not a list"]),
    "set-into-scalar": (BASE, ["--set", "name.first=1"], "name.first", ["not a table"]),
    "set-bad-path": (BASE, ["--set", "vehicle..mass=1"], "vehicle..mass", ["not a key path"]),
    "set-unknown-key": (BASE, ["--set", "simulation.dtt=0.01"], "simulation.dtt", ["did you mean 'dt'?"]),
    "set-negative": (BASE, ["--set", "vehicle.mass=-1"], "vehicle.mass", ["must be > 0 kg, got -1"]),
    "set-nan": (BASE, ["--set", "initial.attitude[1]=nan"], "initial.attitude[1]", ["finite", "nan"]),
    # a start the Euler form cannot fly (it once ran one step and blamed |cos(pitch)| < 1e-6 even at 100 deg)
    "euler-start-past-90": (sub('integrator = "rk4"', 'integrator = "rk4"\nattitude_model = "euler"',
                                sub("attitude = [0, 0, 0]", "attitude_deg = [0, 100, 0]")), [],
                            "initial.attitude_deg", ["pitch 100 deg", "attitude_model", "quaternion"]),
    "euler-start-at-90": (sub('integrator = "rk4"', 'integrator = "rk4"\nattitude_model = "euler"'),
                          ["--set", "initial.attitude=[0, -1.5707963267948966, 0]"], "initial.attitude",
                          ["pitch -90 deg", "attitude_model"]),
}


# One or more cases of each kind the issue lists, through the console script in a subprocess; every
# case of CASES also runs in-process below (same code path, milliseconds each).
CLI_CASES = [
    "unknown-top", "unknown-section", "unknown-vehicle", "unknown-rotor", "unknown-simulation", "unknown-odd-key",
    "string-for-number", "bool-for-float", "list-too-short", "inertia-rows", "mass-negative", "mass-zero",
    "inertia-asymmetric", "inertia-not-positive-definite", "inertia-triangle", "speed-negative", "thrust-negative",
    "thrust-coefficient-negative", "rotor-coefficient-negative", "dt-zero", "dt-over-duration", "duration-zero",
    "nan-scalar", "inf-in-speeds", "nan-in-matrix", "nan-in-table", "nan-in-rotor-table", "times-not-increasing",
    "table-row-rotors", "times-length", "rotors-at-centre", "rotors-same-spin", "thrust-coefficients-zero",
    "toml-syntax", "garbage-bytes", "missing-file", "unknown-builtin", "unknown-preset", "set-not-a-number",
    "set-no-equals", "set-index-out-of-range", "precision-single-run",
]


def _write_case(case_id: str, root: Path) -> tuple[Path, str]:
    scenario = CASES[case_id][0]
    folder = root / case_id
    folder.mkdir()
    path = folder / "scenario.toml"
    if isinstance(scenario, bytes):
        path.write_bytes(scenario)
    elif isinstance(scenario, str):
        path.write_text(scenario)
    return folder, scenario[1] if isinstance(scenario, tuple) else str(path)


def _run_case(case_id: str, root: Path) -> tuple[subprocess.CompletedProcess, Path, str]:
    folder, arg = _write_case(case_id, root)
    out = folder / "OUT"
    proc = subprocess.run(QUADSIM + ["fly", arg, "-o", str(out), *CASES[case_id][1]], capture_output=True,
                          text=True, timeout=120, cwd=folder)
    return proc, out, arg


def _check_case(case_id: str, code: int, out_text: str, err: str, out: Path, arg: str) -> None:
    _, _, key, fragments = CASES[case_id]
    key = key.replace("{file}", arg)
    assert "Traceback" not in err + out_text
    assert code == 2, (code, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith(f"quadsim: error: {key}: "), line
    for fragment in fragments:
        assert fragment in line, (fragment, line)
    assert out_text == ""
    assert not out.exists(), "nothing may be written on bad input"


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path, str]]:
    root = tmp_path_factory.mktemp("bad_input")
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 1)) as pool:
        futures = {case_id: pool.submit(_run_case, case_id, root) for case_id in CLI_CASES}
        return {case_id: f.result() for case_id, f in futures.items()}


@pytest.mark.parametrize("case_id", CLI_CASES)
def test_bad_input_through_the_cli_exits_2_with_one_line_naming_the_key(case_id, cli_results):
    proc, out, arg = cli_results[case_id]
    _check_case(case_id, proc.returncode, proc.stdout, proc.stderr, out, arg)


@pytest.mark.parametrize("case_id", list(CASES))
def test_bad_input_exits_2_with_one_line_naming_the_key(case_id, tmp_path, capsys, monkeypatch):
    folder, arg = _write_case(case_id, tmp_path)
    monkeypatch.chdir(folder)
    out = folder / "OUT"
    with warnings.catch_warnings(record=True) as recorded:
        warnings.simplefilter("always")
        code = main(["fly", arg, "-o", str(out), *CASES[case_id][1]])
    captured = capsys.readouterr()
    _check_case(case_id, code, captured.out, captured.err, out, arg)
    assert not recorded, [str(w.message) for w in recorded]  # a warning would be a second stderr line


def test_every_case_names_a_distinct_situation():
    texts = [(repr(c[0]), tuple(c[1])) for c in CASES.values()]
    assert len(set(texts)) == len(texts)


def test_the_base_scenarios_are_valid(tmp_path, capsys):
    for i, text in enumerate((BASE, ROTORS)):
        path = tmp_path / f"s{i}.toml"
        path.write_text(text)
        assert main(["fly", str(path), "-o", str(tmp_path / f"o{i}"), "-q", "--no-figures"]) == 0
        assert json.loads((tmp_path / f"o{i}" / "summary.json").read_text())["status"] == "completed"


# ----------------------------------------------------------------------------------------------
# Property-based: random malformed scenarios never crash the CLI

def _toml_key(key: str) -> str:
    if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key):
        return key
    return _toml_string(key)


def _toml_string(text: str) -> str:
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


def to_toml(data: dict[str, Any]) -> str:
    """TOML text of a data tree: every value inline (``vehicle = {mass = 0.65, ...}``)."""
    return "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in data.items())


def _base_data() -> dict[str, Any]:
    import tomllib

    return tomllib.loads(BASE)


def _rotors_data() -> dict[str, Any]:
    import tomllib

    return tomllib.loads(ROTORS)


# Numbers chosen to reach the edges (zero, signs, extremes, nan, inf, 64-bit ints) while keeping any
# scenario that still validates short to simulate (durations stay <= 10 s at dt >= 1e-3 or are rejected).
SPECIAL_NUMBERS = [0, 0.0, -0.0, 1, -1, 2, 4, 0.5, -0.5, 1e-3, 1e-300, 5e-324, 1e300, -1e300,
                   1.7976931348623157e308, math.nan, math.inf, -math.inf, 2**63 - 1, -(2**63), 1e200]
KEY_NAMES = ["mass", "inertia", "rotors", "spin", "position", "dt", "duration", "times", "rotor_speeds",
             "hover", "preset", "layout", "vehicle", "simulation", "input", "initial", "name", "x", ""]

scalars = st.one_of(
    st.sampled_from(SPECIAL_NUMBERS),
    st.integers(-10, 10),
    st.floats(-10, 10).map(lambda x: x if abs(x) >= 1e-3 else 0.0),  # no tiny dt: runs stay short
    st.booleans(),
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=8),
    st.sampled_from(["rk4", "euler", "RK45", "NED", "ENU", "+", "x", "os4", "f450", "crazyflie2", "quaternion"]),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5),
    st.dictionaries(st.one_of(st.sampled_from(KEY_NAMES), st.text(max_size=5)), inner, max_size=3)),
    max_leaves=12)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys / indices) in a data tree, the root excluded."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else []
    for k, v in items:
        out.append(prefix + (k,))
        out.extend(_paths(v, prefix + (k,)))
    return out


def _parent(data: Any, path: tuple) -> Any:
    for part in path[:-1]:
        data = data[part]
    return data


@st.composite
def mutated_scenarios(draw) -> dict[str, Any]:
    """A valid scenario (preset/layout or explicit rotors) with 1-3 random mutations."""
    data = draw(st.sampled_from([_base_data, _rotors_data]))()
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        op = draw(st.sampled_from(["delete", "replace", "replace", "special", "special", "special", "nest",
                                   "extra", "extreme", "wrap_list"]))
        if op == "extreme":  # a valid but absurd state or command: the run diverges or hits the singularity
            which = draw(st.sampled_from(["speed", "rate", "euler"]))
            if which == "speed" and isinstance(data.get("input"), dict):
                data["input"] = {"rotor_speeds": [draw(st.sampled_from([1e150, 1e200, 1e300]))] * 4}
            elif which == "rate" and isinstance(data.get("initial"), dict):
                data["initial"]["angular_velocity"] = [0.0, draw(st.sampled_from([1e160, 1e300])), 0.0]
            elif isinstance(data.get("initial"), dict) and isinstance(data.get("simulation"), dict):
                data["simulation"]["attitude_model"] = "euler"
                data["initial"]["attitude"] = [0.0, draw(st.sampled_from([1.5707963, -1.5707963])), 0.0]
            continue
        if op == "extra":  # a random extra key in a random table
            tables = [()] + [p for p in paths if isinstance(_get(data, p), dict)]
            where = _get(data, draw(st.sampled_from(tables)))
            where[draw(st.one_of(st.sampled_from(KEY_NAMES), st.text(max_size=6)))] = draw(values)
            continue
        if not paths:
            break
        if op == "special":  # an extreme number where a number was: often still valid, exits 0 or 3
            numeric = [p for p in paths if type(_get(data, p)) in (int, float)]
            paths = numeric or paths
        path = draw(st.sampled_from(paths))
        parent, last = _parent(data, path), path[-1]
        if op == "delete":
            del parent[last]
        elif op == "replace":
            parent[last] = draw(values)
        elif op == "special":
            parent[last] = draw(st.sampled_from(SPECIAL_NUMBERS))
        elif op == "nest":
            parent[last] = {draw(st.sampled_from(KEY_NAMES)): parent[last]}
        else:
            parent[last] = [parent[last]] * draw(st.integers(0, 4))
    return data


def _get(data: Any, path: tuple) -> Any:
    for part in path:
        data = data[part]
    return data


@st.composite
def scenario_files(draw) -> bytes:
    """Bytes of a scenario file: a mutated data tree, or the valid text damaged at the byte level."""
    if draw(st.integers(0, 4)) > 0:
        return to_toml(draw(mutated_scenarios())).encode()
    raw = bytearray(draw(st.sampled_from([BASE, ROTORS])).encode())
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(raw)))
        op = draw(st.sampled_from(["insert", "delete", "truncate"]))
        if op == "insert":
            raw[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del raw[i:i + draw(st.integers(1, 20))]
        else:
            del raw[i:]
    return bytes(raw)


def _check_outcome(code: int, out: str, err: str, out_dir: Path, recorded: list) -> None:
    assert "Traceback" not in out + err
    assert code in (0, 2, 3), (code, err)
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("quadsim: error: "), err
        assert not out_dir.exists()
        assert out == ""
        assert not recorded, [str(w.message) for w in recorded]  # a warning would be a second stderr line
    else:
        status = json.loads((out_dir / "summary.json").read_text())["status"]
        assert status == ("completed" if code == 0 else status)
        assert (code == 0) == (status == "completed") and status in ("completed", "diverged", "singular")


@settings(max_examples=200, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                 HealthCheck.data_too_large, HealthCheck.filter_too_much])
@given(blob=scenario_files())
def test_random_malformed_scenarios_never_crash_the_cli(blob, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.toml"
        path.write_bytes(blob)
        out_dir = Path(tmp) / "OUT"
        capsys.readouterr()
        with warnings.catch_warnings(record=True) as recorded:
            warnings.simplefilter("always")
            code = main(["fly", str(path), "-o", str(out_dir), "-q", "--no-figures"])
        captured = capsys.readouterr()
        _check_outcome(code, captured.out, captured.err, out_dir, recorded if code == 2 else [])


@settings(max_examples=4, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                 HealthCheck.data_too_large, HealthCheck.filter_too_much])
@given(blob=scenario_files())
def test_random_malformed_scenarios_through_the_real_cli(blob):
    """A few of the random files through the console script (the real stderr, warnings included)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.toml"
        path.write_bytes(blob)
        out_dir = Path(tmp) / "OUT"
        proc = subprocess.run(QUADSIM + ["fly", str(path), "-o", str(out_dir), "-q", "--no-figures"],
                              capture_output=True, text=True, timeout=120)
        _check_outcome(proc.returncode, proc.stdout, proc.stderr, out_dir, [])


@pytest.mark.parametrize("blob", [
    b"", b"\xff\xfe\x00\x00", b"[[[[", b"vehicle = [" * 2000, b"a = " + b"[" * 5000 + b"]" * 5000,
    b"[vehicle]\nmass = 1e999\n", b"[vehicle]\nmass = 0x\n", "[vehicle]\nmass = \"\u00e9\u4e2d\"\n".encode(),
], ids=["empty", "bom-garbage", "brackets", "deep-open", "deep-array", "float-overflow", "bad-hex", "unicode"])
def test_pathological_files_through_the_real_cli(blob, tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_bytes(blob)
    out_dir = tmp_path / "OUT"
    proc = subprocess.run(QUADSIM + ["fly", str(path), "-o", str(out_dir)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    _check_outcome(proc.returncode, proc.stdout, proc.stderr, out_dir, [])


override_keys = st.one_of(
    st.sampled_from(["vehicle.mass", "vehicle.inertia[1]", "vehicle.inertia[7]", "initial.position[0]",
                     "simulation.dt", "simulation.duration", "input.rotor_speeds[3]", "vehicle.rotors[0].spin",
                     "vehicle.preset", "vehicle", "name", "name.x", "x.y.z", "a[0]", "simulation.rtol"]),
    st.text(max_size=12),
)
override_values = st.one_of(
    st.sampled_from(["abc", "nan", "inf", "-1", "0", "1e300", "[1, 2]", "{a = 1}", '"os5"', '"euler"', "true",
                     "[", "", "=", "0.5", "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]"]),
    st.text(max_size=12),
)


@settings(max_examples=100, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(items=st.lists(st.one_of(st.tuples(override_keys, override_values).map(lambda kv: f"{kv[0]}={kv[1]}"),
                                st.text(max_size=10)), min_size=1, max_size=3))
def test_random_set_overrides_never_crash_the_cli(items, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.toml"
        path.write_text(BASE)
        out_dir = Path(tmp) / "OUT"
        argv = ["fly", str(path), "-o", str(out_dir), "-q", "--no-figures"]
        for item in items:
            argv += ["--set", item]
        capsys.readouterr()
        with warnings.catch_warnings(record=True) as recorded:
            warnings.simplefilter("always")
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse: an item that looks like an option ("-x")
                code = exc.code
        captured = capsys.readouterr()
        if code == 2 and not out_dir.exists() and captured.err.startswith("quadsim: error: ") \
                and "see 'quadsim" in captured.err:
            assert len(captured.err.splitlines()) == 1
            return
        _check_outcome(code, captured.out, captured.err, out_dir, recorded if code == 2 else [])
