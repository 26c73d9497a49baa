"""Closed-loop sweeps on the logged batch: rows equal the single path's to the bit (every metric,
status, reason and final state), failures are rows, runs are grouped by structure, and a row is
reproduced by ``quadsim fly BASE --set ...``."""

from __future__ import annotations

import json
import math

import pytest

from quadsim.sweep import load_sweep, prepare
from quadsim.sweep.montecarlo import FINAL_COLUMNS, Run, _run_closed_batch, _run_single, closed_groups, run_group
from quadsim.sweep.spec import fly_command

from .conftest import CF2_MASS_VARY, write_sweep

#: Gains, mass, initial state and wind varied; wind 0 flies the vectorised kernel, wind 2.5 m/s the
#: effects kernel (two groups).
def _head(base: str, seed: int, n_runs: int, duration: float) -> str:
    """The first lines of a sweep file: base, seed, draws and the flight's duration [s] in ``[set]``."""
    return f'base = "{base}"\nseed = {seed}\nn_runs = {n_runs}\n[set]\n"simulation.duration" = {duration}\n'


MIXED = _head("step-pid", 3, 6, 1.5) + """"initial.attitude" = [0.0, 0.0, 0.0]
"wind.velocity" = [0.0, 0.0, 0.0]
"controller.pid.kp_pos" = [1.9, 1.9, 1.9]
[[vary]]
key = "controller.pid.kp_pos[0]"
distribution = "uniform"
low = 1.0
high = 3.0
""" + CF2_MASS_VARY + """[[vary]]
key = "initial.attitude[0]"
distribution = "normal"
mean = 0.0
std = 0.1
[[grid]]
key = "wind.velocity[0]"
values = [0.0, 2.5]
"""

#: A rotor fault (an event) on every run, lost at once in some (the vehicle falls away: diverged
#: beyond the envelope), a spin that overflows in some (non-finite: diverged at the first step),
#: masses <= 0 (invalid on load) or too heavy for the rotors (invalid on assembly). ``{faults}``:
#: the fault line or nothing (then the vectorised kernel flies the valid runs).
FAILING = _head("step-pid", 5, 16, 5.0) + """"initial.angular_velocity" = [0.0, 0.0, 0.0]
{faults}
[[vary]]
key = "vehicle.mass"
distribution = "choice"
values = [0.027, 0.030, -0.01, 0.2]
[[vary]]
key = "initial.angular_velocity[0]"
distribution = "choice"
values = [0.0, 0.0, 0.0, 1e200]
{fault_vary}
"""
FAULT = '"faults" = [{rotor = 1, time = 0.8, efficiency = 0.7}, {rotor = 3, time = 0.8, efficiency = 0.7}]'
FAULT_VARY = """[[vary]]
key = "faults[0].efficiency"
distribution = "choice"
values = [0.7, 0.0]
[[vary]]
key = "faults[1].efficiency"
distribution = "choice"
values = [0.7, 0.0]"""


def _same(a: dict, b: dict) -> bool:
    """Rows equal to the bit (nan equal to nan)."""
    if a.keys() != b.keys():
        return False
    return all(x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
               for x, y in ((a[k], b[k]) for k in a))


def _runs(sweep):
    prepared = [prepare(sweep, i) for i in range(sweep.n_total)]
    return prepared, [p for p in prepared if isinstance(p, Run)]


def _batched_rows(runs):
    """Rows through the logged batch itself (not run_group, which would hide a refusal)."""
    singles = []
    groups = closed_groups(runs, singles)
    rows = {}
    for g in groups:
        rows.update(_run_closed_batch(g))
    return rows, groups, singles


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    return load_sweep(write_sweep(tmp_path_factory.mktemp("mixed"), text=MIXED))


def test_batched_rows_equal_single_rows_to_the_bit(mixed):
    _, runs = _runs(mixed)
    assert len(runs) == 12
    rows, groups, singles = _batched_rows(runs)
    assert not singles and sorted(len(g) for g in groups) == [6, 6]  # no wind / wind: two kernels
    for run in runs:
        single = _run_single(run)
        assert single["status"] == "completed", single["reason"]
        assert "step1.x.settling_time" in single and "control_effort" in single and "limits_violated" in single
        assert _same(rows[run.run_id], single), run.run_id
    assert all(_same(a, b) for a, b in zip(run_group(runs), (rows[r.run_id] for r in runs)))  # the sweep's path
    alone = run_group(runs[4:5])[0]  # grouping does not change a row
    assert _same(alone, rows[runs[4].run_id])


def test_a_batched_row_is_reproduced_by_quadsim_fly(mixed, tmp_path):
    from quadsim.cli import main

    _, runs = _runs(mixed)
    run = runs[9]  # in the wind (effects kernel)
    row = _batched_rows([run])[0][run.run_id]
    cmd = fly_command(mixed, run.values, run.seed)
    out = tmp_path / "fly"
    assert main([*cmd[1:], "-o", str(out), "-q", "--no-figures"]) in (0, 4)
    summary = json.loads((out / "summary.json").read_text())
    for c in FINAL_COLUMNS:
        assert row[c] == summary["final_state"][c[len("final_"):]], c
    metrics = summary["metrics"]
    assert metrics.keys() == {k for k in row if k in metrics} and len(metrics) > 10
    assert all(_same({k: row[k]}, {k: float(v) if v is not None else math.nan}) for k, v in metrics.items())


@pytest.mark.parametrize("faults", [True, False], ids=["effects-kernel", "vectorised-kernel"])
def test_invalid_and_diverged_runs_are_rows_like_the_single_path(tmp_path, faults):
    text = FAILING.format(faults=FAULT if faults else "", fault_vary=FAULT_VARY if faults else "")
    sweep = load_sweep(write_sweep(tmp_path, text=text))
    prepared, runs = _runs(sweep)
    rows, groups, singles = _batched_rows(runs)
    assert len(groups) == 1
    for run in singles:  # refused on assembly: the single path gives the row, with the reason
        rows[run.run_id] = _run_single(run)
        assert rows[run.run_id]["status"] == "invalid" and rows[run.run_id]["final_x"] is None
    for run in runs:
        assert _same(rows[run.run_id], _run_single(run)), (run.run_id, rows[run.run_id]["reason"])
    rows.update({p["run_id"]: p for p in prepared if isinstance(p, dict)})
    reasons = [rows[i]["reason"] for i in range(sweep.n_total)]
    assert any(r.startswith("vehicle.mass: must be > 0") for r in reasons)  # invalid on load
    assert singles, "a vehicle too heavy for its rotors is refused on assembly"
    assert any("non-finite" in r for r in reasons)
    if faults:
        assert any(r.startswith("left the envelope") for r in reasons)
    ok = [rows[r.run_id] for r in runs if rows[r.run_id]["status"] == "completed"]
    assert ok and all(r["final_t"] == 5.0 for r in ok)


def test_runs_are_grouped_by_structure_and_logs_are_bounded(tmp_path, monkeypatch):
    text = MIXED.replace('[[grid]]\nkey = "wind.velocity[0]"\nvalues = [0.0, 2.5]',
                         '[[grid]]\nkey = "controller.rate_hz"\nvalues = [500.0, 250.0]')
    sweep = load_sweep(write_sweep(tmp_path, text=text))
    _, runs = _runs(sweep)
    groups = closed_groups(runs, [])
    assert [len(g) for g in groups] == [6, 6]  # two controller rates: two structures
    assert [{s.control.n_sub for _, s in g} for g in groups] == [{2}, {4}]
    import quadsim.sim.closed_batch as cb

    setup = groups[0][0][1]
    monkeypatch.setattr(cb, "LOG_BYTES_MAX", 4 * cb.log_bytes(setup))  # at most 4 vehicles' logs per call
    small = closed_groups(runs, [])
    assert [len(g) for g in small] == [4, 2, 4, 2]
    rows = {}
    for g in small:
        rows.update(_run_closed_batch(g))
    assert all(_same(rows[r.run_id], _run_single(r)) for r in runs[::3])


#: An initial north offset [m] drawn per run.
NORTH_VARY = """[[vary]]
key = "initial.position[0]"
distribution = "uniform"
low = -0.2
high = 0.2
"""


@pytest.mark.parametrize("base, vary", [("mocap-geometric", CF2_MASS_VARY), ("motors-geometric", NORTH_VARY)],
                         ids=["mocap-feed", "motor-states"])
def test_per_vehicle_kernels_and_exact_runs(tmp_path, base, vary):
    sweep = load_sweep(write_sweep(tmp_path, text=_head(base, 0, 3, 1.2) + vary))
    _, runs = _runs(sweep)
    rows, groups, singles = _batched_rows(runs)  # one vehicle per thread: its mocap feed, or motor states
    assert not singles and len(groups) == 1
    assert all(_same(rows[r.run_id], _run_single(r)) for r in runs)
    assert all(_same(a, b) for a, b in zip(run_group(runs, exact=True), (rows[r.run_id] for r in runs)))


def test_a_float32_closed_loop_run_gets_the_single_paths_row(tmp_path):
    # GIVEN closed-loop runs asking for float32 (a mode of the open-loop batch only)
    sweep = load_sweep(write_sweep(tmp_path, text=_head("step-pid", 1, 2, 0.5) + '"simulation.precision" = "float32"\n'))
    prepared, runs = _runs(sweep)
    # THEN the logged batch does not fly them in float64: they take the single path, which refuses them
    singles = []
    assert closed_groups(runs, singles) == [] and singles == runs
    for row in run_group(runs):
        assert row["status"] == "invalid" and row["reason"].startswith("simulation.precision")
