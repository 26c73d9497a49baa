"""Inputs that would cost without bound, or end in an internal error, are refused with one line.

Class 4 and 5 of issue 15 on the scenario side: a run's memory is estimated before it starts and
refused above the documented limit; non-regular or huge input files (scenario, CSV reference) are
refused before they are read; list and string sizes are capped; tolerances the adaptive solvers
cannot meet are refused, and an adaptive run that spends its evaluation budget stops as
``diverged``; an empty CSV reference and oversized integer literals get a clear message.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from quadsim.io.errors import ScenarioError
from quadsim.io.limits import MAX_NAME, MAX_ROTORS, MAX_WAYPOINTS, MEMORY_ENV, memory_limit, run_size
from quadsim.io.scenario import load_scenario

SRC = Path(__file__).resolve().parents[2] / "src"


def quadsim_cli(*args: str, cwd: Path, env: dict | None = None, timeout: float = 120):
    """The real ``quadsim`` console entry in a subprocess (this checkout's sources first)."""
    full = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}", **(env or {})}
    return subprocess.run([sys.executable, "-m", "quadsim.cli", *args], cwd=cwd, env=full, capture_output=True,
                          text=True, timeout=timeout)


def one_error_line(proc, *words: str) -> str:
    """The stderr of a refused command: exit 2, one ``quadsim: error:`` line holding ``words``."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("quadsim: error: "), proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def refused(source, overrides=(), key: str | None = None) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_scenario(source, list(overrides))
    if key is not None:
        assert info.value.key == key, str(info.value)
    return info.value


# ----------------------------------------------------------------------------------------------
# The size of a run


def test_a_long_flight_is_refused_before_it_starts_naming_the_keys_and_the_estimate():
    # 1e7 steps: below the old step cap (5e7), but about 6 GiB: it used to die of memory later
    err = refused("p000-hover", ["simulation.duration=10000"], key="simulation.duration")
    assert "simulation.dt" in err.reason and "GiB of memory" in err.reason and "limit of 4 GiB" in err.reason
    assert MEMORY_ENV in err.reason


def test_the_limit_follows_the_environment_variable(monkeypatch):
    monkeypatch.setenv(MEMORY_ENV, "0.01")
    assert memory_limit() == int(0.01 * 2**30)
    refused("p000-hover", ["simulation.duration=100"], key="simulation.duration")
    monkeypatch.setenv(MEMORY_ENV, "lots")
    refused("p000-hover", [], key=MEMORY_ENV)
    monkeypatch.setenv(MEMORY_ENV, "16")
    assert load_scenario("p000-hover", ["simulation.duration=10000"]).simulation.duration == 10000


def test_the_estimate_counts_rows_columns_closed_loop_and_sensors():
    open_loop = run_size(load_scenario("p000-hover"))
    assert (open_loop.rows, open_loop.columns) == (10001, 24)
    closed = run_size(load_scenario("figure8-geometric"))
    assert closed.columns == 28 and closed.memory / closed.rows > open_loop.memory / open_loop.rows
    imu = run_size(load_scenario("imu-rest"))
    plain = run_size(load_scenario("imu-rest", ["sensors.imu.rate_hz=1"]))
    assert imu.memory > plain.memory and imu.files > plain.files


#: In a child: warm up (imports, compilation), then the peak memory of one long run above the memory
#: in use just before it [MiB] (``ru_maxrss`` is a high-water mark in KiB on Linux; statm in pages).
_MEASURE = """
import os, sys
from quadsim.cli import main

def rss():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

def peak():
    line = next(l for l in open("/proc/self/status") if l.startswith("VmHWM:"))
    return int(line.split()[1]) / 1024

args = ["fly", "p000-hover", "-q", "--no-figures", "--set"]
assert main([*args, "simulation.duration=1", "-o", "warm"]) == 0  # compiles (on an empty cache: a large peak)
with open("/proc/self/clear_refs", "w") as f:  # reset the peak resident set size (VmHWM) to now
    f.write("5")
before = rss()
assert main([*args, f"simulation.duration={sys.argv[1]}", "-o", "big"]) == 0
print(peak() - before)
"""


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="reads Linux's /proc/self/statm")
def test_a_real_run_stays_within_its_announced_memory(tmp_path):
    duration = 300.0  # 3e5 rows: large against the interpreter's own ~300 MiB, small for CI
    estimate = run_size(load_scenario("p000-hover", [f"simulation.duration={duration}"])).memory / 2**20
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.run([sys.executable, "-c", _MEASURE, str(duration)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    used = float(proc.stdout.split()[-1])  # measured 161 MiB against an estimate of 195 MiB
    assert used <= estimate, (used, estimate)
    assert estimate <= 3 * used, (used, estimate)  # and the estimate is not a wild overstatement


# ----------------------------------------------------------------------------------------------
# Input files: regular files only, of bounded size


@pytest.fixture
def odd_inputs(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    return {"FIFO": fifo, "device": Path("/dev/zero"), "folder": folder}


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
@pytest.mark.parametrize("kind", ["FIFO", "device", "folder"])
def test_a_non_regular_scenario_file_is_refused_without_reading_it(kind, odd_inputs, tmp_path):
    proc = quadsim_cli("fly", str(odd_inputs[kind]), "-q", "--no-figures", cwd=tmp_path, timeout=60)
    one_error_line(proc, "not a regular file", {"FIFO": "a FIFO", "device": "a device", "folder": "a folder"}[kind])


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
@pytest.mark.parametrize("kind", ["FIFO", "device", "folder"])
def test_a_non_regular_csv_reference_is_refused_without_reading_it(kind, odd_inputs, tmp_path):
    proc = quadsim_cli("fly", "csv-geometric", "-q", "--no-figures", "-o", "out",
                       "--set", f'reference.file="{odd_inputs[kind]}"', cwd=tmp_path, timeout=60)
    one_error_line(proc, "reference.file", "not a regular file")


def test_a_huge_scenario_file_is_refused_not_read(tmp_path):
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:  # sparse: 1 GiB that costs no disk
        f.truncate(2**30)
    err = refused(big, key=str(big))
    assert "larger than" in err.reason


def test_a_huge_csv_reference_is_refused_not_read(tmp_path):
    big = tmp_path / "big.csv"
    with open(big, "wb") as f:
        f.truncate(2**31)
    with pytest.raises(ScenarioError) as info:
        from quadsim import simulate

        simulate("csv-geometric", overrides=[f'reference.file="{big}"'])
    assert info.value.key == "reference.file" and "larger than" in info.value.reason


# ----------------------------------------------------------------------------------------------
# Lists and strings


def _rotor_ring(n: int) -> list[dict]:
    import math

    return [{"position": [0.2 * math.cos(2 * math.pi * i / n), 0.2 * math.sin(2 * math.pi * i / n), 0.0],
             "spin": 1 if i % 2 else -1} for i in range(n)]


def _rotor_scenario(n: int) -> dict:
    return {"vehicle": {"mass": 1.0, "inertia": [0.01, 0.01, 0.02], "thrust_coefficient": 1e-5,
                        "torque_coefficient": 1e-7, "rotors": _rotor_ring(n)},
            "input": {"hover": True}, "simulation": {"duration": 0.01}}


def test_rotor_lists_are_capped():
    assert load_scenario(_rotor_scenario(MAX_ROTORS)).n_rotors == MAX_ROTORS
    err = refused(_rotor_scenario(MAX_ROTORS + 1), key="vehicle.rotors")
    assert f"at most {MAX_ROTORS}" in err.reason


def test_a_huge_rotor_list_is_refused_quickly(tmp_path):
    import time

    rows = "\n".join(f"[[vehicle.rotors]]\nposition = [{i * 1e-3}, 0.1, 0.0]\nspin = 1" for i in range(100_000))
    path = tmp_path / "rotors.toml"
    path.write_text('[vehicle]\nmass = 1.0\ninertia = [0.01, 0.01, 0.02]\nthrust_coefficient = 1e-5\n'
                    'torque_coefficient = 1e-7\n[input]\nhover = true\n[simulation]\nduration = 1.0\n' + rows)
    start = time.perf_counter()
    assert f"at most {MAX_ROTORS}" in refused(path, key="vehicle.rotors").reason
    assert time.perf_counter() - start < 30


def test_names_and_descriptions_are_capped():
    err = refused("p000-hover", [f'name="{"n" * (MAX_NAME + 1)}"'], key="name")
    assert f"at most {MAX_NAME} characters" in err.reason
    refused("p000-hover", [f'description="{"d" * 1000}"'], key="description")
    assert load_scenario("p000-hover", [f'name="{"n" * MAX_NAME}"']).name == "n" * MAX_NAME


def test_minimum_snap_waypoints_are_capped():
    points = ", ".join(f"[{i}.0, 0.0, -1.0]" for i in range(MAX_WAYPOINTS + 1))
    err = refused("waypoints-geometric", [f"reference.positions=[{points}]", "reference.yaws_deg=[]"],
                  key="reference.positions")
    assert str(MAX_WAYPOINTS) in err.reason


def test_command_tables_are_capped():
    times = ", ".join(str(i * 1e-3) for i in range(100_001))
    assert "at most 100000" in refused("p000-hover", [f"input.times=[{times}]"], key="input.times").reason


# ----------------------------------------------------------------------------------------------
# Tolerances and the evaluation budget of the adaptive solvers


@pytest.mark.parametrize("key,value", [("rtol", "1e-16"), ("rtol", "1e-15"), ("atol", "1e-300"), ("atol", "1e-20")])
def test_tolerances_the_solvers_cannot_meet_are_refused(key, value):
    err = refused("motors-step", ['simulation.integrator="DOP853"', f"simulation.{key}={value}"],
                  key=f"simulation.{key}")
    assert err.reason.startswith("must be >=")


def test_the_tightest_accepted_tolerances_finish(recwarn):
    from quadsim import simulate
    from quadsim.io.schema import ATOL_MIN, RTOL_MIN

    # the case that ended in "internal error" (rtol 1e-16, atol 1e-300): now at the bounds
    result = simulate("motors-step", overrides=['simulation.integrator="DOP853"', f"simulation.rtol={RTOL_MIN!r}",
                                                f"simulation.atol={ATOL_MIN!r}", "simulation.duration=0.2"])
    assert result.completed
    assert not [w for w in recwarn if "rtol" in str(w.message)]  # SciPy does not clamp it with a warning


@pytest.mark.parametrize("method", ["RK45", "DOP853", "LSODA"])
def test_an_adaptive_run_that_spends_its_budget_stops_as_diverged_with_its_rows(method, monkeypatch):
    from quadsim import simulate
    from quadsim.integrate import adaptive

    monkeypatch.setattr(adaptive, "EVALS_MIN", 300)
    monkeypatch.setattr(adaptive, "EVALS_PER_ROW", 0)
    result = simulate("flip", overrides=[f'simulation.integrator="{method}"', "simulation.rtol=1e-12",
                                         "simulation.atol=1e-14"])
    assert result.status.label == "diverged"
    assert "budget" in result.reason and "simulation.rtol" in result.reason
    assert 1 <= result.data.shape[0] < 1501
    assert (result.t[-1] < 1.5) and all(abs(result["qw"]) <= 1.0 + 1e-12)


def test_the_budget_leaves_ordinary_runs_alone():
    from quadsim import simulate

    result = simulate("flip", overrides=['simulation.integrator="DOP853"', "simulation.rtol=1e-13",
                                         "simulation.atol=1e-14"])
    assert result.completed and result.data.shape[0] == 3001


# ----------------------------------------------------------------------------------------------
# Empty CSV references and oversized integers


@pytest.mark.parametrize("text,words", [("", "empty"), ("\n\n", "empty"), ("t,x,y,z\n", "no rows"),
                                        ("t,x,y\n0,0,0\n", "missing column")])
def test_an_empty_csv_reference_is_one_clear_error(text, words, tmp_path):
    from quadsim import simulate

    path = tmp_path / "ref.csv"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no genfromtxt warning on stderr
        with pytest.raises(ScenarioError) as info:
            simulate("csv-geometric", overrides=[f'reference.file="{path}"'])
    assert info.value.key == "reference.file" and words in info.value.reason


def test_an_empty_csv_reference_through_the_cli(tmp_path):
    (tmp_path / "ref.csv").write_text("")
    proc = quadsim_cli("fly", "csv-geometric", "-q", "--no-figures", "-o", "out",
                       "--set", f'reference.file="{tmp_path / "ref.csv"}"', cwd=tmp_path)
    one_error_line(proc, "reference.file", "empty")


def test_an_integer_too_large_for_a_float_is_named(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(f'[vehicle]\npreset = "f450"\nmass = {10**400}\n[input]\nhover = true\n'
                    "[simulation]\nduration = 1.0\n")
    err = refused(path, key="vehicle.mass")
    assert "too large for a float" in err.reason


def test_an_integer_literal_beyond_pythons_digit_limit_is_invalid_toml(tmp_path):
    path = tmp_path / "huge.toml"
    path.write_text(f'[vehicle]\npreset = "f450"\nmass = {"9" * 5000}\n[input]\nhover = true\n'
                    "[simulation]\nduration = 1.0\n")
    err = refused(path, key=str(path))
    assert "invalid TOML" in err.reason and "digits" in err.reason
    refused("p000-hover", [f"vehicle.mass={'9' * 5000}"], key="vehicle.mass")
    refused("p000-hover", [f"initial.attitude[{'9' * 5000}]=1.0"])


# ----------------------------------------------------------------------------------------------
# The reader every input file goes through (scenarios, CSV references, presets)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_read_input_bytes_refuses_what_is_not_a_bounded_regular_file(tmp_path):
    from quadsim._inputs import InputFileError, read_input_bytes

    os.mkfifo(tmp_path / "fifo")  # no writer: an ordinary open would block forever
    for path, words in ((tmp_path / "fifo", "a FIFO"), (tmp_path, "a folder"), (Path("/dev/zero"), "a device")):
        with pytest.raises(InputFileError, match=words):
            read_input_bytes(path)
    (tmp_path / "f.toml").write_bytes(b"x" * 100)
    assert read_input_bytes(tmp_path / "f.toml", limit=100) == b"x" * 100
    with pytest.raises(InputFileError, match="larger than"):
        read_input_bytes(tmp_path / "f.toml", limit=99)
    with pytest.raises(FileNotFoundError):
        read_input_bytes(tmp_path / "missing.toml")


def test_presets_are_read_through_the_bounded_reader(monkeypatch):
    from quadsim.io import scenario

    seen = []
    real = scenario.read_input_bytes
    monkeypatch.setattr(scenario, "read_input_bytes", lambda path, limit: seen.append((path, limit)) or real(path, limit))
    assert scenario.preset_dict("f450")["mass"] > 0
    assert seen and seen[0][0].name == "f450.toml" and seen[0][1] == scenario.MAX_SCENARIO_BYTES
