"""The float32 open-loop batch (``simulation.precision = "float32"``): within its stated tolerance of
float64 and of single runs, computed in float32 throughout, refused where it does not exist."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit, types

import quadsim
from quadsim.gym.simulators import scenario_setup
from quadsim.model.dynamics import euler_rhs, quaternion_rhs
from quadsim.model.params import PV_SIZE
from quadsim.model.precision import cast_like
from quadsim.run import simulate_batch, simulate_closed_batch
from tests.sim.test_batch import _random_scenarios

FLOAT32 = 'simulation.precision="float32"'
#: The tolerances docs/batch.md states for 1 s flights of tumbling vehicles (measured: a fifth to a
#: half of them), per attitude form: the Euler form's kinematics (tan and 1/cos of the pitch) amplify
#: float32's rounding, so its vehicles are checked only while their pitch stays off +-90 deg.
TOL = {"quaternion": {"position": 1e-4, "velocity": 3e-4, "attitude": 1e-4, "body rates": 5e-4},
       "euler": {"position": 1e-3, "velocity": 3e-3, "attitude": 1e-3, "body rates": 5e-4}}
COLUMNS = {"position": ("x", "y", "z"), "velocity": ("vx", "vy", "vz"), "body rates": ("p", "q", "r")}
#: The Euler-form vehicles checked: |cos(pitch)| above this over the whole run.
COS_PITCH_CHECKED = 0.1


def _as_float32(scenarios):
    return [quadsim.load_scenario(s.to_dict(), [FLOAT32]) for s in scenarios]


def _differences(columns, a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """Largest difference per quantity between rows of final states ``a`` and ``b``."""
    out = {}
    for key, names in COLUMNS.items():
        idx = [columns.index(c) for c in names]
        out[key] = float(np.linalg.norm(a[:, idx] - b[:, idx], axis=1).max())
    q = [columns.index(c) for c in ("qw", "qx", "qy", "qz")]
    dot = np.abs(np.sum(a[:, q] * b[:, q], axis=1)) / np.linalg.norm(a[:, q], axis=1) / np.linalg.norm(b[:, q], axis=1)
    out["attitude"] = float(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)).max())  # angle of the relative rotation
    return out


@pytest.mark.parametrize("model,integrator", [("quaternion", "rk4"), ("euler", "rk4"), ("quaternion", "euler")])
def test_float32_batch_within_tolerance_of_float64_and_single_runs(model, integrator):
    scenarios = _random_scenarios(150, np.random.default_rng(3), model, integrator)  # > one float32 block of 128
    b64, b32 = simulate_batch(scenarios, log_every=10), simulate_batch(_as_float32(scenarios), log_every=10)
    assert (b64.precision, b32.precision) == ("float64", "float32")
    assert b32.final.dtype == np.float64 and b32.stop_time.dtype == np.float64
    checked = b64.status == b32.status
    if model == "euler":
        checked &= np.abs(np.cos(b64.log[..., b64.columns.index("pitch")])).min(axis=0) > COS_PITCH_CHECKED
    assert checked.sum() >= 125
    d = _differences(b64.columns, b64.final[checked], b32.final[checked])
    for key, tol in TOL[model].items():
        assert d[key] < tol, (key, d[key])
    assert d["position"] > 1e-9  # it did compute in float32 (float64 equals the single runs to the bit)
    for j in np.nonzero(checked)[0][[0, 60, -1]]:  # against single runs (float64)
        single = quadsim.simulate(scenarios[j])
        d = _differences(b64.columns, single.data[-1:], b32.final[j:j + 1])
        assert all(d[key] < tol for key, tol in TOL[model].items()), d


def test_float32_log_matches_its_final_state_and_the_float64_log():
    scenarios = _random_scenarios(5, np.random.default_rng(5))
    b64, b32 = simulate_batch(scenarios, log_every=50), simulate_batch(_as_float32(scenarios), log_every=50)
    assert b32.log.shape == b64.log.shape and b32.log.dtype == np.float64
    np.testing.assert_array_equal(b32.log[-1], b32.final)
    np.testing.assert_allclose(b32.log, b64.log, rtol=0, atol=2e-3)


def test_float64_batch_unchanged_and_precision_absent_from_the_resolved_scenario():
    s = _random_scenarios(1, np.random.default_rng(1))[0]
    assert "precision" not in s.to_dict()["simulation"]  # resolved scenarios and their hashes as before
    explicit = quadsim.load_scenario(s.to_dict(), ['simulation.precision="float64"'])
    a, b = simulate_batch([s]), simulate_batch([explicit])
    assert a.precision == b.precision == "float64"
    np.testing.assert_array_equal(a.final, b.final)
    np.testing.assert_array_equal(a.final[0], quadsim.simulate(s).data[-1])


@njit
def _rhs_types(x, P):
    q = quaternion_rhs(x, x, x, x, x, x, x, x, x, x, x, x, x, x, P, 0)
    e = euler_rhs(x, x, x, x, x, x, x, x, x, x, x, x, x, P, 0)
    return q, e, cast_like(0.5, x), cast_like(0.5, P)


def test_the_dynamics_compute_in_the_float_type_of_their_inputs():
    """A float64 literal or scalar on the float32 path would promote it (and halve its SIMD width)."""
    for dt, nb in ((np.float32, types.float32), (np.float64, types.float64)):
        _rhs_types(dt(0.1), np.ones((PV_SIZE, 1), dtype=dt))
        ret = _rhs_types.nopython_signatures[-1].return_type
        assert all(t == nb for part in ret.types[:2] for t in part.types), ret
        assert ret.types[2] == ret.types[3] == nb
    assert isinstance(cast_like(0.5, np.float32(1.0)), np.float32)


def _scenario(name: str, *overrides: str) -> quadsim.Scenario:
    return quadsim.load_scenario(name, [*overrides, "simulation.duration=0.01"])


def test_a_float32_single_run_is_the_float32_batch_of_one():
    # GIVEN an open-loop float32 scenario that tumbles (float32 and float64 part in the last digits)
    s = _scenario("p000-hover", FLOAT32, "initial.attitude=[0.3, -0.2, 0.1]", "initial.angular_velocity=[1.0, 2.0, -3.0]")
    # WHEN it flies as a single run and as a batch of one with every row logged
    single, batch = quadsim.simulate(s), simulate_batch([s], log_every=1)
    # THEN the single run is the batch's log to the bit, with its columns, and it computed in float32
    assert single.columns == batch.columns and single.status.label == "completed"
    assert np.array_equal(single.data, batch.log[:, 0]) and single.steps == 10
    f64 = quadsim.simulate(quadsim.load_scenario(s.to_dict(), ['simulation.precision="float64"']))
    assert 0 < np.max(np.abs(single.data - f64.data)) < 1e-5


@pytest.mark.parametrize("call,key,fragment", [
    (lambda: quadsim.simulate(_scenario("step-pid", FLOAT32)), "simulation.precision", "a single run computes"),
    (lambda: quadsim.simulate(_scenario("drop-terminal-velocity", FLOAT32)), "simulation.precision",
     "no optional physics"),
    (lambda: simulate_closed_batch([_scenario("step-pid", FLOAT32)]), r"scenarios\[0\]\.simulation\.precision",
     "the closed-loop batch computes in float64"),
    (lambda: simulate_batch([_scenario("p000-hover", FLOAT32), _scenario("drop-terminal-velocity", FLOAT32)]),
     r"scenarios\[1\]\.simulation\.precision", "optional physics \\(aero\\)"),
    (lambda: simulate_batch([_scenario("p000-hover"), _scenario("p000-hover", FLOAT32)]),
     r"scenarios\[1\]\.simulation\.precision", "differs from the first scenario's \\('float64'\\)"),
    (lambda: scenario_setup("drop-terminal-velocity", [FLOAT32]), "simulation.precision",
     "the simulators step the plant with optional physics in float64"),
    (lambda: _scenario("p000-hover", 'simulation.precision="float16"'), "simulation.precision", "expected 'float64'"),
    (lambda: _scenario("p000-hover", FLOAT32, 'simulation.integrator="LSODA"'), "simulation.precision",
     "needs a fixed-step integrator"),
])
def test_float32_refused_with_one_line_naming_the_key(call, key, fragment):
    with pytest.raises(quadsim.ScenarioError, match=rf"^{key}: .*{fragment}") as err:
        call()
    assert "\n" not in str(err.value)
