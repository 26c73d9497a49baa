"""The Gymnasium environments: check_env for every task and action, seeding, vector equals single."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quadsim.gym  # noqa: F401  (registers the environments)
from quadsim.gym import TASK_IDS
from quadsim.gym.core import DEFAULT_BASE
from quadsim.sim.stepper import ACTION_NAMES, PARALLEL_MIN_VEHICLES


@pytest.mark.parametrize("action", ACTION_NAMES)
@pytest.mark.parametrize("env_id", sorted(TASK_IDS.values()))
def test_check_env(env_id, action):
    env = gym.make(env_id, action=action, max_steps=50)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("action", ["rotor_speed", "ctbr"])
def test_check_env_float32_physics(action):
    env = gym.make("quadsim/Hover-v0", action=action, max_steps=50, precision="float32")
    assert env.unwrapped.core.sim.precision == "float32"
    check_env(env.unwrapped, skip_render_check=True)
    base = {**DEFAULT_BASE, "simulation": {**DEFAULT_BASE["simulation"], "precision": "float32"}}
    assert gym.make("quadsim/Hover-v0", scenario=base).unwrapped.core.sim.precision == "float32"
    with pytest.raises(ValueError, match="simulation.precision: unknown 'float16'"):
        gym.make("quadsim/Hover-v0", precision="float16")


def _episode(env, seed, n=120):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, te, tr, _ = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape).astype(np.float32))
        out.append(np.r_[obs, r, te, tr])
        if te or tr:
            break
    return out


def test_same_seed_same_episode():
    env = gym.make("quadsim/Track-v0", action="ctbr")
    a, b = _episode(env, 7), _episode(env, 7)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = _episode(env, 8)
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("n, precision", [(4, "float64"), (PARALLEL_MIN_VEHICLES + 3, "float64"),
                                          (2 * PARALLEL_MIN_VEHICLES + 3, "float32")])
@pytest.mark.parametrize("action", ["rotor_speed", "ctbr"])
def test_vector_env_equals_single_envs_to_the_bit(action, n, precision):
    """Over autoresets too (short episodes, random actions, the recover task's crashes); serial
    kernels (4 vehicles) and parallel ones (several blocks), the physics in float64 or float32."""
    seed, steps = 11, 60
    options = dict(action=action, max_steps=25, precision=precision)
    venv = gym.make_vec("quadsim/Recover-v0", num_envs=n, vectorization_mode="vector_entry_point", **options)
    assert venv.unwrapped.core.sim._parallel == (n >= PARALLEL_MIN_VEHICLES)
    assert venv.metadata["autoreset_mode"] is gym.vector.AutoresetMode.SAME_STEP
    singles = [gym.make("quadsim/Recover-v0", **options) for _ in range(n)]
    obs, _ = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], o)
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(steps):
        A = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(A)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(A[i])
            assert (r, te, tr) == (rew[i], term[i], trunc[i])
            if te or tr:
                np.testing.assert_array_equal(info["final_obs"][i], o)
                o, _ = env.reset()
                resets += 1
            np.testing.assert_array_equal(obs[i], o)
    assert resets >= n  # the comparison went through autoresets


def test_domain_randomisation_draws_per_reset_seeded():
    vary = [{"key": "vehicle.mass", "distribution": "uniform", "low": 0.025, "high": 0.033}]
    env = gym.make("quadsim/Hover-v0", randomize=vary).unwrapped
    masses = []
    for seed in (1, 1, 2):
        env.reset(seed=seed)
        masses.append(env.core.sim._plants.PV[0, 0])
    assert masses[0] == masses[1] != masses[2]
    assert all(0.025 <= m <= 0.033 for m in masses)
    with pytest.raises(ValueError, match="randomize: key 'wind.velocity' is not a vehicle key"):
        gym.make("quadsim/Hover-v0", randomize=[{"key": "wind.velocity", "distribution": "choice", "values": [[1, 0, 0]]}])


def test_bad_task_option_names_it():
    with pytest.raises(ValueError, match="shape: unknown 'square'"):
        gym.make("quadsim/Track-v0", shape="square")


@pytest.mark.parametrize("thrown", [False, True])
def test_start_states_equal_uniform_draws_to_the_bit(thrown):
    """The compiled episode starts from one ``random`` call per vehicle equal drawing each
    quantity with ``Generator.uniform`` in the documented order."""
    from quadsim.gym.kernels import START_DRAWS, START_DRAWS_THROWN, initial_states, start_states

    widths = np.array([0.5, 2.0 if thrown else 0.2, np.radians(60.0 if thrown else 10.0), np.pi, 8.0 if thrown else 0.5])
    P_T0, V_T0 = np.array([0.3, -0.2, -1.0]), np.array([0.1, 0.0, 0.0])
    k = 16
    x0 = np.r_[np.zeros(6), 1.0, np.zeros(6)]
    got, want = np.tile(x0, (k, 1)), np.tile(x0, (k, 1))
    U = np.array([np.random.default_rng(s).random(START_DRAWS_THROWN if thrown else START_DRAWS) for s in range(k)])
    steps, prev = np.ones(k, dtype=np.int64), np.ones((k, 4))
    start_states(U, np.arange(k), thrown, widths, P_T0, V_T0, got, steps, prev)
    assert not steps.any() and not prev.any()
    P, V, E, W = np.empty((k, 3)), np.empty((k, 3)), np.zeros((k, 3)), np.empty((k, 3))
    for s in range(k):
        rng = np.random.default_rng(s)
        P[s] = rng.uniform(-widths[0], widths[0], 3)
        V[s] = rng.uniform(-1.0, 1.0, 3) * widths[1]
        E[s, :2] = rng.uniform(-widths[2], widths[2], 2)
        E[s, 2] = rng.uniform(-np.pi, np.pi) if thrown else 0.0
        W[s] = rng.uniform(-1.0, 1.0, 3) * widths[4]
    initial_states(P + P_T0, V + V_T0, E, W, want)
    np.testing.assert_array_equal(got, want)
    assert np.abs(got[:, 10:13]).max() > 0.1


IMU_BASE = {**DEFAULT_BASE, "seed": 2,
            "sensors": {"imu": {"rate_hz": 500.0, "accel_noise_density": 1e-3, "gyro_noise_density": 1e-4}}}


def test_imu_observation_columns_and_check_env():
    """imu=True: 6 more columns, zero after the reset, then the specific force of a hover (-g on
    body z, FRD) and near-zero rates; check_env passes; without [sensors.imu] a clear error."""
    env = gym.make("quadsim/Hover-v0", scenario=IMU_BASE, imu=True, start_position=0.0, start_velocity=0.0,
                   start_tilt_deg=0.0, start_rate=0.0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (28,) and np.all(obs[-6:] == 0.0)
    obs, *_ = env.step(np.zeros(4, np.float32))  # a = 0: hover speeds
    np.testing.assert_allclose(obs[-6:-3], [0.0, 0.0, -9.81], atol=0.2)
    np.testing.assert_allclose(obs[-3:], 0.0, atol=0.02)
    check_env(gym.make("quadsim/Track-v0", scenario=IMU_BASE, imu=True, action="ctbr", max_steps=20).unwrapped,
              skip_render_check=True)
    with pytest.raises(ValueError, match=r"imu: the base scenario has no \[sensors.imu\]"):
        gym.make("quadsim/Hover-v0", imu=True)


def test_imu_vector_env_equals_single_envs_to_the_bit():
    """Each episode's sensor noise is seeded from its episode generator: vehicle i of the vector
    env reads what the single env with seed + i reads, over autoresets."""
    n, seed = 3, 5
    options = dict(scenario=IMU_BASE, imu=True, action="ctbr", max_steps=6)
    venv = gym.make_vec("quadsim/Hover-v0", num_envs=n, vectorization_mode="vector_entry_point", **options)
    singles = [gym.make("quadsim/Hover-v0", **options) for _ in range(n)]
    obs, _ = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    rng = np.random.default_rng(1)
    for _ in range(14):
        a = rng.uniform(-0.3, 0.3, (n, 4)).astype(np.float32)
        obs, *_ = venv.step(a)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(a[i])
            if te or tr:
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o)
    assert not np.array_equal(obs[0, -6:], obs[1, -6:])
