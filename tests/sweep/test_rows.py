"""Rows without a cluster: batch rows agree with single runs, every failure is a row with its
reason, closed-loop rows carry the metrics, and each row is reproduced by ``quadsim fly``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadsim.sweep import SweepTask, load_sweep, prepare, run_group, run_task
from quadsim.sweep.montecarlo import FINAL_COLUMNS, Run, batch_key
from quadsim.sweep.spec import fly_command

from .conftest import CF2_MASS_VARY, write_sweep

#: The batch kernel and the single-run kernel order a few operations differently (see
#: tests/test_batch.py BATCH_EQUALS_SINGLE); ``exact = true`` sweeps take the single-run path.
BATCH_VS_FLY_RTOL = 1e-12
BATCH_VS_FLY_ATOL = 1e-12


def _task(sweep, ids):
    return run_task(SweepTask(task_id=0, sweep=sweep, run_ids=tuple(ids)))


def _fly_final(cmd, tmp_path):
    from quadsim.cli import main

    out = tmp_path / "fly"
    assert main([*cmd[1:], "-o", str(out), "-q", "--no-figures"]) in (0, 3)
    summary = json.loads((out / "summary.json").read_text())
    return summary


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return load_sweep(write_sweep(tmp_path_factory.mktemp("small"), n_draws=100))


def test_invalid_runs_are_rows_with_the_reason(small):
    rows = _task(small, range(small.n_total)).rows
    assert [r["run_id"] for r in rows] == list(range(200))
    invalid = [r for r in rows if r["status"] == "invalid"]
    assert invalid, "mass ~ N(0.6, 0.3) gives some masses <= 0 in 200 draws"
    for r in invalid:
        assert r["vehicle.mass"] <= 0 and r["reason"].startswith("vehicle.mass: must be > 0")
        assert all(r[c] is None for c in FINAL_COLUMNS)
    ok = [r for r in rows if r["status"] == "completed"]
    assert len(ok) + len(invalid) == 200 and all(r["final_t"] == 1.0 for r in ok)


def test_batch_rows_agree_with_single_runs_and_exact_rows_are_identical(small):
    runs = [p for p in (prepare(small, i) for i in range(small.n_total)) if isinstance(p, Run)]
    assert len({batch_key(r) for r in runs}) == 1
    batch = run_group(runs)
    exact = run_group(runs, exact=True)
    for b, e in zip(batch, exact):
        assert b["status"] == e["status"] == "completed"
        for c in FINAL_COLUMNS:
            assert b[c] == pytest.approx(e[c], rel=BATCH_VS_FLY_RTOL, abs=BATCH_VS_FLY_ATOL)
    # grouping does not change a row: the same run alone or in another batch gives the same bits
    assert run_group(runs[3:5]) == batch[3:5]


def test_rows_are_reproduced_by_quadsim_fly(small, tmp_path):
    text = open(small.source).read().replace("seed = 7\n", "seed = 7\nexact = true\n")
    exact = load_sweep(write_sweep(tmp_path / "exact", text=text))
    assert exact.spec.exact and exact.hash() != small.hash()
    for sweep, ids, same in ((exact, (0, 101, 199), True), (small, (1, 142), False)):
        rows = {r["run_id"]: r for r in _task(sweep, ids).rows}
        for i in ids:
            row = rows[i]
            if row["status"] != "completed":
                continue
            values = {k: row[k] for k in sweep.varied_keys}
            cmd = fly_command(sweep, values, row["seed"])
            assert cmd[-2:] == ["--set", f"seed={row['seed']}"]
            final = _fly_final(cmd, tmp_path / str(i))["final_state"]
            for c in FINAL_COLUMNS:
                if same:
                    assert row[c] == final[c[len("final_"):]], (i, c)  # bit for bit
                else:
                    assert row[c] == pytest.approx(final[c[len("final_"):]], rel=BATCH_VS_FLY_RTOL,
                                                   abs=BATCH_VS_FLY_ATOL)


def test_diverged_error_and_unbatchable_runs(tmp_path, monkeypatch):
    text = """base = "base.toml"
[set]
"simulation.duration" = 0.2
[[grid]]
key = "input.rotor_speeds"
values = [[500.0, 500.0, 500.0, 500.0], [1e200, 1e200, 1e200, 1e200], [500.0, 500.0, 500.0, 500.0]]
group = "pair"
[[grid]]
key = "simulation.integrator"
values = ["rk4", "rk4", "RK45"]
group = "pair"
"""
    path = write_sweep(tmp_path, text=text)
    base = (tmp_path / "base.toml").read_text().replace("hover = true", "rotor_speeds = [400.0, 400.0, 400.0, 400.0]")
    (tmp_path / "base.toml").write_text(base)
    sweep = load_sweep(path)
    rows = _task(sweep, range(3)).rows
    assert [r["status"] for r in rows] == ["completed", "diverged", "completed"]
    bad = rows[1]
    assert "state became non-finite at t =" in bad["reason"] and bad["final_t"] == 0.0  # the last good state: t = 0
    single = run_group([prepare(sweep, 1)], exact=True)[0]  # the single-run path agrees on where it stopped
    assert single["status"] == "diverged" and single["reason"] == bad["reason"] and single["final_t"] == bad["final_t"]

    import quadsim.run

    def boom(scenario, progress=None):
        raise RuntimeError("simulated crash")

    monkeypatch.setattr(quadsim.run, "simulate", boom)
    rows = _task(sweep, range(3)).rows  # RK45 is not batchable: it takes the single-run path, which crashes
    assert [r["status"] for r in rows] == ["completed", "diverged", "error"], [r["reason"] for r in rows]
    assert rows[2]["reason"] == "RuntimeError: simulated crash" and rows[2]["final_x"] is None


def test_closed_loop_rows_carry_the_metrics(tmp_path):
    text = """base = "step-pid"
seed = 1
n_runs = 3
[set]
"simulation.duration" = 1.0
""" + CF2_MASS_VARY
    sweep = load_sweep(write_sweep(tmp_path, text=text))
    assert sweep.closed_loop
    rows = _task(sweep, range(3)).rows
    for r in rows:
        assert r["status"] == "completed", r["reason"]
        assert np.isfinite(r["rms_position_error"]) and "limits_violated" in r


def test_fly_commands_are_shell_quoted_and_reproduce_the_row_through_bash(tmp_path):
    import os
    import shlex
    import subprocess
    import sys

    from quadsim.sweep import fly_command_line, fly_template, run_values

    text = """base = "base.toml"
seed = 2
exact = true
[set]
"description" = "$(touch PWNED) it's `touch PWNED2` \\"q\\" ; echo"
"simulation.duration" = 0.2
[[grid]]
key = "initial.position"
values = [[0.0, 0.0, -10.0], [1.0, 0.5, -12.0]]
"""
    sweep = load_sweep(write_sweep(tmp_path / "s", text=text))
    work = tmp_path / "work"
    work.mkdir()

    def through_bash(line):  # the argv a POSIX shell gives the pasted line
        proc = subprocess.run(["bash", "-c", f"printf '%s\\n' {line}"], cwd=work, capture_output=True, text=True,
                              check=True)
        return proc.stdout.splitlines()

    template = fly_template(sweep)
    expected = ["quadsim", "fly", sweep.base_ref, "--set", 'description="$(touch PWNED) it\'s `touch PWNED2` '
                '\\"q\\" ; echo"', "--set", "simulation.duration=0.2", "--set", "initial.position={initial.position}",
                "--set", "seed={seed}"]
    assert shlex.split(template) == expected and through_bash(template) == expected
    seed, values = run_values(sweep, 1)
    cmd = fly_command(sweep, values, seed)
    line = fly_command_line(sweep, values, seed)
    assert "initial.position=[1.0, 0.5, -12.0]" in cmd
    assert shlex.split(line) == cmd and through_bash(line) == cmd
    row = _task(sweep, [1]).rows[0]
    assert row["status"] == "completed", row["reason"]
    path = os.pathsep.join(os.path.abspath(p) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p)
    env = dict(os.environ, PATH=f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ['PATH']}", PYTHONPATH=path)
    fly = subprocess.run(["bash", "-c", f"{line} -o fly -q --no-figures"], cwd=work, env=env, capture_output=True,
                         text=True, timeout=300)
    assert fly.returncode == 0, fly.stderr
    assert not (work / "PWNED").exists() and not (work / "PWNED2").exists(), "nothing in a value ran"
    final = json.loads((work / "fly" / "summary.json").read_text())["final_state"]
    assert all(row[c] == final[c[len("final_"):]] for c in FINAL_COLUMNS)  # exact sweep: bit for bit


def test_float32_rows_are_reproduced_by_quadsim_fly_bit_for_bit(small, tmp_path):
    # GIVEN the small open-loop sweep in float32 (its rows come from the float32 batch)
    text = open(small.source).read().replace("[set]\n", '[set]\n"simulation.precision" = "float32"\n')
    sweep = load_sweep(write_sweep(tmp_path / "f32", text=text))
    ids = (0, 101, 142)
    rows = {r["run_id"]: r for r in _task(sweep, ids).rows}
    flown = 0
    for i in ids:
        row = rows[i]
        if row["status"] != "completed":
            continue
        # WHEN the row's own `quadsim fly` command flies it (a single float32 run: the batch of one)
        cmd = fly_command(sweep, {k: row[k] for k in sweep.varied_keys}, row["seed"])
        summary = _fly_final(cmd, tmp_path / str(i))
        # THEN it gives the row's final state to the bit, and it did compute in float32
        final = summary["final_state"]
        for c in FINAL_COLUMNS:
            assert row[c] == final[c[len("final_"):]], (i, c)
        flown += 1
    assert flown >= 2
    f64 = {r["run_id"]: r for r in _task(small, ids).rows}
    assert any(rows[i]["final_x"] != f64[i]["final_x"] for i in ids if rows[i]["status"] == "completed")
