"""A closed-loop batch with the optional effects gives each vehicle its single run's numbers to the bit.

Every vehicle flies the single run's effects kernel with its own inputs (its own wind table,
turbulence stream, faults, ground, mass change, motors, drag and mocap samples), so the final
states are compared with ``np.array_equal``; the batch's tracking figures are computed in the
kernel from the same log as :func:`quadsim.sim.metrics.evaluate` computes them from the result
table, hence the relative tolerance on those (as in test_closed_batch.py).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import quadsim
from quadsim.run import simulate_closed_batch
from quadsim.sim.closed_batch import BATCH_METRICS

METRICS_REL = 1e-9  # batch figures vs evaluate(): same log, different summation order

#: F450, geometric control holding a setpoint: the structure every vehicle of the batch shares.
BASE = {
    "name": "fx-batch",
    "vehicle": {"preset": "f450"},
    "initial": {"position": [0.0, 0.0, -1.0]},
    "controller": {"type": "geometric"},
    "reference": {"type": "setpoint", "position": [0.0, 0.0, -1.0]},
    "simulation": {"duration": 1.2, "dt": 0.001},
}

MOTORS = {"time_constant": 0.02, "speed_max": 1006.6, "slew_rate_max": 20000.0, "rotor_inertia": 1.287e-4}
DRAG = {"quadratic_drag": [0.02, 0.02, 0.04], "rotor_drag": [1e-5, 1e-5, 0.0], "induced_drag": 2e-5,
        "flapping_moment": 1e-6, "flapping_lateral": 5e-7}
TURB = {"sigma": [1.0, 1.0, 0.5], "length_scale": [50.0, 50.0, 10.0], "sample_time": 0.01}

#: name -> tables added to BASE (each a vehicle of the mixed batch).
VEHICLES = {
    "plain": {},
    "motors+drag": {"motors": MOTORS, "aero": DRAG, "wind": {"velocity": [2.0, 0.0, 0.0]}},
    "motors-updown": {"motors": {"time_constant_up": 0.015, "time_constant_down": 0.03, "speed_max": 1000.0,
                                 "initial_speeds": [500.0, 510.0, 520.0, 530.0]},
                      "aero": {"rotor_drag": [2e-5, 2e-5, 0.0]}},
    "wind-seed1": {"seed": 1, "vehicle": {"preset": "f450", "linear_drag": [0.35, 0.35, 0.35]},
                   "wind": {"velocity": [3.0, 0.0, 0.0], "steps": [{"time": 0.3, "velocity": [2.0, 1.0, 0.0]}],
                            "gusts": [{"start": 0.5, "duration": 0.4, "amplitude": [0.0, 4.0, 0.0]},
                                      {"start": 0.8, "duration": 0.2, "amplitude": [1.0, 0.0, 0.5]}],
                            "turbulence": TURB}},
    "wind-seed2": {"seed": 2, "vehicle": {"preset": "f450", "linear_drag": [0.35, 0.35, 0.35]},
                   "wind": {"velocity": [3.0, 0.0, 0.0], "turbulence": {**TURB, "sample_time": 0.004}}},
    "fault": {"faults": [{"rotor": 2, "time": 0.3, "efficiency": 0.8}]},
    "landing": {"initial": {"position": [0.0, 0.0, -0.05], "velocity": [0.0, 0.3, 1.0]},
                "reference": {"type": "setpoint", "position": [0.0, 0.0, 0.02]},
                "ground": {"level": 0.0, "ground_effect": True, "rotor_radius": 0.12}},
    "crash": {"initial": {"position": [0.0, 0.0, -0.2], "velocity": [0.5, 0.0, 3.0]},
              "ground": {"level": 0.0, "crash_speed": 1.0, "friction": 0.8}},
    "payload-drop+flow": {"mass_change": {"drops": [{"time": 0.4, "mass": 0.3, "inertia": [0.002, 0.002, 0.003]}],
                                          "flow_rate": 0.05, "flow_start": 0.6, "ejection_velocity": [0.0, 0.0, 2.0]}},
    "paper000-flow": {"mass_change": {"model": "paper000", "flow_rate": 0.1, "flow_start": 0.2, "flow_stop": 0.9}},
    "mocap": {"seed": 5, "sensors": {"feed_controller": True,
                                     "mocap": {"rate_hz": 500.0, "position_noise": 0.002, "attitude_noise_deg": 0.2}}},
    "mocap+wind": {"seed": 6, "wind": {"velocity": [0.0, 2.0, 0.0]},
                   "sensors": {"feed_controller": True,
                               "mocap": {"rate_hz": 1000.0, "position_noise": 0.004, "attitude_noise_deg": 0.5}}},
}


def scenario(tables: dict) -> quadsim.Scenario:
    data = copy.deepcopy(BASE)
    data.update(copy.deepcopy(tables))
    return quadsim.load_scenario(data)


def assert_batch_equals_singles(scenarios):
    batch = simulate_closed_batch(scenarios)
    singles = [quadsim.simulate(s) for s in scenarios]
    for j, single in enumerate(singles):
        assert batch.status[j] == int(single.status), j
        assert batch.stop_time[j] == single.data[-1, 0], j
        final = single.data[-1, :len(batch.columns)]
        assert np.array_equal(batch.final[j], final), (j, np.max(np.abs(batch.final[j] - final)))
        for key in BATCH_METRICS:
            assert batch.metrics[key][j] == pytest.approx(single.metrics[key], rel=METRICS_REL, abs=1e-12), (j, key)
    return batch, singles


def test_batch_with_every_effect_equals_single_runs_to_the_bit():
    # GIVEN one vehicle per effect (motors and drag, wind steps, gusts and turbulence with their own
    # seeds and table sizes, a rotor fault, a landing and a crash on the ground, a payload drop and
    # mass flows, mocap feeding the controller) beside a vehicle without effects
    names = list(VEHICLES)
    scenarios = [scenario(VEHICLES[k]) for k in names]
    # WHEN flown as one batch, THEN every row equals its single run to the bit
    batch, singles = assert_batch_equals_singles(scenarios)
    by_name = dict(zip(names, singles))
    # and the effects did act: the touchdowns happened, the turbulence streams differ
    assert [e["type"] for e in by_name["landing"].events if e["type"] != "takeoff"][:1] == ["landing"]
    assert "crash" in [e["type"] for e in by_name["crash"].events]
    assert not np.array_equal(batch.final[names.index("wind-seed1")], batch.final[names.index("wind-seed2")])
    assert not np.array_equal(batch.final[names.index("plain")], batch.final[names.index("fault")])


@pytest.mark.parametrize("form", ["quaternion", "euler"])
def test_batch_of_one_structure_with_seeds_and_faults_varied(form):
    # GIVEN a Monte Carlo over turbulence seeds and fault times (one kernel call: same effects)
    scenarios = [scenario({"seed": 10 + i, "motors": MOTORS,
                           "wind": {"velocity": [2.0, 0.0, 0.0], "turbulence": TURB},
                           "faults": [{"rotor": 1 + i % 4, "time": 0.2 + 0.1 * i, "efficiency": 0.6}],
                           "simulation": {**BASE["simulation"], "attitude_model": form}})
                 for i in range(5)]
    # THEN each row is its single run, to the bit
    batch, _ = assert_batch_equals_singles(scenarios)
    assert len({tuple(row) for row in batch.final}) == len(scenarios)


def test_batch_row_of_a_vehicle_lost_to_a_fault_has_its_single_runs_status():
    # GIVEN a vehicle whose rotor 1 stops at 0.1 s beside one in a gusty wind, 3 s
    sim = {"duration": 3.0, "dt": 0.001}
    lost = scenario({"faults": [{"rotor": 1, "time": 0.1, "efficiency": 0.0}], "simulation": sim})
    gusty = scenario({**VEHICLES["wind-seed2"], "simulation": sim})
    # THEN each row has its single run's status (the lost one diverged) and final state, to the bit
    _, singles = assert_batch_equals_singles([lost, gusty])
    assert [s.status.label for s in singles] == ["diverged", "completed"]


def test_batch_row_order_follows_the_scenarios_across_kernel_calls():
    # GIVEN vehicles with motor states, with other effects and with none, interleaved
    scenarios = [scenario(VEHICLES[k]) for k in ("motors+drag", "plain", "fault", "motors-updown", "plain")]
    batch = simulate_closed_batch(scenarios)
    # THEN the two plain vehicles (rows 1 and 4) are the same run, and differ from the others
    assert np.array_equal(batch.final[1], batch.final[4])
    assert not np.array_equal(batch.final[0], batch.final[3])
    assert not np.array_equal(batch.final[1], batch.final[2])


def test_batch_with_effects_refuses_a_different_structure_naming_the_scenario():
    a = scenario(VEHICLES["wind-seed1"])
    b = scenario({**VEHICLES["fault"], "controller": {"type": "pid"}})
    with pytest.raises(quadsim.ScenarioError, match=r"scenarios\[1\].*controller type"):
        simulate_closed_batch([a, b])
    c = scenario({**VEHICLES["motors+drag"], "simulation": {"duration": 1.0, "dt": 0.001}})
    with pytest.raises(quadsim.ScenarioError, match=r"scenarios\[1\].*same grid"):
        simulate_closed_batch([a, c])


def test_bench_effects_row_flies_the_effects_batch_and_prints_its_ratio_to_the_plain_row():
    from quadsim.benchmark import Row, case_closed_loop, format_table

    seconds, note = case_closed_loop("pid", 3, 20, 1, effects=True)
    assert seconds > 0 and note == "figure8-pid + motors, wind step and gust, rotor drag, one vehicle per thread (effects)"
    rows = [Row("closed_loop_pid", 3, 20, 1.0, 60.0, 1.0, "plain"),
            Row("closed_loop_pid_effects", 3, 20, 4.0, 15.0, 1.0, note)]
    assert "0.25x the plain PID batch at this N" in format_table(rows).splitlines()[-1]
