"""A batch of N gives the same numbers as N single runs."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.integrate.status import RunStatus
from quadsim.run import simulate_batch

# The batch kernel does each vehicle's arithmetic in the single-vehicle order (vectorised across
# vehicles, no reassociation), with the same step lengths and the same compiled mixer product:
# the numbers are identical to the bit.


def _random_scenarios(n, rng, model="quaternion", integrator="rk4"):
    out = []
    for _ in range(n):
        preset = rng.choice(["os4", "f450", "crazyflie2"])
        base = quadsim.load_scenario({"vehicle": {"preset": str(preset)}, "input": {"hover": True},
                                      "simulation": {"duration": 1.0}})
        wh = np.sqrt(base.vehicle.mass * base.vehicle.gravity / (4 * base.vehicle.thrust_coefficient))
        data = {
            "vehicle": {"preset": str(preset), "mass": float(base.vehicle.mass * rng.uniform(0.8, 1.2))},
            "initial": {"position": rng.normal(size=3).tolist(), "velocity": rng.normal(size=3).tolist(),
                        "attitude": (rng.normal(size=3) * [0.4, 0.4, 2.0]).tolist(),
                        "angular_velocity": rng.normal(size=3).tolist()},
            "input": {"rotor_speeds": (wh * rng.uniform(0.9, 1.1, 4)).tolist()},
            "simulation": {"duration": 1.0, "dt": 0.002, "integrator": integrator, "attitude_model": model},
        }
        out.append(quadsim.load_scenario(data))
    return out


@pytest.mark.parametrize("model,integrator", [("quaternion", "rk4"), ("euler", "rk4"), ("quaternion", "euler")])
def test_batch_equals_single_runs(model, integrator):
    scenarios = _random_scenarios(70, np.random.default_rng(11), model, integrator)  # > one block of 64
    batch = simulate_batch(scenarios)
    for j, s in enumerate(scenarios):
        single = quadsim.simulate(s)
        assert batch.status[j] == int(single.status)
        np.testing.assert_array_equal(batch.final[j], single.data[-1])


def test_batch_log_matches_single_trajectory():
    scenarios = _random_scenarios(5, np.random.default_rng(5))
    batch = simulate_batch(scenarios, log_every=50)
    assert batch.log.shape == (11, 5, len(batch.columns))
    single = quadsim.simulate(scenarios[3])
    np.testing.assert_array_equal(batch.log[:, 3, :], single.data[::50])


def test_batch_marks_diverged_vehicles_and_keeps_others():
    scenarios = _random_scenarios(3, np.random.default_rng(2))
    bad = quadsim.load_scenario(scenarios[1].to_dict(), ["input.rotor_speeds=[1e200, 1e200, 1e200, 1e200]"])
    batch = simulate_batch([scenarios[0], bad, scenarios[2]])
    assert list(batch.status) == [RunStatus.COMPLETED, RunStatus.DIVERGED, RunStatus.COMPLETED]
    assert np.all(np.isfinite(batch.final[:, :20]))  # the last good state; omega^2 itself overflows
    single = quadsim.simulate(bad)
    assert single.status is RunStatus.DIVERGED
    assert batch.stop_time[1] == pytest.approx(single.t[-1])


def test_batch_refuses_mixed_settings():
    a, b = _random_scenarios(2, np.random.default_rng(0))
    b = quadsim.load_scenario(b.to_dict(), ["simulation.dt=0.001"])
    with pytest.raises(quadsim.ScenarioError, match=r"scenarios\[1\]\.simulation\.dt"):
        simulate_batch([a, b])


def test_batch_stops_a_vehicle_at_the_euler_singularity_as_its_single_run():
    scenarios = _random_scenarios(3, np.random.default_rng(4), "euler")
    pitching = quadsim.load_scenario({"vehicle": {"preset": "os4"}, "input": {"hover": True},
                                      "initial": {"angular_velocity": [0.0, 20.0, 0.0]},  # pitch 90 deg at 0.08 s
                                      "simulation": {"duration": 1.0, "dt": 0.002, "attitude_model": "euler"}})
    batch = simulate_batch([scenarios[0], pitching, scenarios[2]])
    single = quadsim.simulate(pitching)
    assert single.status is RunStatus.SINGULAR and batch.status[1] == RunStatus.SINGULAR
    assert batch.stop_time[1] == single.t[-1]
    np.testing.assert_array_equal(batch.final[1], single.data[-1])
    for j in (0, 2):
        assert batch.status[j] == int(quadsim.simulate(scenarios[j]).status)
