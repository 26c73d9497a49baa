"""A closed-loop batch of N gives the same numbers as N single closed-loop runs."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.run import simulate_closed_batch

BATCH_EQUALS_SINGLE = 1e-12  # relative: the same compiled kernel per vehicle


@pytest.mark.parametrize("base", ["tilt60-pid", "figure8-geometric", "step-lqr"])
def test_closed_batch_equals_single_runs(base):
    rng = np.random.default_rng(4)
    scenarios = []
    for _ in range(6):
        s = quadsim.load_scenario(base, ["simulation.duration=1.0",
                                         f"initial.position=[{rng.normal():.6f}, {rng.normal():.6f}, -1.0]",
                                         f"initial.angular_velocity=[{rng.normal():.6f}, 0.2, -0.1]"])
        scenarios.append(s)
    batch = simulate_closed_batch(scenarios)
    for j, s in enumerate(scenarios):
        single = quadsim.simulate(s)
        assert batch.status[j] == int(single.status)
        np.testing.assert_allclose(batch.final[j], single.data[-1, :len(batch.columns)], rtol=BATCH_EQUALS_SINGLE,
                                   atol=1e-12)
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
