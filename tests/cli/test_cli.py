"""The ``quadsim`` command line: exit codes and run status (0 completed, 2 bad input, 3 stopped early).

A run whose state becomes non-finite stops, keeps the rows computed so far and writes summary.json
with ``"status": "diverged"`` and a reason giving the time; the Euler form through pitch 90 deg stops
with ``"status": "singular"``; both exit 3. A completed run exits 0 with ``"status": "completed"``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadsim.cli import main
from quadsim.io.errors import ScenarioError
from quadsim.io.scenario import load_scenario

_SCRIPT = Path(sys.executable).with_name("quadsim")
QUADSIM = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "quadsim.cli"]

HOVERISH = '''name = "hoverish"
[vehicle]
preset = "os4"
[input]
rotor_speeds = [220, 220, 220, 220]
[simulation]
duration = 0.2
dt = 0.001
'''

ABSURD = '''name = "absurd"
[vehicle]
preset = "os4"
[input]
rotor_speeds = [1e200, 1e200, 1e200, 1e200]   # rad/s: omega^2 overflows to inf
[simulation]
duration = 0.2
dt = 0.001
'''


def _fly(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(QUADSIM + ["fly", *args], capture_output=True, text=True, timeout=300, cwd=cwd)


def _rows(out: Path) -> np.ndarray:
    return np.atleast_2d(np.genfromtxt(out / "trajectory.csv", delimiter=",", skip_header=1))


def test_completed_run_exits_0_with_status_completed(tmp_path):
    path = tmp_path / "hoverish.toml"
    path.write_text(HOVERISH)
    out = tmp_path / "OUT"
    proc = _fly([str(path), "-o", str(out), "--no-figures"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["final_time"] == pytest.approx(0.2)
    assert len(_rows(out)) == 201
    assert proc.stdout.startswith("completed: t = 0.2 s")


def test_non_finite_state_stops_keeps_rows_and_exits_3_diverged(tmp_path):
    path = tmp_path / "absurd.toml"
    path.write_text(ABSURD)
    out = tmp_path / "OUT"
    proc = _fly([str(path), "-o", str(out), "--no-figures", "-q"], tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "diverged"
    assert "non-finite" in summary["reason"] and "t = 0.001 s" in summary["reason"]
    rows = _rows(out)
    assert 1 <= len(rows) < 201  # the rows computed so far, not the whole grid
    assert np.all(np.isfinite(rows[:, :20]))  # kept rows hold finite states (omega columns show the command)
    assert summary["rows"] == len(rows)
    assert (out / "trajectory.parquet").exists()
    err = proc.stderr.splitlines()
    assert len(err) == 1 and err[0].startswith("quadsim: run diverged: state became non-finite at t = ")


def test_euler_form_through_pitch_90_exits_3_singular(tmp_path):
    out = tmp_path / "OUT"
    proc = _fly(["flip", "--set", 'simulation.attitude_model="euler"', "-o", str(out), "--no-figures", "-q"],
                tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "singular"
    assert summary["attitude_model"] == "euler"
    assert "Euler-angle singularity at t = " in summary["reason"] and "quaternion" in summary["reason"]
    rows = _rows(out)
    assert 1 < len(rows) < 3001
    assert summary["final_time"] < 1.5
    assert abs(summary["final_state"]["pitch"]) == pytest.approx(np.pi / 2, abs=0.01)
    assert "quadsim: run singular:" in proc.stderr


def test_the_quaternion_form_flies_the_flip_to_the_end(tmp_path, capsys):
    out = tmp_path / "OUT"
    assert main(["fly", "flip", "-o", str(out), "--no-figures", "-q"]) == 0
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    assert capsys.readouterr().err == ""


def test_set_overrides_reach_the_run(tmp_path, capsys):
    path = tmp_path / "hoverish.toml"
    path.write_text(HOVERISH)
    out = tmp_path / "OUT"
    code = main(["fly", str(path), "-o", str(out), "-q", "--no-figures", "--set", "vehicle.mass=0.7",
                 "--set", "simulation.duration=0.05", "--set", "simulation.duration=0.01",
                 "--set", "vehicle.inertia[2]=0.014"])  # indexes a list only the preset supplies
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["vehicle"]["mass"] == 0.7
    assert summary["scenario"]["vehicle"]["inertia"] == [7.5e-3, 7.5e-3, 0.014]
    assert summary["final_time"] == pytest.approx(0.01)  # the last override of a key wins


def test_set_can_switch_the_preset_before_indexing_it(tmp_path, capsys):
    path = tmp_path / "hoverish.toml"
    path.write_text(HOVERISH)
    s = load_scenario(path, ["vehicle.preset=f450", "vehicle.inertia[0]=0.03"])
    from quadsim.io.scenario import preset_dict

    f450 = preset_dict("f450")["inertia"]
    assert s.vehicle.inertia == [0.03, *f450[1:]]


def test_examples_lists_the_builtins(capsys):
    assert main(["examples"]) == 0
    out = capsys.readouterr().out
    assert "flip" in out and "free-fall" in out


@pytest.mark.parametrize("argv", [["fly"], ["fly", "flip", "--bogus"], ["fly", "flip", "--set"], ["nope"]])
def test_bad_command_lines_exit_2_with_one_line(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("quadsim: error: ")


def test_output_path_that_is_a_file_exits_2_and_leaves_it_alone(tmp_path, capsys):
    path = tmp_path / "hoverish.toml"
    path.write_text(HOVERISH)
    target = tmp_path / "taken"
    target.write_text("keep me")
    assert main(["fly", str(path), "-o", str(target), "-q"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "-o" in err
    assert target.read_text() == "keep me"


def test_bad_input_never_creates_the_default_output_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "bad.toml"
    path.write_text(HOVERISH.replace("duration = 0.2", "duration = -0.2"))
    assert main(["fly", str(path)]) == 2
    assert "simulation.duration: must be > 0 s, got -0.2" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_library_errors_carry_the_key_and_reason():
    with pytest.raises(ScenarioError) as exc:
        load_scenario({"vehicle": {"preset": "os4", "mass": -1.0}, "input": {"hover": True},
                       "simulation": {"duration": 1.0}})
    assert exc.value.key == "vehicle.mass"
    assert exc.value.reason == "must be > 0 kg, got -1"
    assert str(exc.value) == "vehicle.mass: must be > 0 kg, got -1"


def test_scenario_error_is_always_one_line():
    err = ScenarioError('vehicle."a\nb"', "got 'x\ny'\r\t\x00")
    assert "\n" not in str(err) and "\r" not in str(err) and "\x00" not in str(err)
    assert str(err) == "vehicle.\"a\\nb\": got 'x\\ny'\\r\\t\\u0000"


def test_preset_keys_are_overridden_by_the_file():
    s = load_scenario({"vehicle": {"preset": "os4", "mass": 0.8}, "input": {"hover": True},
                       "simulation": {"duration": 0.1}})
    assert s.vehicle.mass == 0.8 and s.vehicle.layout == "+"


def test_hover_on_a_geometry_that_cannot_hover_is_bad_input(tmp_path, capsys):
    """Rotors that need negative speed^2 to hover: exit 2 at allocation time, nothing written."""
    text = '''[vehicle]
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
position = [0.46, 0, 0]
spin = 1
[[vehicle.rotors]]
position = [0, -0.23, 0]
spin = -1
[input]
hover = true
[simulation]
duration = 0.01
'''
    path = tmp_path / "lopsided.toml"
    path.write_text(text)
    out = tmp_path / "OUT"
    assert main(["fly", str(path), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [err.strip()] and err.startswith("quadsim: error: input.hover: ")
    assert not out.exists()


def test_every_subcommand_has_a_handler_and_python_m_runs_the_same_command():
    from quadsim._version import __version__
    from quadsim.cli import build_parser

    parser = build_parser()
    names = next(a for a in parser._actions if a.dest == "command").choices
    assert list(names) == ["fly", "examples", "report", "view", "equations", "trim", "linearize", "sweep",
                           "compare", "bench", "identify", "validate"]
    for name, sub in names.items():
        assert callable(sub.get_default("handler")), name
    proc = subprocess.run([sys.executable, "-m", "quadsim.cli", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == f"quadsim {__version__}"


def test_nothing_below_the_cli_imports_it():
    """The CLI is the top layer: no module outside quadsim/cli/ imports quadsim.cli."""
    import ast

    import quadsim

    root = Path(quadsim.__file__).parent
    offenders = []
    for path in sorted(root.rglob("*.py")):
        if (root / "cli") in path.parents:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{path.relative_to(root)}: {n}" for n in names if n == "quadsim.cli" or n.startswith("quadsim.cli.")]
    assert len(list(root.rglob("*.py"))) > 50 and offenders == []


def test_an_interrupt_wrapped_by_library_code_counts_as_an_interrupt():
    """Python 3.11 wraps an exception raised in ``__set_name__`` (matplotlib's import) in a RuntimeError."""
    from quadsim.cli import interrupted

    class Boom:
        def __set_name__(self, owner, name):
            raise KeyboardInterrupt

    with pytest.raises(BaseException) as info:
        type("Owner", (), {"attr": Boom()})
    assert interrupted(info.value)
    assert not interrupted(RuntimeError("plain"))
