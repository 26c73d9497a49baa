"""Safe table references (issue 15, class 6): a dense, rounded table is approximated, not interpolated,
and a reference the rotors cannot follow is refused in one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from quadsim import simulate
from quadsim.traj import figure8, spline_table
from quadsim.traj.flat import REF_ACC, REF_JERK, REF_POS
from quadsim.traj.table import KNOT_SPACING

SRC = Path(__file__).resolve().parents[2] / "src"
#: A 1 m x 0.5 m figure-8 at 1 m/s, logged at 200 Hz and rounded to 0.1 mm (as a CSV export would).
RATE_HZ, ROUND_DECIMALS, DURATION = 200.0, 4, 10.0


def _rounded_figure8():
    f = figure8([0.0, 0.0, -1.0], 1.0, 0.5, 1.0, ramp_time=2.0)
    t = np.round(np.arange(0.0, DURATION + 0.5 / RATE_HZ, 1.0 / RATE_HZ), 6)
    return f, t, np.round(f.sample(t)[:, REF_POS], ROUND_DECIMALS)


def _write_csv(path: Path, t, P) -> None:
    rows = np.column_stack([t, P, np.zeros(len(t))])
    np.savetxt(path, rows, delimiter=",", header="t,x,y,z,yaw", comments="", fmt="%.6f")


def test_rounded_dense_table_keeps_acceleration_and_jerk():
    # GIVEN a rounded 200 Hz table of a figure-8 WHEN splined THEN its acceleration and jerk are the figure-8's
    # (an interpolating spline turns the 0.1 mm rounding into ~4 m/s^2 of acceleration noise)
    f, t, P = _rounded_figure8()
    ref = spline_table(t, P)
    tt = np.linspace(0.5, DURATION - 0.5, 4001)  # away from the table's ends
    got, want = ref.sample(tt), f.sample(tt)
    assert np.abs(got[:, REF_POS] - want[:, REF_POS]).max() < 1e-4
    assert np.abs(got[:, REF_ACC] - want[:, REF_ACC]).max() < 0.02
    assert np.abs(got[:, REF_JERK] - want[:, REF_JERK]).max() < 0.2
    # the spline's pieces are no shorter than the documented knot spacing
    n = int(ref.params[0])
    assert np.diff(ref.params[1:2 + n]).min() >= KNOT_SPACING - 1e-12


def test_rounded_csv_figure8_flies_within_centimetres(tmp_path):
    # GIVEN the rounded table as a CSV reference of a geometric Crazyflie WHEN flown THEN it tracks within cm
    f, t, P = _rounded_figure8()
    _write_csv(tmp_path / "fig8.csv", t, P)
    scen = tmp_path / "fig8.toml"
    scen.write_text('name = "fig8-csv"\n[vehicle]\npreset = "crazyflie2"\n[initial]\nposition = [0.0, 0.0, -1.0]\n'
                    '[controller]\ntype = "geometric"\n[reference]\ntype = "csv"\nfile = "fig8.csv"\n'
                    f'[simulation]\nduration = {DURATION}\ndt = 0.001\n')
    r = simulate(scen)
    assert r.status.label == "completed", r.reason
    p = r.data[:, [r.columns.index(c) for c in ("x", "y", "z")]]
    p_ref = f.sample(r.data[:, r.columns.index("t")])[:, REF_POS]
    assert np.abs(p[:, 2]).max() < 1.1  # no fall (today: it flips and falls 26 m)
    assert np.linalg.norm(p - p_ref, axis=1).max() < 0.05


def test_impossible_reference_is_refused_in_one_line(tmp_path):
    # GIVEN a CSV reference swinging at 30 m/s^2 laterally (a Crazyflie has about 2 g of thrust)
    t = np.arange(0.0, 6.0001, 0.01)
    w = np.sqrt(10.0)
    P = np.column_stack([3.0 * np.sin(w * t), np.zeros_like(t), -np.ones_like(t)])
    _write_csv(tmp_path / "fast.csv", t, P)
    (tmp_path / "fast.toml").write_text(
        'name = "fast"\n[vehicle]\npreset = "crazyflie2"\n[initial]\nposition = [0.0, 0.0, -1.0]\n'
        '[controller]\ntype = "geometric"\n[reference]\ntype = "csv"\nfile = "fast.csv"\n'
        '[simulation]\nduration = 6.0\ndt = 0.001\n')
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    # WHEN flown THEN exit 2 with one line naming reference.file and the thrust
    proc = subprocess.run([sys.executable, "-m", "quadsim.cli", "fly", "fast.toml", "-o", "out", "-q", "--no-figures"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(lines) == 1 and "reference.file" in lines[0] and "thrust" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_truncated_csv_row_is_named_in_one_line(tmp_path):
    from quadsim.traj.table import load_csv

    # a file cut mid-row (a copy interrupted), a comment with commas that does not count
    good = "t,x,y,z,yaw\n0,0,0,-1,0  # start, at rest\n1,0.5,0,-1,0\n"
    (tmp_path / "ok.csv").write_text(good + "2,1,0,-1,0\n")
    assert load_csv(tmp_path / "ok.csv").label == "table ok.csv"
    (tmp_path / "cut.csv").write_text(good + "2,1,0\n")
    try:
        load_csv(tmp_path / "cut.csv")
    except ValueError as exc:
        msg = str(exc)
    else:
        raise AssertionError("a truncated row was accepted")
    assert "\n" not in msg and msg.endswith("line 4 has 3 field(s), the header 5 (a truncated or malformed row: '2,1,0')")
