"""An open-loop batch with the optional effects gives each vehicle its single run's numbers to the bit.

Vehicles with effects fly the single run's effects integrator one per thread, with their own
stacked inputs (tables and command tables padded, each vehicle handed its own rows only), so the
final states and the decimated log are compared with ``np.array_equal``.
"""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.run import simulate_batch

GRID = ["simulation.duration=1.5", "simulation.dt=0.001"]
#: Built-ins with one effect each (mass drop, rotor fault, ground and takeoff, motors, wind and drag,
#: quadratic drag) and two without (the SoA kernel), interleaved.
NAMES = ["payload-drop", "p000-hover", "rotor-failure", "ground-takeoff-landing", "motors-step", "free-fall",
         "wind-drift-hover", "drop-terminal-velocity"]


def test_open_loop_batch_with_effects_equals_single_runs_to_the_bit():
    scenarios = [quadsim.load_scenario(name, GRID) for name in NAMES]
    batch = simulate_batch(scenarios, log_every=100)
    assert batch.log.shape == (16, len(NAMES), len(batch.columns))
    for j, s in enumerate(scenarios):
        single = quadsim.simulate(s)
        assert batch.status[j] == int(single.status), NAMES[j]
        assert batch.stop_time[j] == single.data[-1, 0], NAMES[j]
        assert np.array_equal(batch.final[j], single.data[-1]), NAMES[j]
        assert np.array_equal(batch.log[:, j, :], single.data[::100]), NAMES[j]
    takeoff = quadsim.simulate(scenarios[NAMES.index("ground-takeoff-landing")])
    assert [e["type"] for e in takeoff.events] == ["takeoff"]  # the ground contact acted


def test_open_loop_effects_batch_varies_seeds_and_command_tables():
    # GIVEN turbulence seeds and command tables of different lengths (effects on: any table)
    base = quadsim.load_scenario("motors-step").to_dict()
    scenarios = []
    for i in range(4):
        turbulence = {"sigma": [1.0, 1.0, 0.5], "length_scale": [50.0, 50.0, 10.0]}
        data = {**base, "seed": i, "wind": {"velocity": [2.0, 0.0, 0.0], "turbulence": turbulence},
                "input": {"times": [0.1 * k for k in range(i + 2)],
                          "rotor_speeds": [[500.0 + 10 * k + i] * 4 for k in range(i + 2)]},
                "simulation": {"duration": 0.5, "dt": 0.001}}
        scenarios.append(quadsim.load_scenario(data))
    batch = simulate_batch(scenarios)
    for j, s in enumerate(scenarios):
        assert np.array_equal(batch.final[j], quadsim.simulate(s).data[-1]), j
    assert len({tuple(r) for r in batch.final}) == 4


def test_open_loop_batch_without_effects_still_needs_a_constant_command():
    data = quadsim.load_scenario("p000-hover").to_dict()
    data["input"] = {"times": [0.0, 1.0], "rotor_speeds": [[500.0] * 4, [510.0] * 4]}
    with pytest.raises(quadsim.ScenarioError, match=r"scenarios\[1\]\.input.*constant rotor command"):
        simulate_batch([quadsim.load_scenario("p000-hover"), quadsim.load_scenario(data)])
