"""The steppable simulator: bit-equal to quadsim.simulate open loop, batch equals single, action modes act."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import quadsim
from quadsim.gym.simulators import BatchSimulator, Simulator, scenario_setup
from quadsim.sim.columns import trajectory_table
from quadsim.sim.stepper import PARALLEL_MIN_VEHICLES, action_mode

GYM_BASE = {"vehicle": {"preset": "crazyflie2"}, "controller": {"type": "geometric"},
            "reference": {"type": "setpoint", "position": [0.0, 0.0, -1.0]},
            "simulation": {"duration": 2.0, "dt": 0.001}}


def _stepped_table(name: str, overrides: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    setup = scenario_setup(name, overrides)
    assert setup.command.times.shape[0] == 1  # a constant command: the stepper's zero-order hold is exact
    sim = Simulator(setup, action="rotor_speed" if setup.command.kind == 0 else "rotor_thrust")
    X = [sim.reset()]
    for _ in range(len(setup.t_grid) - 1):
        X.append(sim.step(setup.command.values[0]))
    X = np.array(X)
    nb = 13
    omega = X[:, nb:] if X.shape[1] > nb else np.repeat(sim.omega[None], len(X), 0)
    table = trajectory_table(setup.t_grid, X[:, :nb], setup.model, omega, setup.frame)
    result = quadsim.simulate(name, overrides=overrides)
    return table, result.data[:, :table.shape[1]]


@pytest.mark.parametrize("name", ["damped-spin", "rotor-failure"])
def test_rotor_speed_steps_equal_simulate_to_the_bit(name):
    """Open loop, constant command: the papers' plant (damped-spin) and the effects plant with a
    rotor fault (rotor-failure) stepped one physics step per call equal quadsim.simulate exactly."""
    stepped, simulated = _stepped_table(name, ("simulation.duration=0.5",))
    assert stepped.shape == simulated.shape
    assert np.abs(stepped[-1, 3:6]).max() > 0 or np.abs(stepped[-1, 10:13]).max() > 0  # it moved
    np.testing.assert_array_equal(stepped, simulated)


def test_batch_equals_single_to_the_bit():
    """The parallel kernel (prange over vehicles) against one serial simulator per vehicle."""
    rng = np.random.default_rng(3)
    setup = scenario_setup(GYM_BASE)
    n = PARALLEL_MIN_VEHICLES
    batch = BatchSimulator(setup, n, action="ctbr", control_hz=100.0)
    assert batch._parallel
    singles = [Simulator(setup, action="ctbr", control_hz=100.0) for _ in range(n)]
    for s in singles:
        s.reset()
    for _ in range(30):
        A = np.column_stack([rng.uniform(0.2, 0.4, n), rng.uniform(-2, 2, (n, 3))])
        batch.step(A)
        for i, s in enumerate(singles):
            s.step(A[i])
    np.testing.assert_array_equal(batch.X, np.array([s.state for s in singles]))
    assert np.abs(batch.X[:, 10:13]).max() > 0.1


def test_position_mode_reaches_the_set_point():
    sim = Simulator.from_scenario(GYM_BASE, action="position", control_hz=100.0)
    sim.reset()
    for _ in range(300):
        x = sim.step([0.5, -0.3, -1.2, 0.2])
    np.testing.assert_allclose(x[:3], [0.5, -0.3, -1.2], atol=1e-3)


def test_velocity_mode_reaches_the_set_point():
    sim = Simulator.from_scenario(GYM_BASE, action="velocity", control_hz=100.0)
    sim.reset()
    for _ in range(200):
        sim.step([1.0, 0.0, 0.0, 0.0])
    v_B = sim.state[3:6]  # yaw 0, level: body = world axes to first order
    np.testing.assert_allclose(v_B, [1.0, 0.0, 0.0], atol=2e-2)


def test_attitude_and_rate_modes_follow_the_command():
    sim = Simulator.from_scenario(GYM_BASE, action="ct_attitude", control_hz=100.0)
    sim.reset()
    m_g = sim.batch.setup.control.nominal.hover_thrust
    for _ in range(50):
        x = sim.step([m_g, 0.2, 0.0, 0.0])
    roll = np.arctan2(2 * (x[6] * x[7] + x[8] * x[9]), 1 - 2 * (x[7] ** 2 + x[8] ** 2))
    assert roll == pytest.approx(0.2, abs=5e-3)
    rate = Simulator.from_scenario(GYM_BASE, action="ctbr", control_hz=100.0)
    rate.reset()
    for _ in range(20):  # first order, time constant 1 / k_omega
        x = rate.step([m_g, 1.5, 0.0, 0.0])
    assert x[10] == pytest.approx(1.5, abs=1e-2)


def test_bad_arguments_name_the_key():
    setup = scenario_setup(GYM_BASE)
    with pytest.raises(ValueError, match="action: unknown 'thrust'"):
        action_mode("thrust")
    with pytest.raises(ValueError, match="control_hz"):
        Simulator(setup, control_hz=300.0)
    with pytest.raises(ValueError, match="state: 12 columns"):
        Simulator(setup).reset(state=np.zeros(12))


def test_diverged_vehicle_is_frozen_and_flagged():
    sim = Simulator.from_scenario(GYM_BASE, action="rotor_speed")
    sim.reset(state=np.r_[np.zeros(6), [1.0, 0, 0, 0], [np.inf, 0, 0]])
    sim.step(np.full(4, 1000.0))
    assert sim.status is quadsim.RunStatus.DIVERGED
    frozen = sim.state
    sim.step(np.full(4, 1000.0))
    np.testing.assert_array_equal(sim.state, frozen)


def test_effects_batch_equals_single_to_the_bit():
    """The parallel effects kernel (motor dynamics, drag, a rotor fault) against serial simulators."""
    setup = scenario_setup("motors-geometric", ("simulation.duration=0.5",))
    assert setup.effects.on
    n = PARALLEL_MIN_VEHICLES
    batch = BatchSimulator(setup, n, action="velocity")
    single = Simulator(setup, action="velocity")
    rng = np.random.default_rng(5)
    A = np.column_stack([rng.uniform(-1, 1, (n, 3)), rng.uniform(-1, 1, n)])
    states = []
    for i in range(n):
        single.reset()
        for _ in range(20):
            single.step(A[i])
        states.append(single.state)
    for _ in range(20):
        batch.step(A)
    np.testing.assert_array_equal(batch.X, np.array(states))
    assert batch.X.shape[1] > 13  # motor speeds are states


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("action", ["rotor_speed", "ctbr"])
def test_blocks_with_resets_and_a_broken_vehicle_equal_singles_to_the_bit(action, precision):
    """Several structure-of-arrays blocks (the last one partial), vehicles reset at different
    times (so a block mixes step lengths (k + 1) dt - k dt) and one vehicle that breaks: each row
    equals a serial single simulator driven the same way, in either precision."""
    from quadsim.integrate.batch import BLOCK

    setup = dataclasses.replace(scenario_setup(GYM_BASE), precision=precision)
    n = (2 * BLOCK if precision == "float64" else 4 * BLOCK) + 5
    rng = np.random.default_rng(9)
    batch = BatchSimulator(setup, n, action=action, control_hz=100.0)
    assert batch._parallel
    singles = [Simulator(setup, action=action, control_hz=100.0) for _ in range(n)]
    for s in singles:
        s.reset()
    broken = np.r_[np.zeros(6), [1.0, 0, 0, 0], [np.nan, 0, 0]]
    for k in range(40):
        if action == "rotor_speed":
            A = rng.uniform(1500.0, 2100.0, (n, 4))
        else:
            A = np.column_stack([rng.uniform(0.2, 0.4, n), rng.uniform(-2, 2, (n, 3))])
        mask = rng.uniform(size=n) < 0.05
        mask[7] = k == 10  # broken at step 10, then left alone
        states = np.repeat(setup.x0[None], n, 0)
        states[:, 10:13] = rng.normal(scale=0.5, size=(n, 3))
        if k == 10:
            states[7] = broken
        batch.reset(states, mask=mask)
        for i in np.flatnonzero(mask):
            singles[i].reset(state=states[i])
        batch.step(A)
        for i, s in enumerate(singles):
            s.step(A[i])
    assert len(set(batch._st.STEP.tolist())) > 3  # the blocks mixed step counts
    assert batch.status[7] == int(quadsim.RunStatus.DIVERGED)
    np.testing.assert_array_equal(batch.X, np.array([s.state for s in singles]))
    np.testing.assert_array_equal(batch.status, [int(s.status) for s in singles])
    np.testing.assert_array_equal(batch.time, [s.time for s in singles])


def _hover_flight(sim: BatchSimulator) -> BatchSimulator:
    """Two seconds of CTBR set points about hover from a tilted, spinning start."""
    setup = sim.setup
    x0 = setup.x0.copy()
    x0[6:10] = [np.cos(0.15), np.sin(0.15), 0.0, 0.0]
    x0[10:13] = [1.0, -0.5, 0.3]
    sim.reset(state=x0)
    m_g = setup.control.nominal.hover_thrust
    for k in range(200):
        sim.step(np.tile([m_g * (1.0 + 0.1 * np.sin(0.1 * k)), 0.5 * np.cos(0.05 * k), -0.3, 0.2], (sim.n, 1)))
    return sim


def _ctbr(precision: str, n: int = 1, params=None) -> BatchSimulator:
    setup = scenario_setup(GYM_BASE, (f'simulation.precision="{precision}"',))
    return BatchSimulator(setup, n, action="ctbr", control_hz=100.0, params=params)


def test_float32_physics_steps_in_float32_close_to_float64():
    """``simulation.precision = "float32"``: the state after each step is a float32 state (the
    physics computed in float32), within float32 round-off of the float64 flight; the attitude
    stays a unit quaternion."""
    f64, f32 = _hover_flight(_ctbr("float64")), _hover_flight(_ctbr("float32"))
    assert f32.precision == "float32" and f64.precision == "float64"
    x32, x64 = f32.X[0], f64.X[0]
    np.testing.assert_array_equal(x32, x32.astype(np.float32))  # representable: computed in float32
    assert not np.array_equal(x64, x64.astype(np.float32))
    assert np.abs(x64[:3] - [0.0, 0.0, -1.0]).max() > 0.05  # it flew somewhere
    np.testing.assert_allclose(x32[:3], x64[:3], atol=2e-4)  # position [m]
    np.testing.assert_allclose(x32[3:6], x64[3:6], atol=2e-4)  # velocity [m/s]
    np.testing.assert_allclose(x32[10:13], x64[10:13], atol=2e-3)  # rates [rad/s]
    assert np.linalg.norm(x32[6:10]) == pytest.approx(1.0, abs=1e-6)


def test_float32_set_params_reach_the_kernel():
    """Per-vehicle parameters (the kernel keeps them by block, in float32): vehicle i of a batch
    flies the mass ``set_params`` gave it, as a single simulator built with that mass."""
    n = PARALLEL_MIN_VEHICLES + 3
    nominal = _hover_flight(_ctbr("float32", n))
    heavy = dataclasses.replace(nominal.setup.plant, mass=nominal.setup.plant.mass * 1.2)
    changed = _ctbr("float32", n)
    changed.set_params(n - 1, heavy)
    _hover_flight(changed)
    single = _hover_flight(_ctbr("float32", 1, params=[heavy]))
    assert not np.array_equal(single.X[0], nominal.X[n - 1])  # the mass matters
    np.testing.assert_array_equal(changed.X[n - 1], single.X[0])
    np.testing.assert_array_equal(changed.X[: n - 1], nominal.X[: n - 1])


def test_float32_with_optional_physics_is_refused():
    setup = dataclasses.replace(scenario_setup("motors-geometric"), precision="float32")
    with pytest.raises(ValueError, match="simulation.precision: \"float32\" steps the papers' plant only"):
        BatchSimulator(setup, 2)
