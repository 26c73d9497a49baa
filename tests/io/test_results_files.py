"""End to end: `quadsim fly` writes the trajectory (CSV, Parquet), summary.json and figures."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import quadsim

QUADSIM = [sys.executable, "-m", "quadsim.cli"]
EXPECTED_COLUMNS = ["t", "x", "y", "z", "vx", "vy", "vz", "u", "v", "w", "roll", "pitch", "yaw",
                    "qw", "qx", "qy", "qz", "p", "q", "r", "omega_1", "omega_2", "omega_3", "omega_4"]
FIGURES = {"position", "path3d", "velocity", "attitude", "rates", "rotor_speeds"}


@pytest.fixture(scope="module")
def medke6(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fly") / "m6"
    proc = subprocess.run(QUADSIM + ["fly", "medke-6", "-o", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


def test_trajectory_files_have_the_contract_columns_and_rows(medke6):
    table = pq.read_table(medke6 / "trajectory.parquet")
    assert table.column_names == EXPECTED_COLUMNS
    t = table.column("t").to_numpy()
    assert len(t) == 1501 and t[0] == 0.0 and t[-1] == 1.5  # one row per dt, t = 0 included
    np.testing.assert_allclose(np.diff(t), 0.001, rtol=1e-9)
    csv = np.genfromtxt(medke6 / "trajectory.csv", delimiter=",", names=True)
    assert list(csv.dtype.names) == EXPECTED_COLUMNS
    for c in EXPECTED_COLUMNS:  # CSV keeps full precision
        np.testing.assert_array_equal(csv[c], table.column(c).to_numpy())
    assert table.schema.field("x").metadata[b"unit"] == b"m"
    assert table.schema.metadata[b"quadsim.frame"] == b"ENU"


def test_summary_holds_status_final_state_and_resolved_scenario(medke6):
    s = json.loads((medke6 / "summary.json").read_text())
    assert s["status"] == "completed"
    assert s["steps"] == 1500
    assert s["quadsim_version"] == quadsim.__version__
    assert s["scenario"]["vehicle"]["mass"] == 0.65  # the preset was expanded
    assert s["scenario"]["vehicle"]["layout"] == "+"
    assert len(s["scenario_hash"]) == 16
    assert s["final_state"]["x"] == pytest.approx(1.2271, abs=1e-4)
    assert s["wall_time_s"] > 0


def test_figures_are_png_files(medke6):
    files = {p.stem: p for p in (medke6 / "figures").iterdir()}
    assert set(files) == FIGURES
    for p in files.values():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_python_api_matches_cli_output(medke6):
    res = quadsim.simulate(quadsim.load_scenario("medke-6"))
    df = res.to_pandas()
    assert list(df.columns) == EXPECTED_COLUMNS and df.attrs["units"]["omega_1"] == "rad/s"
    table = pq.read_table(medke6 / "trajectory.parquet")
    np.testing.assert_array_equal(df["z"].to_numpy(), table.column("z").to_numpy())
    s = json.loads((medke6 / "summary.json").read_text())
    assert res.scenario_hash == s["scenario_hash"]


def test_save_from_python(tmp_path):
    res = quadsim.simulate("free-fall")
    quadsim.write_results(res, tmp_path / "ff")
    assert sorted(p.name for p in (tmp_path / "ff").iterdir()) == ["summary.json", "trajectory.csv", "trajectory.parquet"]


def test_examples_lists_every_builtin_scenario():
    proc = subprocess.run(QUADSIM + ["examples"], capture_output=True, text=True, check=True)
    names = [line.split()[0] for line in proc.stdout.splitlines()]
    assert names == quadsim.builtin_names()
    assert {"medke-1", "medke-6", "p000-hover", "free-fall", "flip"} <= set(names)


def test_set_override_changes_the_run(tmp_path):
    out = tmp_path / "o"
    proc = subprocess.run(QUADSIM + ["fly", "free-fall", "-o", str(out), "--set", "vehicle.gravity=1.0",
                                     "--set", "simulation.duration=1.0", "--no-figures", "-q"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["final_state"]["z"] == pytest.approx(-50.0 + 0.5, abs=1e-12)  # z0 + g t^2 / 2 with g = 1


def test_writing_reports_progress_and_sliced_csv_is_the_same_text(tmp_path, monkeypatch):
    # GIVEN a run of 1001 rows, and trajectory.csv written in one slice
    from quadsim.io import results as result_files

    result = quadsim.simulate("medke-6", overrides=["simulation.duration=1.0"])
    whole = tmp_path / "whole"
    whole.mkdir()
    result_files.write_result_files(result, whole)
    # WHEN written again in slices of 64 rows, with a progress callback
    monkeypatch.setattr(result_files, "CSV_CHUNK_ROWS", 64)
    sliced = tmp_path / "sliced"
    sliced.mkdir()
    seen: list[float] = []
    result_files.write_result_files(result, sliced, progress=seen.append)
    # THEN the CSV text is byte-identical, and progress rose once per slice and ended at 1
    assert (sliced / "trajectory.csv").read_bytes() == (whole / "trajectory.csv").read_bytes()
    assert seen == sorted(seen) and seen[-1] == 1.0 and 0.0 < seen[0] < seen[-1]
    assert len([f for f in seen if f <= result_files.WRITE_SHARES["csv"]]) == -(-1001 // 64)
