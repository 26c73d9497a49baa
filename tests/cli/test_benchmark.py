"""``quadsim bench`` plumbing: each case in its own process, failures as row notes, the JSON rows."""

from __future__ import annotations

import json

from quadsim.benchmark import _run_child, format_table, write_json


def test_a_case_runs_in_its_own_process_and_a_failure_is_a_row_note(tmp_path):
    rows = [_run_child("open_loop_rk4", 1, 2000, 1), _run_child("no_such_case", 1, 1, 1)]
    ok, bad = rows
    assert ok.seconds > 0 and ok.vehicle_steps_per_s == 2000 / ok.seconds and ok.peak_rss_mb > 0
    assert ok.note == "single-vehicle kernel, full log"
    assert bad.note == "not run: KeyError: 'no_such_case'" and bad.seconds != bad.seconds
    data = json.loads(write_json(rows, tmp_path / "rows.json").read_text())
    assert [d["case"] for d in data] == ["open_loop_rk4", "no_such_case"]
    assert data[1]["seconds"] is None and data[0]["steps"] == 2000


def test_the_float32_batch_row_has_its_ratio_to_the_float64_batch():
    rows = [_run_child("open_loop_rk4", 300, 20, 1), _run_child("open_loop_rk4_float32", 300, 20, 1)]
    assert rows[1].seconds > 0 and "timed alternately in this process" in rows[1].note
    line = format_table(rows).splitlines()[-1]
    assert line.startswith("open_loop_rk4_float32")
    ratio = rows[1].vehicle_steps_per_s / rows[0].vehicle_steps_per_s
    assert f"{ratio:.2f}x the float64 batch (goal >= 1.7x); " in line


def test_vector_env_rows_are_compared_with_crazyflow_of_the_same_integrator():
    """The float32 rows run (a small vector env); the crazyflow rows are given (its package is an
    optional extra): RK4 rows get both ratios, the Euler row the Euler one only."""
    from quadsim.benchmark import Row, crazyflow_ratio

    rk4, euler = (_run_child(case, 16, 40, 1) for case in ("gym_vector_rotor_speed_float32",
                                                           "gym_vector_rotor_speed_float32_euler"))
    assert "RK4 in float32" in rk4.note and "EULER in float32" in euler.note
    cf = [Row("gym_crazyflow", 16, 40, 1.0, 640.0, 1.0, ""), Row("gym_crazyflow_rk4", 16, 40, 2.0, 320.0, 1.0, "")]
    rows = [rk4, euler, *cf]
    assert crazyflow_ratio(rk4, rows) == (f"{rk4.vehicle_steps_per_s / 640:.1f}x crazyflow (its default: Euler); "
                                          f"{rk4.vehicle_steps_per_s / 320:.1f}x crazyflow with RK4; ")
    assert crazyflow_ratio(euler, rows) == f"{euler.vehicle_steps_per_s / 640:.1f}x crazyflow (both Euler); "
    assert crazyflow_ratio(rk4, [rk4]) == ""
