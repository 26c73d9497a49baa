"""`quadsim compare`: the three built-in controllers on one reference, one figure and one table."""

from __future__ import annotations

import subprocess
import sys


def test_compare_writes_one_figure_and_a_metrics_table(tmp_path):
    out = tmp_path / "cmp"
    proc = subprocess.run([sys.executable, "-m", "quadsim.cli", "compare", "compare-figure8", "-o", str(out),
                           "--set", "simulation.duration=4.0"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["comparison.csv", "comparison.md", "comparison.png"]
    table = (out / "comparison.md").read_text().splitlines()
    assert [row.split("|")[1].strip() for row in table[2:]] == ["pid", "lqr", "geometric"]
    assert (out / "comparison.png").read_bytes()[:4] == b"\x89PNG"
    # and it said what it was doing, stage by stage, on stderr
    stages = [line.removeprefix("quadsim compare: ") for line in proc.stderr.splitlines()
              if line.startswith("quadsim compare: ") and "compiling" not in line]
    assert stages == ["flying pid (1/3)", "flying lqr (2/3)", "flying geometric (3/3)", "drawing the figure"]


def test_compare_refuses_an_open_loop_scenario(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "quadsim.cli", "compare", "medke-6", "-o", str(tmp_path / "x")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "controller" in proc.stderr
    assert not (tmp_path / "x").exists()
