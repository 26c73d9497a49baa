"""Proximal Policy Optimization in JAX for quadsim's vector environments (optional extra ``train``).

Written for this repository from the papers' equations (no code from other projects):

* Schulman, Wolski, Dhariwal, Radford & Klimov 2017, "Proximal Policy Optimization Algorithms"
  (arXiv:1707.06347): the clipped surrogate
  :math:`L^{CLIP} = \\hat E_t[\\min(r_t \\hat A_t, \\mathrm{clip}(r_t, 1-\\epsilon, 1+\\epsilon)\\hat A_t)]`,
  :math:`r_t = \\pi_\\theta(a_t|s_t)/\\pi_{old}(a_t|s_t)` (their eq. 7); the combined objective
  :math:`L^{CLIP} - c_1 L^{VF} + c_2 S[\\pi_\\theta]` with the squared-error value loss and the
  entropy bonus (eq. 9); N actors x T steps per iteration, K epochs of minibatch Adam (Algorithm 1).
* Schulman, Moritz, Levine, Jordan & Abbeel 2016, "High-Dimensional Continuous Control Using
  Generalized Advantage Estimation" (arXiv:1506.02438): :math:`\\delta_t = r_t + \\gamma V(s_{t+1}) - V(s_t)`,
  :math:`\\hat A_t = \\sum_l (\\gamma\\lambda)^l \\delta_{t+l}` (their eq. 16), computed backwards as
  :math:`\\hat A_t = \\delta_t + \\gamma\\lambda \\hat A_{t+1}`; the value target :math:`\\hat A_t + V(s_t)`.
* Pardo, Tavakoli, Levdik & Kormushev 2018, "Time Limits in Reinforcement Learning" (ICML): an
  episode cut by the time limit (truncated) bootstraps :math:`\\gamma V(s_{T})` from its last
  observation; a terminated one (crash) does not; the advantage recursion stops at both.
* Observation normalisation by the running mean and variance of all observations seen (the
  parallel update of Chan, Golub & LeVeque 1979), per-minibatch advantage normalisation, tanh
  MLPs with orthogonal initialisation (small last actor layer), a state-independent log standard
  deviation, global gradient-norm clipping and a linearly decaying learning rate: the choices
  studied by Andrychowicz et al. 2021, "What Matters in On-Policy Reinforcement Learning?" (ICLR)
  and Engstrom et al. 2020, "Implementation Matters in Deep Policy Gradients" (ICLR).
* Adam (Kingma & Ba 2015) from optax.

The policy is a diagonal Gaussian :math:`\\mathcal N(\\mu_\\theta(s), \\mathrm{diag}\\,\\sigma^2)`
over the unclipped action; the environment clips to [-1, 1]. Log-density and entropy of the
diagonal Gaussian: :math:`\\log\\pi = -\\tfrac12\\sum_i ((a_i-\\mu_i)/\\sigma_i)^2 - \\sum_i\\log\\sigma_i
- \\tfrac n2\\log 2\\pi`, :math:`S = \\sum_i \\log\\sigma_i + \\tfrac n2 (1 + \\log 2\\pi)`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from fly_policy import OBS_CLIP, PolicyFile, normalise

LOG_2PI = math.log(2.0 * math.pi)


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Hyper-parameters (docs/gym.md, "Training with PPO", has the values that worked)."""

    num_envs: int = 256  # N actors (vehicles of one vector env)
    rollout_steps: int = 64  # T agent steps per actor per iteration
    epochs: int = 5  # K passes over each batch
    minibatches: int = 4  # the N*T batch split in this many minibatches
    gamma: float = 0.99
    lam: float = 0.95  # GAE lambda
    clip: float = 0.2  # epsilon of the clipped surrogate
    lr: float = 1e-3  # Adam step size, decaying linearly to lr_final over the run
    lr_final: float = 0.0
    vf_coef: float = 0.5  # c_1
    ent_coef: float = 0.0  # c_2
    max_grad_norm: float = 0.5
    hidden: tuple[int, ...] = (64, 64)
    log_std_init: float = -1.0
    reward_scale: float = 0.1  # rewards are multiplied by this for the critic and the advantages


# -- network ----------------------------------------------------------------------------------
def _layers(key, sizes: list[int], last_gain: float) -> list[tuple[jnp.ndarray, jnp.ndarray]]:
    keys = jax.random.split(key, len(sizes) - 1)
    out = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        gain = last_gain if i == len(sizes) - 2 else math.sqrt(2.0)
        W = jax.nn.initializers.orthogonal(gain)(keys[i], (a, b), jnp.float32)
        out.append((W, jnp.zeros(b, jnp.float32)))
    return out


def init_params(key, n_obs: int, n_act: int, cfg: PPOConfig) -> dict[str, Any]:
    """Actor (mean), critic and log std; orthogonal weights, actor's last layer gain 0.01."""
    k_pi, k_v = jax.random.split(key)
    h = list(cfg.hidden)
    return {"pi": _layers(k_pi, [n_obs, *h, n_act], 0.01), "v": _layers(k_v, [n_obs, *h, 1], 1.0),
            "log_std": jnp.full(n_act, cfg.log_std_init, jnp.float32)}


def _mlp(layers, x):
    for W, b in layers[:-1]:
        x = jnp.tanh(x @ W + b)
    W, b = layers[-1]
    return x @ W + b


def _log_prob(mu, log_std, a):
    z = (a - mu) * jnp.exp(-log_std)
    return -0.5 * jnp.sum(z * z, axis=-1) - jnp.sum(log_std) - 0.5 * mu.shape[-1] * LOG_2PI


@jax.jit
def sample(params, obs_n, key):
    """Action drawn from the policy, its log-density and the value, for normalised observations (N, n_obs)."""
    mu = _mlp(params["pi"], obs_n)
    a = mu + jnp.exp(params["log_std"]) * jax.random.normal(key, mu.shape)
    return a, _log_prob(mu, params["log_std"], a), _mlp(params["v"], obs_n)[:, 0]


@jax.jit
def value(params, obs_n):
    """V(s) for normalised observations (N, n_obs)."""
    return _mlp(params["v"], obs_n)[:, 0]


def loss(params, batch, cfg: PPOConfig):
    """-(L^CLIP - c_1 L^VF + c_2 S) of one minibatch, and diagnostics (approximate KL, clip fraction)."""
    obs, act, logp_old, adv, ret = batch
    mu = _mlp(params["pi"], obs)
    logp = _log_prob(mu, params["log_std"], act)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    ratio = jnp.exp(logp - logp_old)
    surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1.0 - cfg.clip, 1.0 + cfg.clip) * adv).mean()
    v = _mlp(params["v"], obs)[:, 0]
    v_loss = 0.5 * jnp.mean((v - ret) ** 2)
    entropy = jnp.sum(params["log_std"]) + 0.5 * mu.shape[-1] * (1.0 + LOG_2PI)
    total = -surrogate + cfg.vf_coef * v_loss - cfg.ent_coef * entropy
    stats = {"loss": total, "surrogate": surrogate, "value_loss": v_loss, "entropy": entropy,
             "approx_kl": jnp.mean((ratio - 1.0) - (logp - logp_old)), "clip_frac": jnp.mean(jnp.abs(ratio - 1.0) > cfg.clip)}
    return total, stats


def make_optimizer(cfg: PPOConfig):
    """Adam with global gradient-norm clipping; its step size is set before every update
    (:meth:`PPO.iterate`: linear decay over the run's budget of steps or time)."""
    adam = optax.inject_hyperparams(optax.adam)(learning_rate=cfg.lr, eps=1e-5)
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), adam)


def set_learning_rate(opt_state, lr: float):
    """``opt_state`` of :func:`make_optimizer` with the step size ``lr``."""
    opt_state[1].hyperparams["learning_rate"] = jnp.asarray(lr, jnp.float32)
    return opt_state


def make_update(cfg: PPOConfig, opt) -> Callable:
    """One jitted pass of K epochs x minibatches over a batch (random permutation per epoch)."""

    def sgd_step(carry, mb):
        params, opt_state = carry
        (_, stats), grads = jax.value_and_grad(loss, has_aux=True)(params, mb, cfg)
        updates, opt_state = opt.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), stats

    @jax.jit
    def update(params, opt_state, batch, key):
        n = batch[0].shape[0]
        size = n // cfg.minibatches

        def epoch(carry, k):
            perm = jax.random.permutation(k, n)[: size * cfg.minibatches]
            mbs = tuple(x[perm].reshape(cfg.minibatches, size, *x.shape[1:]) for x in batch)
            return jax.lax.scan(sgd_step, carry, mbs)

        (params, opt_state), stats = jax.lax.scan(epoch, (params, opt_state), jax.random.split(key, cfg.epochs))
        return params, opt_state, jax.tree_util.tree_map(jnp.mean, stats)

    return update


# -- data -------------------------------------------------------------------------------------
class RunningNorm:
    """Running mean and variance of observations (Chan, Golub & LeVeque 1979: merging the
    counts, means and sums of squared deviations of two sets)."""

    def __init__(self, n: int) -> None:
        self.mean = np.zeros(n)
        self.var = np.ones(n)
        self.count = 1e-4

    def update(self, x: np.ndarray) -> None:
        x = x.reshape(-1, x.shape[-1]).astype(np.float64)
        m, v, k = x.mean(axis=0), x.var(axis=0), x.shape[0]
        total = self.count + k
        d = m - self.mean
        self.mean = self.mean + d * k / total
        self.var = (self.var * self.count + v * k + d * d * self.count * k / total) / total
        self.count = total

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return normalise(obs, self.mean, self.var)


def gae(rew, val, next_val, terminated, done, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and value targets (T, N) by GAE(lambda) (module docstring).

    ``next_val[t]`` is V of the observation after step t (the episode's last observation where
    it ended at t); ``terminated`` zeroes that bootstrap, ``done`` (terminated or truncated)
    stops the recursion."""
    T = rew.shape[0]
    adv = np.zeros_like(rew)
    last = np.zeros(rew.shape[1])
    for t in range(T - 1, -1, -1):
        delta = rew[t] + gamma * next_val[t] * (1.0 - terminated[t]) - val[t]
        last = delta + gamma * lam * (1.0 - done[t]) * last
        adv[t] = last
    return adv, adv + val


# -- training ---------------------------------------------------------------------------------
@dataclasses.dataclass
class IterationLog:
    """What one iteration reports."""

    iteration: int
    env_steps: int
    wall_s: float
    episodes: int
    episode_return: float  # mean over the episodes that ended in this iteration (stochastic policy)
    episode_error: float  # their mean position error over the episode [m]
    stats: dict[str, float]


class PPO:
    """A PPO learner on one vector env (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``)."""

    def __init__(self, env, cfg: PPOConfig, seed: int = 0) -> None:
        self.env, self.cfg = env, cfg
        self.n_obs = env.single_observation_space.shape[0]
        self.n_act = env.single_action_space.shape[0]
        key = jax.random.PRNGKey(seed)
        key, k_init = jax.random.split(key)
        self.key = key
        self.params = init_params(k_init, self.n_obs, self.n_act, cfg)
        self.opt = make_optimizer(cfg)
        self.opt_state = self.opt.init(self.params)
        self._update = make_update(cfg, self.opt)
        self.norm = RunningNorm(self.n_obs)
        self.obs, _ = env.reset(seed=seed)
        self.norm.update(self.obs)
        self.ep_ret = np.zeros(cfg.num_envs)
        self.ep_err = np.zeros(cfg.num_envs)
        self.ep_len = np.zeros(cfg.num_envs)
        self.iteration = 0
        self.env_steps = 0

    def _key(self):
        self.key, k = jax.random.split(self.key)
        return k

    def rollout(self):
        """T steps of every actor; returns the batch arrays and the finished episodes' (return, error)."""
        cfg, env = self.cfg, self.env
        T, N = cfg.rollout_steps, cfg.num_envs
        obs_b = np.zeros((T, N, self.n_obs), np.float32)
        act_b = np.zeros((T, N, self.n_act), np.float32)
        logp_b, val_b, rew_b, next_b, term_b, done_b = (np.zeros((T, N)) for _ in range(6))
        finished_ret, finished_err = [], []
        obs_n = self.norm(self.obs)
        a, logp, v = sample(self.params, obs_n, self._key())
        raw = []
        for t in range(T):
            a_np = np.asarray(a)
            obs_b[t], act_b[t], logp_b[t], val_b[t] = obs_n, a_np, np.asarray(logp), np.asarray(v)
            obs, r, term, trunc, info = env.step(np.clip(a_np, -1.0, 1.0))
            raw.append(obs)
            done = term | trunc
            self.ep_ret += r
            self.ep_err += info["position_error"] if not done.any() else np.where(
                done, info["final_info"]["position_error"], info["position_error"])
            self.ep_len += 1
            rew_b[t], term_b[t], done_b[t] = r * cfg.reward_scale, term, done
            obs_n = self.norm(obs)
            a, logp, v = sample(self.params, obs_n, self._key())
            next_b[t] = np.asarray(v)
            if done.any():
                idx = np.flatnonzero(done)
                next_b[t, idx] = np.asarray(value(self.params, self.norm(info["final_obs"][idx])))
                finished_ret.extend(self.ep_ret[idx].tolist())
                finished_err.extend((self.ep_err[idx] / self.ep_len[idx]).tolist())
                self.ep_ret[idx] = self.ep_err[idx] = self.ep_len[idx] = 0.0
        self.obs = obs
        self.norm.update(np.stack(raw))
        self.env_steps += T * N
        adv, ret = gae(rew_b, val_b, next_b, term_b, done_b, cfg.gamma, cfg.lam)
        batch = (obs_b.reshape(T * N, -1), act_b.reshape(T * N, -1), logp_b.reshape(-1).astype(np.float32),
                 adv.reshape(-1).astype(np.float32), ret.reshape(-1).astype(np.float32))
        return batch, finished_ret, finished_err

    def iterate(self, t0: float, progress: float = 0.0) -> IterationLog:
        """One rollout and one update at the step size lr + (lr_final - lr) * ``progress`` (0 .. 1,
        the fraction of the run's budget spent); ``t0`` the start of the wall clock."""
        cfg = self.cfg
        t_roll = time.perf_counter()
        batch, rets, errs = self.rollout()
        t_upd = time.perf_counter()
        lr = cfg.lr + (cfg.lr_final - cfg.lr) * min(1.0, max(0.0, progress))
        self.opt_state = set_learning_rate(self.opt_state, lr)
        self.params, self.opt_state, stats = self._update(self.params, self.opt_state, batch, self._key())
        stats = {k: float(v) for k, v in stats.items()}
        t_end = time.perf_counter()
        stats.update(lr=lr, rollout_s=t_upd - t_roll, update_s=t_end - t_upd)
        self.iteration += 1
        return IterationLog(self.iteration, self.env_steps, t_end - t0, len(rets),
                            float(np.mean(rets)) if rets else math.nan, float(np.mean(errs)) if errs else math.nan,
                            stats)

    def policy_file(self, meta: dict[str, Any]) -> PolicyFile:
        """The current policy as a :class:`fly_policy.PolicyFile` (NumPy arrays)."""
        to_np = lambda layers: [(np.asarray(W), np.asarray(b)) for W, b in layers]  # noqa: E731
        return PolicyFile(pi=to_np(self.params["pi"]), v=to_np(self.params["v"]),
                          log_std=np.asarray(self.params["log_std"]), obs_mean=self.norm.mean.copy(),
                          obs_var=self.norm.var.copy(), meta=meta)


def evaluate(policy: PolicyFile, env, seed: int, steps: int) -> dict[str, float]:
    """Deterministic episodes of ``policy`` on the vector ``env`` (one per vehicle, ``steps`` agent
    steps, autoreset ignored): mean position error over the whole episode and over its second
    half [m], crash count; a vehicle that terminates counts ``max_distance`` for the rest."""
    obs, _ = env.reset(seed=seed)
    n = obs.shape[0]
    alive = np.ones(n, dtype=bool)
    err = np.zeros((steps, n))
    ret = np.zeros(n)
    bound = env.core.cfg.max_distance
    for k in range(steps):
        obs, r, term, trunc, info = env.step(policy.act(obs))
        done = term | trunc
        e = info["position_error"] if not done.any() else np.where(done, info["final_info"]["position_error"],
                                                                   info["position_error"])
        err[k] = np.where(alive, e, bound)
        ret += np.where(alive, r, 0.0)
        alive &= ~term
    per_episode = err.mean(axis=0)
    half = err[steps // 2:].mean(axis=0)
    return {"error_mean": float(per_episode.mean()), "error_median": float(np.median(per_episode)),
            "error_second_half": float(half.mean()), "error_final": float(err[-1].mean()),
            "return": float(ret.mean()), "crashed": int((~alive).sum()), "episodes": int(n)}


__all__ = ["OBS_CLIP", "PPO", "PPOConfig", "RunningNorm", "evaluate", "gae", "init_params", "loss"]
