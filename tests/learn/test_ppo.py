"""The PPO recipe (scripts/ppo.py, scripts/fly_policy.py): skipped without the ``train`` extra (JAX, optax)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("jax")
pytest.importorskip("optax")

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
sys.path.insert(0, str(SCRIPTS))

import fly_policy  # noqa: E402
import ppo  # noqa: E402
import train_ppo  # noqa: E402


def test_gae_matches_the_discounted_sum_of_td_errors():
    rng = np.random.default_rng(0)
    T, N, gamma, lam = 7, 3, 0.9, 0.8
    rew, val, nxt = rng.normal(size=(T, N)), rng.normal(size=(T, N)), rng.normal(size=(T, N))
    term = np.zeros((T, N))
    done = np.zeros((T, N))
    term[3, 1] = done[3, 1] = 1.0  # a crash
    done[5, 2] = 1.0  # a time limit: bootstraps, but the sum stops
    adv, ret = ppo.gae(rew, val, nxt, term, done, gamma, lam)
    delta = rew + gamma * nxt * (1.0 - term) - val
    for i in range(N):
        for t in range(T):
            want, w = 0.0, 1.0
            for s in range(t, T):  # A_t = sum_l (gamma lam)^l delta_{t+l}, up to the episode's end
                want += w * delta[s, i]
                if done[s, i]:
                    break
                w *= gamma * lam
            assert adv[t, i] == pytest.approx(want, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(ret, adv + val)


def test_running_norm_equals_the_moments_of_all_data():
    rng = np.random.default_rng(1)
    parts = [rng.normal(3.0, 2.0, size=(k, 5)) for k in (10, 1, 37)]
    norm = ppo.RunningNorm(5)
    for p in parts:
        norm.update(p)
    allx = np.concatenate(parts)
    np.testing.assert_allclose(norm.mean, allx.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(norm.var, allx.var(axis=0), rtol=1e-4)


def test_clipped_surrogate_is_flat_beyond_the_clip_range():
    """The gradient of L^CLIP w.r.t. the log-density vanishes where the ratio left [1-eps, 1+eps] on the
    side the advantage favours (PPO paper, fig. 1)."""
    import jax
    import jax.numpy as jnp

    cfg = ppo.PPOConfig(hidden=(8,), vf_coef=0.0)
    params = ppo.init_params(jax.random.PRNGKey(0), 3, 2, cfg)
    obs = jnp.ones((4, 3))
    act = jnp.zeros((4, 2))
    logp_now = ppo._log_prob(ppo._mlp(params["pi"], obs), params["log_std"], act)
    adv = jnp.array([1.0, 1.0, -1.0, -1.0])
    # ratios 1.5 (A > 0: clipped), 1.05 (inside), 0.5 (A < 0: clipped), 0.95 (inside)
    logp_old = logp_now - jnp.log(jnp.array([1.5, 1.05, 0.5, 0.95]))
    ret = jnp.zeros(4)

    def surrogate(shift):
        batch = (obs, act, logp_old - shift, adv, ret)
        return ppo.loss(params, batch, cfg)[1]["surrogate"]

    g = jax.grad(lambda s: surrogate(s).sum())(jnp.zeros(4))
    # the loss normalises the advantages: same signs, so the clipped rows still have zero gradient
    assert float(g[0]) == 0.0 and float(g[2]) == 0.0
    assert float(g[1]) != 0.0 and float(g[3]) != 0.0


def test_a_few_iterations_on_8_envs_and_the_policy_file_round_trips(tmp_path):
    args = train_ppo.parse(["--envs", "8", "--rollout", "16", "--minibatches", "2", "--epochs", "2",
                            "--max-steps", "40"])
    cfg = train_ppo.config(args)
    meta = {"env_id": train_ppo.ENV_IDS["hover"], "env_options": train_ppo.env_options(args),
            "hidden": list(cfg.hidden)}
    env = fly_policy.make_env(meta, num_envs=cfg.num_envs)
    learner = ppo.PPO(env, cfg, seed=3)
    before = np.asarray(learner.params["pi"][0][0]).copy()
    logs = [learner.iterate(0.0, progress=k / 4) for k in range(4)]
    assert learner.env_steps == 4 * 8 * 16
    for log in logs:
        assert all(np.isfinite(v) for v in log.stats.values()), log.stats
    finished = [log for log in logs if log.episodes]
    assert finished and all(np.isfinite(log.episode_return) and np.isfinite(log.episode_error) for log in finished)
    assert not np.array_equal(before, np.asarray(learner.params["pi"][0][0])), "the update changed nothing"

    policy = learner.policy_file(meta)
    path = fly_policy.save_policy(tmp_path / "p" / "policy.npz", policy)
    back = fly_policy.load_policy(path)
    assert back.meta == meta
    for a, b in zip(policy.pi + policy.v, back.pi + back.v):
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
    obs = np.random.default_rng(0).normal(size=(5, learner.n_obs)).astype(np.float32)
    np.testing.assert_array_equal(policy.act(obs), back.act(obs))
    # the NumPy policy is the JAX network's mean action
    import jax.numpy as jnp

    mu = np.asarray(ppo._mlp(learner.params["pi"], jnp.asarray(learner.norm(obs))))
    np.testing.assert_allclose(back.act(obs), np.clip(mu, -1, 1), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(back.value(obs), np.asarray(ppo.value(learner.params, learner.norm(obs))),
                               rtol=1e-5, atol=1e-5)

    res = ppo.evaluate(back, fly_policy.make_env(meta, num_envs=4), seed=0, steps=40)
    assert res["episodes"] == 4 and np.isfinite(res["error_mean"]) and res["error_mean"] > 0.0


def test_a_flight_is_a_run_folder_that_view_reads(tmp_path):
    import quadsim
    from quadsim.viz.replay import replay_payload

    args = train_ppo.parse(["--envs", "4", "--minibatches", "2", "--max-steps", "30"])
    cfg = train_ppo.config(args)
    meta = {"env_id": train_ppo.ENV_IDS["hover"], "env_options": train_ppo.env_options(args),
            "hidden": list(cfg.hidden)}
    learner = ppo.PPO(fly_policy.make_env(meta, num_envs=4), cfg)
    policy = learner.policy_file(meta)
    result, err = fly_policy.fly(policy, seed=5)
    quadsim.write_results(result, tmp_path / "flight")
    back = quadsim.read_results(tmp_path / "flight")
    assert back.has_reference and back.frame == "NED"
    assert back.data.shape[0] == result.data.shape[0] <= 31
    np.testing.assert_allclose(back["x_ref"], 0.0)
    np.testing.assert_allclose(back["z_ref"], -1.0)
    e = np.sqrt((back["x"] - back["x_ref"]) ** 2 + (back["y"] - back["y_ref"]) ** 2 + (back["z"] - back["z_ref"]) ** 2)
    assert err == pytest.approx(e.mean(), rel=1e-6)
    payload = replay_payload(tmp_path / "flight")
    assert payload["runs"][0]["ref"] is not None


def test_bad_policy_file_is_one_error_line(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_text("not a policy")
    assert fly_policy.main([str(bad), str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "bad.npz" in err and err.count("\n") == 1
