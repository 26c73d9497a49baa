"""Decimated logs of the closed-loop batch: every kept row is its single run's trajectory row."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.run import simulate_closed_batch


def _assert_log_is_single_rows(batch, scenarios, every):
    assert batch.log.shape == (len(batch.log_t), len(scenarios), len(batch.log_columns))
    for j, s in enumerate(scenarios):
        single = quadsim.simulate(s)
        assert batch.log_columns == single.columns
        rows = single.data[::every]
        np.testing.assert_array_equal(batch.log[: len(rows), j], rows)  # the same arithmetic: to the bit
        assert np.isnan(batch.log[len(rows):, j]).all()  # nothing after the vehicle's last valid row


@pytest.mark.parametrize("base, every", [("figure8-pid", 7), ("tilt60-geometric", 50), ("step-lqr", 1)])
def test_vectorised_batch_log_rows_are_the_single_runs_rows(base, every):
    # GIVEN vehicles of one structure with different starts and masses (the vectorised kernel)
    scenarios = [quadsim.load_scenario(base, ["simulation.duration=0.6", f"vehicle.mass_scale={1.0 + 0.05 * j}"]
                                       if "mass_scale" in base else
                                       ["simulation.duration=0.6", f"initial.position=[{0.1 * j}, {-0.05 * j}, -1.0]"])
                 for j in range(5)]
    # WHEN flown as one batch keeping every `every`-th row
    batch = simulate_closed_batch(scenarios, log_every=every)
    # THEN the kept rows are the single runs' rows at those times, reference columns included
    _assert_log_is_single_rows(batch, scenarios, every)
    np.testing.assert_array_equal(batch.log_t, quadsim.simulate(scenarios[0]).data[::every, 0])


@pytest.mark.parametrize("base", ["mocap-geometric", "motors-geometric"])
def test_per_vehicle_batch_log_rows_are_the_single_runs_rows(base):
    # GIVEN vehicles with a motion-capture feed or motor dynamics (one vehicle per thread, its own kernel),
    # past the reference's step at 1 s (kept row 999 is the last before it)
    scenarios = [quadsim.load_scenario(base, ["simulation.duration=1.2", f"initial.position=[{0.1 * j}, 0.0, -1.0]"])
                 for j in range(3)]
    batch = simulate_closed_batch(scenarios, log_every=9)
    _assert_log_is_single_rows(batch, scenarios, 9)


def test_rows_after_a_vehicle_stopped_are_nan_and_the_others_are_kept():
    # GIVEN Euler-form LQR vehicles, one reaching the Euler singularity in its first steps
    scenarios = [quadsim.load_scenario("tilt60-lqr", [
        "simulation.duration=0.3", 'simulation.attitude_model="euler"',
        f"initial.attitude_deg=[0.0, {pitch}, 0.0]", "initial.angular_velocity=[0.0, 20.0, 0.0]"])
        for pitch in (10.0, 89.9, 20.0)]
    batch = simulate_closed_batch(scenarios, log_every=4)
    assert list(batch.status) == [int(quadsim.simulate(s).status) for s in scenarios]
    assert batch.status[1] != batch.status[0]
    _assert_log_is_single_rows(batch, scenarios, 4)


def test_no_log_by_default_and_a_bad_interval_is_refused():
    s = quadsim.load_scenario("tilt60-pid", ["simulation.duration=0.1"])
    batch = simulate_closed_batch([s])
    assert batch.log is None and batch.log_t is None and batch.log_columns == ()
    for bad in (-1, 2.5, True):
        with pytest.raises(quadsim.ScenarioError, match="log_every"):
            simulate_closed_batch([s], log_every=bad)


def test_the_open_loop_batch_refuses_a_bad_log_interval_too():
    s = quadsim.load_scenario("p000-hover", ["simulation.duration=0.01"])
    for bad in (-1, 2.5, True):
        with pytest.raises(quadsim.ScenarioError, match="log_every"):
            quadsim.simulate_batch([s], log_every=bad)
