"""A closed loop that runs away ends ``diverged`` (exit 3) even without ``[limits]`` (issue 15, class 6)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from quadsim.sim.fly import ENVELOPE_ERROR_MIN, ENVELOPE_EXTENT_FACTOR, envelope_reason

SRC = Path(__file__).resolve().parents[2] / "src"


def test_envelope_bound_and_reason():
    t = np.linspace(0.0, 1.0, 11)
    p_ref = np.column_stack([t, np.zeros_like(t), -np.ones_like(t)])  # extent 1 m from the start
    bound = ENVELOPE_ERROR_MIN + ENVELOPE_EXTENT_FACTOR * 1.0
    inside = p_ref + [0.0, 0.0, 0.99 * bound]
    assert envelope_reason(t, np.vstack([p_ref[:1], inside[1:]]), p_ref) == ""
    out = p_ref.copy()
    out[7:, 2] += 1.01 * bound
    reason = envelope_reason(t, out, p_ref)
    assert "t = 0.7 s" in reason and f"{1.01 * bound:.4g} m" in reason


def test_runaway_closed_loop_is_diverged_with_exit_3(tmp_path):
    # GIVEN a hovering Crazyflie whose rotor 1 gives 5 % of its thrust (the controller does not know)
    (tmp_path / "weak.toml").write_text(
        'name = "weak"\n[vehicle]\npreset = "crazyflie2"\n[initial]\nposition = [0.0, 0.0, -1.0]\n'
        '[controller]\ntype = "geometric"\n[reference]\ntype = "setpoint"\nposition = [0.0, 0.0, -1.0]\n'
        '[actuators]\nefficiency = [0.05, 1.0, 1.0, 1.0]\n[simulation]\nduration = 6.0\ndt = 0.001\n')
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    # WHEN flown THEN the run ends diverged, exit 3, naming the time and the position error
    proc = subprocess.run([sys.executable, "-m", "quadsim.cli", "fly", "weak.toml", "-o", "out", "-q", "--no-figures"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, (proc.returncode, proc.stderr[-2000:])
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "diverged"
    assert "left the envelope at t = " in summary["reason"] and "position error" in summary["reason"]
