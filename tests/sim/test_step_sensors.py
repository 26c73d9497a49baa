"""Sensor read-back of the steppable simulator: the single run's sensor rows, seeded per vehicle."""

from __future__ import annotations

import tomllib
from importlib import resources

import numpy as np
import pytest

import quadsim
from quadsim.gym.simulators import BatchSimulator, Simulator, scenario_setup
from quadsim.sim.sensors import IMU_COLUMNS, MOCAP_COLUMNS

IMU = {"rate_hz": 500.0, "position": [0.02, -0.01, 0.005], "orientation_deg": [0.0, 0.0, 90.0],
       "accel_noise_density": 1.2e-3, "gyro_noise_density": 2.4e-4, "accel_bias_random_walk": 1e-4,
       "gyro_bias_random_walk": 1e-5, "accel_bias": [0.05, -0.03, 0.08], "gyro_bias": [0.002, 0.0, -0.001]}
MOCAP = {"rate_hz": 100.0, "position_noise": 0.001, "attitude_noise_deg": 0.1}


def _scenario(name: str, duration: float, **extra) -> dict:
    """A built-in open-loop scenario (constant rotor speeds) with an offset, turned IMU and a mocap."""
    text = resources.files("quadsim.io.scenarios").joinpath(f"{name}.toml").read_text()
    sc = tomllib.loads(text)
    sc["seed"] = 7
    sc["simulation"]["duration"] = duration
    sc["sensors"] = {"imu": dict(IMU), "mocap": dict(MOCAP)}
    sc.update(extra)
    return sc


def _replay(sim: Simulator, setup, steps: int, action: np.ndarray) -> dict[str, np.ndarray]:
    rows: dict[str, list] = {"imu": [], "mocap": []}
    for _ in range(steps):
        sim.step(action)
        for name, table in sim.sensors.items():
            rows[name].append(table.data)
    return {k: np.vstack(v) for k, v in rows.items()}


SPIN = {"initial": {"position": [0.0, 0.0, -10.0], "angular_velocity": [0.4, -0.3, 5.0]}}


@pytest.mark.parametrize("name, n_sub, extra, atol", [
    ("damped-spin", 5, SPIN, 0.0),
    ("rotor-failure", 7, {}, 0.0),  # effects plant, the fault at 0.5 s inside the run
    # Euler form: the stepper's states differ from the single run's in the last bit (phi, psi:
    # 2.2e-16 rad after one step, its block Runge-Kutta step), so the readings do too
    ("damped-spin", 1, {**SPIN, "simulation": {"duration": 0.2, "attitude_model": "euler"}}, 1e-12),
])
def test_open_loop_rows_equal_the_single_run(name, n_sub, extra, atol):
    """Rotor-speed actions replaying a constant open-loop command, n_sub physics steps per call
    (samples at the start, the middle and the end of periods): the single run's IMU and mocap rows,
    to the bit for the quaternion form."""
    sc = _scenario(name, 0.7, **{k: v for k, v in extra.items() if k != "simulation"})
    sc["simulation"].update(extra.get("simulation", {}))
    setup = scenario_setup(sc)
    result = quadsim.simulate(sc)
    sim = Simulator(setup, action="rotor_speed", control_hz=1.0 / (n_sub * setup.dt))
    sim.reset(seed=7)
    got = _replay(sim, setup, (len(setup.t_grid) - 1) // n_sub, setup.command.values[0])
    for name_, cols in (("imu", IMU_COLUMNS), ("mocap", MOCAP_COLUMNS)):
        ref = result.sensors[name_]
        assert sim.sensors[name_].columns == ref.columns == cols
        assert len(got[name_]) >= len(ref.data) - 1  # all but the last row (the grid's end) were read back
        np.testing.assert_allclose(got[name_], ref.data[:len(got[name_])], rtol=0, atol=atol)
    assert np.ptp(got["imu"][:, 4:7], axis=0).max() > 0.1  # it moved: the gyro saw the rates change


def test_closed_loop_speeds_replayed_give_the_single_runs_imu():
    """The rotor speeds a closed-loop run logged, replayed per control period: its IMU rows to 1e-12.

    Not to the bit: the run holds the controller's squared speeds, the replay squares the logged
    speeds again, and (sqrt w2)^2 differs from w2 in the last bit (seen: 1e-14 m/s^2 at most)."""
    sc = {"name": "c", "seed": 5, "vehicle": {"preset": "crazyflie2"},
          "controller": {"type": "geometric", "rate_hz": 250.0}, "initial": {"position": [0.0, 0.0, -1.0]},
          "reference": {"type": "steps", "times": [0.0, 0.1], "positions": [[0, 0, -1.0], [0.3, 0.1, -1.2]]},
          "sensors": {"imu": dict(IMU, rate_hz=1000.0)}, "simulation": {"duration": 0.3, "dt": 0.001}}
    setup = scenario_setup(sc)
    result = quadsim.simulate(sc)
    omega = result.data[:, [result.columns.index(f"omega_{i}") for i in range(1, 5)]]
    sim = Simulator(setup, action="rotor_speed")
    sim.reset(seed=5)
    got = []
    for k in range(0, len(setup.t_grid) - 1, sim.batch.n_sub):
        sim.step(omega[k])
        got.append(sim.sensors["imu"].data)
    got = np.vstack(got)
    ref = result.sensors["imu"].data[:len(got)]
    assert len(got) == 300
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    assert np.ptp(got[:, 1:4], axis=0).max() > 1.0  # it manoeuvred


def test_batch_vehicles_get_their_own_streams_and_seeds_reproduce():
    """Vehicle i of a batch reset with seed s reads what a Simulator reset with s + i reads (to the
    bit); the vehicles' noises differ; the same seed again gives the same noise; no seed goes on."""
    setup = scenario_setup(_scenario("damped-spin", 0.1))
    w = setup.command.values[0]
    batch = BatchSimulator(setup, 3, action="rotor_speed", control_hz=100.0)
    batch.reset(seed=11)
    batch.step(np.tile(w, (3, 1)))
    table = batch.sensors["imu"]
    assert table.columns == ("vehicle", *IMU_COLUMNS)
    per = [table.data[table["vehicle"] == i, 1:] for i in range(3)]
    assert all(len(p) == 5 for p in per)  # 500 Hz over a 10 ms period
    for i in range(3):
        single = Simulator(setup, action="rotor_speed", control_hz=100.0)
        single.reset(seed=11 + i)
        single.step(w)
        np.testing.assert_array_equal(single.sensors["imu"].data, per[i])
    assert not np.array_equal(per[0][:, 1:], per[1][:, 1:])  # same states, independent noise
    batch.reset(seed=[11, 12, 13])
    batch.step(np.tile(w, (3, 1)))
    np.testing.assert_array_equal(batch.sensors["imu"].data, table.data)
    batch.reset()  # no seed: the streams go on, a new episode's noise
    batch.step(np.tile(w, (3, 1)))
    assert not np.array_equal(batch.sensors["imu"].data[:, 2:], table.data[:, 2:])
    fresh = BatchSimulator(setup, 2, action="rotor_speed", control_hz=100.0)  # never seeded: scenario seed + i
    fresh.step(np.tile(w, (2, 1)))
    single = Simulator(setup, action="rotor_speed", control_hz=100.0)
    single.step(w)
    got = fresh.sensors["mocap"]
    np.testing.assert_array_equal(got.data[got["vehicle"] == 0, 1:], single.sensors["mocap"].data)
    assert not np.array_equal(got.data[got["vehicle"] == 0, 2:], got.data[got["vehicle"] == 1, 2:])


def test_readings_beyond_the_setups_duration_go_on_and_rest_reads_minus_g():
    """Past the scenario's duration the noise goes on in new blocks (bias walk continuous); at rest
    on the ground the accelerometer reads -g along body z plus its bias (docs/physics.md)."""
    sc = tomllib.loads(resources.files("quadsim.io.scenarios").joinpath("imu-rest.toml").read_text())
    sc["simulation"]["duration"] = 0.02
    setup = scenario_setup(sc)
    sim = Simulator(setup, action="rotor_speed", control_hz=100.0)
    sim.reset()
    acc = []
    for _ in range(40):
        sim.step(np.zeros(4))
        acc.append(sim.sensors["imu"].data)
    acc = np.vstack(acc)
    assert len(acc) == 200 and sim.time == pytest.approx(0.4)
    np.testing.assert_allclose(acc[100:, 1:4].mean(axis=0), [0.05, -0.03, 0.08 - 9.81], atol=0.02)  # settled
    np.testing.assert_allclose(np.diff(acc[:, 0]), 0.002, atol=1e-12)


def test_no_sensors_no_tables_and_bad_seed_names_the_key():
    setup = scenario_setup("damped-spin")
    assert Simulator(setup).sensors == {}
    batch = BatchSimulator(scenario_setup(_scenario("damped-spin", 0.1)), 2)
    with pytest.raises(ValueError, match="seed: give an int or 2 ints"):
        batch.reset(seed=[1, 2, 3])


def test_noise_blocks_chain_the_bias_walk():
    """A stream's samples come in blocks drawn as the single run draws its table; a later block's
    bias walk starts one step after the last bias (no repeated value at the seam)."""
    from quadsim.sim.sensors import imu_noise
    from quadsim.sim.step_sensors import BlockStream, imu_draw

    imu = scenario_setup(_scenario("damped-spin", 0.1)).sensors.imu
    got = BlockStream(np.random.default_rng(4), 3, imu_draw(imu)).take(7)
    rng = np.random.default_rng(4)
    blocks = [imu_noise(rng, imu, 3)]
    for _ in range(2):
        blocks.append(imu_noise(rng, imu, 3, (blocks[-1].accel_bias[-1], blocks[-1].gyro_bias[-1])))
    for k in range(4):
        np.testing.assert_array_equal(got[k], np.concatenate([b[k] for b in blocks])[:7])
    np.testing.assert_array_equal(got[0][0], imu.accel_bias)  # the walk starts at the initial bias
    assert np.all(np.diff(got[0], axis=0) != 0)  # and steps at every sample, the seams included


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the broken state overflows
def test_a_vehicle_that_breaks_reads_its_last_row_then_nothing():
    """As the single run of a run that diverged: the rows up to the last valid state, then none."""
    setup = scenario_setup(_scenario("damped-spin", 0.1))
    sim = Simulator(setup, action="rotor_speed", control_hz=100.0)
    x = setup.x0.copy()
    x[10:13] = [1e160, 0.0, 0.0]  # finite, but the first Runge-Kutta stage overflows
    sim.reset(state=x)
    sim.step(setup.command.values[0])
    assert sim.status is quadsim.RunStatus.DIVERGED and sim.time == 0.0
    assert sim.sensors["imu"].data[:, 0].tolist() == [0.0] and sim.sensors["mocap"].data[:, 0].tolist() == [0.0]
    sim.step(setup.command.values[0])
    assert len(sim.sensors["imu"].data) == 0 and len(sim.sensors["mocap"].data) == 0


def test_a_smaller_noise_block_bounds_the_memory_and_keeps_the_seeding():
    """sensor_block: blocks of that many samples (other noise than the single run's, the same
    seeded way: a batch vehicle equals a single simulator with the same block and seed)."""
    setup = scenario_setup(_scenario("damped-spin", 1.0))
    w = setup.command.values[0]
    batch = BatchSimulator(setup, 2, control_hz=100.0, sensor_block=3)
    single = Simulator(setup, control_hz=100.0, sensor_block=3)
    assert batch._readout._block == {"imu": 3, "mocap": 3}
    assert Simulator(setup).batch._readout._block["imu"] == 501  # 1 s at 500 Hz, t = 0 and 1 s included
    batch.reset(seed=4)
    single.reset(seed=5)
    for _ in range(3):
        batch.step(np.tile(w, (2, 1)))
        single.step(w)
        np.testing.assert_array_equal(batch.sensor_rows("imu")[1], single.sensors["imu"].data)
    with pytest.raises(ValueError, match="sensor_block: must be >= 1"):
        BatchSimulator(setup, 1, sensor_block=0)
