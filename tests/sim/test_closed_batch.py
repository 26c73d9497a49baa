"""A closed-loop batch of N gives the same numbers as N single closed-loop runs."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.run import simulate_closed_batch



@pytest.mark.parametrize("base", ["tilt60-pid", "figure8-geometric", "step-lqr", "octocopter-geometric"])
def test_closed_batch_equals_single_runs(base):
    rng = np.random.default_rng(4)
    scenarios = []
    for _ in range(70):  # more than one block of vehicles (integrate.batch.BLOCK)
        s = quadsim.load_scenario(base, ["simulation.duration=1.0",
                                         f"initial.position=[{rng.normal():.6f}, {rng.normal():.6f}, -1.0]",
                                         f"initial.angular_velocity=[{rng.normal():.6f}, 0.2, -0.1]"])
        scenarios.append(s)
    batch = simulate_closed_batch(scenarios)
    for j, s in enumerate(scenarios):
        single = quadsim.simulate(s)
        assert batch.status[j] == int(single.status)
        # the same arithmetic in the same order per vehicle (vectorised across vehicles): to the bit
        np.testing.assert_array_equal(batch.final[j], single.data[-1, :len(batch.columns)])
        for key in ("rms_position_error", "max_position_error", "max_tilt_deg"):
            assert batch.metrics[key][j] == pytest.approx(single.metrics[key], rel=1e-9, abs=1e-12), key


def test_closed_batch_refuses_mixed_controllers():
    a = quadsim.load_scenario("tilt60-pid")
    b = quadsim.load_scenario("tilt60-geometric")
    with pytest.raises(quadsim.ScenarioError, match=r"scenarios\[1\]"):
        simulate_closed_batch([a, b])


def test_closed_batch_row_leaving_the_envelope_is_diverged_like_its_single_run():
    # GIVEN a hovering Crazyflie beside one whose rotor 1 gives 5 % of its thrust (the controller
    # does not know): the second runs away and completes its grid far from the reference
    base = ['vehicle.preset="crazyflie2"', "initial.position=[0.0, 0.0, -1.0]", 'controller.type="geometric"',
            'reference.type="setpoint"', "reference.position=[0.0, 0.0, -1.0]", "simulation.duration=6.0"]
    good = quadsim.load_scenario("hover-geometric" if "hover-geometric" in quadsim.builtin_names() else "tilt60-geometric",
                                 base)
    weak = quadsim.load_scenario("hover-geometric" if "hover-geometric" in quadsim.builtin_names() else "tilt60-geometric",
                                 [*base, "actuators.efficiency=[0.05, 1.0, 1.0, 1.0]"])
    # WHEN flown as one batch
    batch = simulate_closed_batch([good, weak])
    # THEN each row has its single run's status: completed, and diverged (the envelope check)
    singles = [quadsim.simulate(s) for s in (good, weak)]
    assert [s.status.label for s in singles] == ["completed", "diverged"]
    assert list(batch.status) == [int(s.status) for s in singles]


def test_vehicles_that_stop_keep_their_single_runs_last_row_and_the_others_fly_on():
    # GIVEN a block of Euler-form LQR vehicles, every third one started at pitch 89.9 deg pitching up
    # (it reaches the Euler singularity in its first step), the others tilted and recovering
    scenarios = []
    for j in range(9):
        pitch = 89.9 if j % 3 == 0 else 10.0 + j
        scenarios.append(quadsim.load_scenario("tilt60-lqr", [
            "simulation.duration=0.5", 'simulation.attitude_model="euler"',
            f"initial.attitude_deg=[0.0, {pitch}, 0.0]", "initial.angular_velocity=[0.0, 20.0, 0.0]"]))
    # WHEN flown as one batch
    batch = simulate_closed_batch(scenarios)
    # THEN every vehicle has its single run's status, stop time and last row, to the bit
    for j, s in enumerate(scenarios):
        single = quadsim.simulate(s)
        assert batch.status[j] == int(single.status), j
        assert batch.stop_time[j] == single.data[-1, 0]
        np.testing.assert_array_equal(batch.final[j], single.data[-1, :len(batch.columns)])
    assert {int(c) for c in batch.status} == {0, 2}  # some stopped (SINGULAR), some completed
