"""Adaptive reference runs restart at every command-table row inside the horizon (issue 14, item 6).

A vehicle held level by four equal thrusts moves only vertically: in NED, with the thrust table
piecewise linear in time, :math:`\\ddot z = g\\,(1 - f(t))` for the table's thrust fraction
:math:`f` of hover, so :math:`z` is a piecewise cubic, integrated here in closed form. The
table ramps the thrust from hover to 1.4x hover in 1 ms (a near-step): one ``solve_ivp`` call
across it accepts steps whose error is far above the tolerance; restarting at the rows does not.
"""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.assemble.plant import build_params, initial_state, time_grid
from quadsim.integrate import adaptive
from quadsim.model.effects import Effects
from quadsim.model.inputs import InputKind, RotorCommand
from quadsim.model.state import I_P, I_V, AttitudeModel
from quadsim.sim.openloop import simulate_open_loop

ROW_TIMES = np.array([0.0, 0.3, 0.301, 1.0])  # s
HOVER_FRACTION = np.array([1.0, 1.0, 1.4, 1.4])
DT = 0.01  # s, output grid


def _setup():
    s = quadsim.load_scenario("p000-hover")
    p = build_params(s)
    model = AttitudeModel.QUATERNION
    x0 = initial_state(s, model)
    hover = p.mass * p.gravity / p.rotors.n
    cmd = RotorCommand(times=ROW_TIMES, values=np.outer(HOVER_FRACTION, np.full(p.rotors.n, hover)),
                       kind=InputKind.ROTOR_THRUST)
    return p, model, x0, cmd, time_grid(1.0, DT)


def _exact_z_vz(t_grid, z0, g):
    """Closed-form (z, w) [m, m/s] (NED down): the cubic of each table segment, carried over the rows."""
    acc = g * (1.0 - HOVER_FRACTION)  # m/s^2 at the rows; linear in between
    out = np.empty((len(t_grid), 2))
    for j, t in enumerate(t_grid):
        z, w = z0, 0.0
        for k in range(len(ROW_TIMES) - 1):
            a, b = ROW_TIMES[k], ROW_TIMES[k + 1]
            if t <= a:
                break
            tau = min(t, b) - a
            slope = (acc[k + 1] - acc[k]) / (b - a)
            z += w * tau + acc[k] * tau**2 / 2 + slope * tau**3 / 6
            w += acc[k] * tau + slope * tau**2 / 2
        out[j] = z, w
    return out


def test_segment_edges_are_the_rows_strictly_inside_the_horizon():
    edges = adaptive.segment_edges(np.linspace(0.0, 1.0, 11), np.array([-1.0, 0.0, 0.3, 0.301, 1.0, 2.0]))
    np.testing.assert_array_equal(edges, [0.0, 0.3, 0.301, 1.0])
    np.testing.assert_array_equal(adaptive.segment_edges(np.linspace(0.0, 1.0, 3), np.array([0.0])), [0.0, 1.0])


@pytest.mark.parametrize("effects_on", [False, True], ids=["papers-plant", "effects-plant"])
@pytest.mark.parametrize("method", ["RK45", "DOP853"])
def test_restarted_run_matches_the_closed_form_where_one_call_does_not(method, effects_on, monkeypatch):
    p, model, x0, cmd, t = _setup()
    effects = None
    if effects_on:
        off = Effects.off()
        effects = Effects(EP=off.EP, WIND_EV=off.WIND_EV, TURB=off.TURB, DROPS=off.DROPS, FAULTS=off.FAULTS,
                          on=True)
    exact = _exact_z_vz(t, x0[I_P + 2], p.gravity)

    status, X, reason = simulate_open_loop(p, x0, model, cmd, t, method, effects=effects)
    assert status.label == "completed" and reason == "" and len(X) == len(t)
    np.testing.assert_array_equal(X[:, I_P:I_P + 2], 0.0)  # level: no horizontal motion
    seg_err = np.max(np.abs(X[:, [I_P + 2, I_V + 2]] - exact))
    assert seg_err < 1e-12, seg_err

    # the same run as one solve_ivp call across the rows (the code before the restart)
    monkeypatch.setattr(adaptive, "segment_edges", lambda t_grid, rows: np.array([t_grid[0], t_grid[-1]]))
    _, X1, _ = simulate_open_loop(p, x0, model, cmd, t, method, effects=effects)
    one_call_err = np.max(np.abs(X1[:, [I_P + 2, I_V + 2]] - exact))
    assert one_call_err > 1e-11 and one_call_err > 100 * seg_err, (one_call_err, seg_err)


def test_grid_times_between_and_on_rows_are_each_returned_once():
    """Rows off the grid (0.301 s) and on it (0.3 s): every grid time once, in order, nothing else."""
    p, model, x0, cmd, t = _setup()
    _, X, _ = simulate_open_loop(p, x0, model, cmd, t, "DOP853")
    assert X.shape == (len(t), len(x0))
    exact = _exact_z_vz(t, x0[I_P + 2], p.gravity)
    np.testing.assert_allclose(X[:, I_P + 2], exact[:, 0], rtol=0, atol=1e-12)
