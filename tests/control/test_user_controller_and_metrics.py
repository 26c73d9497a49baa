"""The documented Python controller (docs/control.md) flies the built-in references; metrics on known signals."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from quadsim.sim.metrics import check_limits, step_response
from quadsim.run import simulate as simulate_closed_loop

DOC = Path(__file__).resolve().parents[2] / "docs" / "control.md"
#: The example has no rate feed-forward: a few millimetres on the 1 m/s figure-8.
USER_FIGURE8_RMS = 0.02  # m
CF_J = np.diag([16.571710e-6, 16.655602e-6, 29.261652e-6])


def _example_class():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    code = next(b for b in blocks if "class MyPD" in b)
    assert len([line for line in code.splitlines() if line.strip()]) <= 26  # "a dozen lines" of logic
    ns: dict = {}
    exec(code, ns)  # noqa: S102 - the documented example, verbatim
    return ns["MyPD"]


@pytest.mark.parametrize("name", ["figure8-geometric", "tilt60-geometric", "waypoints-geometric"])
def test_documented_user_controller_flies_the_same_references(name):
    MyPD = _example_class()
    r = simulate_closed_loop(name, controller=MyPD(0.028, CF_J), overrides=["simulation.duration=6.0"])
    assert r.completed
    assert r.scenario["controller"]["type"] == "python:MyPD"
    if "figure8" in name:
        assert r.metrics["rms_position_error"] < USER_FIGURE8_RMS
    assert r.metrics["final_position_error"] < 0.05


def test_step_response_of_a_known_second_order_system():
    # GIVEN y = 1 - exp(-t) (first order, tau = 1 s) THEN rise 10-90 % = ln 9, settling = ln 50
    t = np.linspace(0.0, 20.0, 200001)
    m = step_response(t, 1.0 - np.exp(-t), 0.0, 1.0)
    assert m["rise_time"] == pytest.approx(np.log(9.0), abs=1e-3)
    assert m["settling_time"] == pytest.approx(np.log(50.0), abs=1e-3)
    assert m["overshoot"] == 0.0 and m["steady_state_error"] < 1e-4
    # an underdamped response overshoots by exp(-zeta pi / sqrt(1 - zeta^2))
    z, wn = 0.5, 2.0
    wd = wn * np.sqrt(1 - z * z)
    y = 1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / np.sqrt(1 - z * z) * np.sin(wd * t))
    assert step_response(t, y, 0.0, 1.0)["overshoot"] == pytest.approx(100 * np.exp(-z * np.pi / np.sqrt(1 - z * z)),
                                                                       rel=1e-4)


def test_check_limits_lines():
    v = check_limits({"max_position_error": 0.15, "step1.x.settling_time": float("nan")},
                     {"max_position_error": 0.1, "max_settling_time": 2.0, "max_tilt_deg": None})
    assert v == ["max_position_error: max_position_error = 0.15 m > 0.1 m",
                 "max_settling_time: step1.x.settling_time = never settled > 2 s"]
