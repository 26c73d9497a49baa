"""Train a linear hover policy with the cross-entropy method on the vector env (no extra needed).

    PYTHONPATH=src python scripts/train_cem.py [--action velocity] [--iterations 30] [--population 128]

Policy: a = tanh(W obs + b) (the env's float32 observation, actions in [-1, 1]). Each iteration
flies ``population`` candidates (Gaussian around the current mean, diagonal covariance) on
``episodes`` vehicles each, all at once in one ``quadsim/Hover-v0`` vector env (autoreset off by
using one episode of ``max_steps``), keeps the best ``elite`` fraction by mean episode return and
refits the mean and standard deviation (Rubinstein & Kroese 2004; with a decaying extra noise as Szita &
Lorincz 2006). The search starts wide on the weights of the errors to the target and narrow on
the others (attitude, body rates, previous action: a random weight there makes the yaw command
swing and the vehicle crash before the position terms can be judged). Prints per iteration the best and mean return and the final-step position error
of the elite mean; at the end evaluates the mean policy on fresh seeds.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import quadsim.gym  # noqa: F401


def rollout(env, W: np.ndarray, b: np.ndarray, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Returns per vehicle (episode return, mean position error over the last half [m]); ``W`` (N, na, no)."""
    obs, _ = env.reset(seed=seed)
    n = obs.shape[0]
    ret = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    err = np.zeros(n)
    for k in range(steps):
        a = np.tanh(np.einsum("nij,nj->ni", W, obs) + b).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        ret += np.where(alive, r, 0.0)
        if k >= steps // 2:
            err += np.where(alive, info["position_error"], 3.0)
        alive &= ~(term | trunc)
    return ret, err / (steps - steps // 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--action", default="velocity")
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--population", type=int, default=128)
    ap.add_argument("--episodes", type=int, default=8, help="vehicles (episodes) per candidate")
    ap.add_argument("--steps", type=int, default=300, help="agent steps per episode (100 Hz)")
    ap.add_argument("--elite", type=float, default=0.1)
    ap.add_argument("--std", type=float, default=0.3,
                    help="initial standard deviation of the weights on the position and velocity errors and the biases")
    ap.add_argument("--std-other", type=float, default=0.01,
                    help="initial standard deviation of the weights on attitude, body rates and previous action")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="cem_policy.npy", help="where the trained mean parameters go")
    args = ap.parse_args()
    pop, ep = args.population, args.episodes
    env = gym.make_vec("quadsim/Hover-v0", num_envs=pop * ep, vectorization_mode="vector_entry_point",
                       action=args.action, max_steps=args.steps + 1)
    no, na = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    rng = np.random.default_rng(args.seed)
    mean = np.zeros(na * no + na)
    std_w = np.full((na, no), args.std_other)
    std_w[:, :6] = args.std  # the errors to the target (observation columns 0-5)
    std = np.concatenate([std_w.ravel(), np.full(na, args.std)])
    n_elite = max(2, int(round(args.elite * pop)))
    t0 = time.perf_counter()
    for it in range(args.iterations):
        theta = mean + std * rng.standard_normal((pop, mean.size))
        full = np.repeat(theta, ep, axis=0)
        W, b = full[:, : na * no].reshape(-1, na, no), full[:, na * no:]
        ret, err = rollout(env, W, b, args.steps, seed=args.seed * 100_000 + it * pop * ep)
        score = ret.reshape(pop, ep).mean(axis=1)
        elite = np.argsort(score)[-n_elite:]
        mean = theta[elite].mean(axis=0)
        std = theta[elite].std(axis=0) + 0.1 * args.std_other * max(0.0, 1.0 - it / (0.7 * args.iterations))
        print(f"iter {it:3d}  best return {score.max():8.1f}  mean {score.mean():8.1f}  elite error "
              f"{err.reshape(pop, ep)[elite].mean():.3f} m  {time.perf_counter() - t0:6.1f} s", flush=True)
    W = np.repeat(mean[None, : na * no].reshape(1, na, no), pop * ep, axis=0)
    b = np.repeat(mean[None, na * no:], pop * ep, axis=0)
    ret, err = rollout(env, W, b, args.steps, seed=10 ** 8)
    print(f"trained mean policy on {pop * ep} fresh episodes: return {ret.mean():.1f}, mean position error over "
          f"the last half {err.mean() * 100:.2f} cm (median {np.median(err) * 100:.2f} cm), "
          f"training {time.perf_counter() - t0:.0f} s wall")
    np.save(args.out, mean)


if __name__ == "__main__":
    main()
