"""Train PPO (scripts/ppo.py, JAX) on a quadsim vector env; optional extra ``train``.

    .venv/bin/pip install -e ".[gym,train]"
    PYTHONPATH=src python scripts/train_ppo.py --task hover --out out/ppo-hover
    PYTHONPATH=src python scripts/train_ppo.py --task track --out out/ppo-figure8

Trains on ``--envs`` vehicles of ``quadsim/Hover-v0`` / ``quadsim/Track-v0`` (the Crazyflie 2.1
preset by default) until ``--env-steps`` agent steps or ``--time-limit`` seconds, validating the
deterministic policy every ``--eval-every`` iterations and at the end on ``--eval-envs``
episodes (validation seeds; validation time is not training time). It keeps the validated policy
with the lowest mean position error over the second half of the episodes (``--select whole``: over
the whole episodes; none crashed; ``--last``: the last policy) and reports that policy on ``--test-envs`` fresh episodes (test seeds, apart
from the training and validation seeds). Writes into ``--out``: ``policy.npz``
(scripts/fly_policy.py reads it), ``curve.csv`` (one row per iteration), ``eval.csv`` (the
validations), ``learning_curve.png``, ``summary.json`` (hyper-parameters, wall times, load,
the test), and the run folder ``flight/`` of one deterministic episode of the kept policy
from the first test start (``quadsim view OUT/flight``).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

#: The base scenario of the training: the Crazyflie 2.1 preset, geometric controller gains and
#: limits for the closed-loop actions, 1 kHz physics (as quadsim.gym's default base, other preset).
CRAZYFLIE21 = {
    "name": "gym-crazyflie21",
    "vehicle": {"preset": "crazyflie21"},
    "controller": {"type": "geometric"},
    "reference": {"type": "setpoint", "position": [0.0, 0.0, -1.0]},
    "simulation": {"duration": 10.0, "dt": 0.001},
}
ENV_IDS = {"hover": "quadsim/Hover-v0", "track": "quadsim/Track-v0"}
#: Seeds of the validation episodes (checkpoint choice) and of the test episodes (the reported
#: numbers), plus ``--seed``: apart from each other and from the training's (``--seed`` + vehicle).
VALIDATION_SEED = 10_000_000
TEST_SEED = 20_000_000
#: The validation error each ``--select`` keeps the policy by.
SELECT_KEYS = {"second-half": "error_second_half", "whole": "error_mean"}
#: Hover starts for the hold test of a hover policy (``test_hold`` in summary.json): within 5 cm,
#: 5 cm/s, 2 deg and 0.1 rad/s per axis of the target, instead of the task's reach-and-hold box.
HOLD_START = {"start_position": 0.05, "start_velocity": 0.05, "start_tilt_deg": 2.0, "start_rate": 0.1}


def parse(argv=None) -> argparse.Namespace:
    from ppo import PPOConfig

    d = PPOConfig()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", choices=sorted(ENV_IDS), default="hover")
    ap.add_argument("--action", default="ctbr", help="action abstraction of the env (docs/gym.md)")
    ap.add_argument("--shape", default="figure8", help="track task: figure8 or circle")
    ap.add_argument("--max-steps", type=int, default=500, help="agent steps per episode (100 Hz)")
    ap.add_argument("--env-steps", type=float, default=8e6, help="stop after this many agent steps")
    ap.add_argument("--time-limit", type=float, default=480.0, help="stop after this many seconds of training")
    ap.add_argument("--envs", type=int, default=d.num_envs)
    ap.add_argument("--rollout", type=int, default=d.rollout_steps, help="agent steps per env per iteration")
    ap.add_argument("--epochs", type=int, default=d.epochs)
    ap.add_argument("--minibatches", type=int, default=d.minibatches)
    ap.add_argument("--gamma", type=float, default=d.gamma)
    ap.add_argument("--lam", type=float, default=d.lam)
    ap.add_argument("--clip", type=float, default=d.clip)
    ap.add_argument("--lr", type=float, default=d.lr)
    ap.add_argument("--lr-final", type=float, default=d.lr_final)
    ap.add_argument("--vf-coef", type=float, default=d.vf_coef)
    ap.add_argument("--ent-coef", type=float, default=d.ent_coef)
    ap.add_argument("--max-grad-norm", type=float, default=d.max_grad_norm)
    ap.add_argument("--hidden", type=int, nargs="+", default=list(d.hidden))
    ap.add_argument("--log-std", type=float, default=d.log_std_init, help="initial log standard deviation")
    ap.add_argument("--reward-scale", type=float, default=d.reward_scale)
    ap.add_argument("--eval-every", type=int, default=40, help="iterations between evaluations (0: only at the end)")
    ap.add_argument("--eval-envs", type=int, default=128, help="validation episodes per evaluation")
    ap.add_argument("--test-envs", type=int, default=256, help="fresh test episodes of the final policy")
    ap.add_argument("--last", action="store_true",
                    help="keep the last policy (default: the one with the lowest validation error, second half)")
    ap.add_argument("--precision", choices=("float64", "float32"), default="float64",
                    help="the env's physics float type (docs/gym.md, Precision)")
    ap.add_argument("--select", choices=("second-half", "whole"), default="second-half",
                    help="which validation error picks the kept policy: over the second half of the episodes "
                         "or over the whole episodes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="out/ppo", help="output folder (created; out/ is git-ignored)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if args.envs % args.minibatches or args.envs < 1:
        ap.error(f"--envs: must be a positive multiple of --minibatches ({args.minibatches}), got {args.envs}")
    return args


def config(args) -> "PPOConfig":  # noqa: F821
    from ppo import PPOConfig

    return PPOConfig(num_envs=args.envs, rollout_steps=args.rollout, epochs=args.epochs, minibatches=args.minibatches,
                     gamma=args.gamma, lam=args.lam, clip=args.clip, lr=args.lr, lr_final=args.lr_final,
                     vf_coef=args.vf_coef, ent_coef=args.ent_coef, max_grad_norm=args.max_grad_norm,
                     hidden=tuple(args.hidden), log_std_init=args.log_std, reward_scale=args.reward_scale)


def env_options(args) -> dict:
    opts = {"task": args.task, "action": args.action, "max_steps": args.max_steps, "scenario": CRAZYFLIE21}
    if args.precision != "float64":
        opts["precision"] = args.precision
    if args.task == "track":
        opts["shape"] = args.shape
    return opts


def plot_curve(curve: list[dict], evals: list[dict], title: str, path: Path, chosen: dict | None = None,
               chosen_key: str = "error_second_half") -> None:
    """Training episodes' mean position error and the evaluations' against wall time (log scale);
    the kept policy ``chosen`` marked on its ``chosen_key`` validation error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.4), dpi=90)
    t = [c["wall_s"] / 60 for c in curve if c["episodes"]]
    ax1.plot(t, [c["episode_return"] for c in curve if c["episodes"]], lw=1)
    ax1.set_xlabel("training wall time [min]")
    ax1.set_ylabel("episode return (training)")
    ax1.grid(alpha=0.3)
    ax2.semilogy(t, [100 * c["episode_error"] for c in curve if c["episodes"]], lw=1, label="training episodes")
    if evals:
        ax2.semilogy([e["wall_s"] / 60 for e in evals], [100 * e["error_mean"] for e in evals], "o-", ms=3,
                     label="validation, whole episode")
        ax2.semilogy([e["wall_s"] / 60 for e in evals], [100 * e["error_second_half"] for e in evals], "s--", ms=3,
                     label="validation, second half")
    if chosen is not None:
        ax2.semilogy([chosen["wall_s"] / 60], [100 * chosen[chosen_key]], "k*", ms=9, label="kept policy")
    ax2.axhline(5.0, color="k", lw=0.8, ls=":")
    ax2.set_xlabel("training wall time [min]")
    ax2.set_ylabel("mean position error [cm]")
    ax2.grid(alpha=0.3, which="both")
    ax2.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def hold_line(hold: dict | None) -> str:
    """The hold test's part of the closing line (hover policies)."""
    if hold is None:
        return ""
    return (f"; from hover starts ({hold['episodes']} episodes): mean position error {100 * hold['error_mean']:.2f} cm "
            f"(second half {100 * hold['error_second_half']:.2f}), crashed {hold['crashed']}")


def main(argv=None) -> int:
    t_start = time.perf_counter()
    args = parse(argv)
    try:
        import jax  # noqa: F401
        import optax  # noqa: F401
    except ImportError as exc:
        print(f"error: the train extra is not installed ({exc.name} missing): pip install -e '.[gym,train]'",
              file=sys.stderr)
        return 2
    import quadsim
    from fly_policy import fly, make_env, save_policy
    from ppo import PPO, evaluate

    cfg = config(args)
    out = Path(args.out)
    meta = {"env_id": ENV_IDS[args.task], "env_options": env_options(args), "hidden": list(cfg.hidden),
            "ppo": dataclasses.asdict(cfg)}
    try:
        env = make_env(meta, num_envs=cfg.num_envs)
    except ValueError as exc:  # a bad task option (the environment names the key)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    eval_env = make_env(meta, num_envs=args.eval_envs)
    out.mkdir(parents=True, exist_ok=True)
    per_iter = cfg.num_envs * cfg.rollout_steps
    iterations = max(1, int(args.env_steps // per_iter))
    learner = PPO(env, cfg, seed=args.seed)
    load = os.getloadavg()
    curve, evals = [], []
    t0 = time.perf_counter()
    eval_time = 0.0

    best: list = [math.inf, None, None]  # validation error (--select), policy, its evaluation

    def run_eval(log_wall: float) -> dict:
        nonlocal eval_time
        te = time.perf_counter()
        policy = learner.policy_file(meta)
        res = evaluate(policy, eval_env, seed=VALIDATION_SEED + args.seed, steps=args.max_steps)
        eval_time += time.perf_counter() - te
        res.update(iteration=learner.iteration, env_steps=learner.env_steps, wall_s=log_wall)
        evals.append(res)
        error = res[SELECT_KEYS[args.select]]
        if res["crashed"] == 0 and error < best[0]:
            best[:] = [error, policy, res]
        if not args.quiet:
            print(f"  validation @ {log_wall:6.1f} s: error {100 * res['error_mean']:.2f} cm (second half "
                  f"{100 * res['error_second_half']:.2f} cm), crashed {res['crashed']}/{res['episodes']}", flush=True)
        return res

    for it in range(iterations):
        spent = time.perf_counter() - t0 - eval_time
        log = learner.iterate(t0 + eval_time, progress=max(it / iterations, spent / args.time_limit))
        row = {"iteration": log.iteration, "env_steps": log.env_steps, "wall_s": log.wall_s, "episodes": log.episodes,
               "episode_return": log.episode_return, "episode_error": log.episode_error, **log.stats}
        curve.append(row)
        if not all(np.isfinite(v) for k, v in log.stats.items()):
            print(f"error: non-finite loss at iteration {log.iteration}: {log.stats}", file=sys.stderr)
            return 1
        if not args.quiet and (it % 10 == 0 or it == iterations - 1):
            print(f"iter {log.iteration:4d}  steps {log.env_steps / 1e6:6.2f} M  {log.wall_s:6.1f} s  return "
                  f"{log.episode_return:8.2f}  error {100 * log.episode_error:6.2f} cm  kl {log.stats['approx_kl']:.4f}  "
                  f"std {np.exp(np.asarray(learner.params['log_std'])).mean():.3f}  lr {log.stats['lr']:.1e}  rollout "
                  f"{log.stats['rollout_s']:.2f} s  update {log.stats['update_s']:.2f} s", flush=True)
        if args.eval_every and log.iteration % args.eval_every == 0:
            run_eval(log.wall_s)
        if log.wall_s >= args.time_limit:
            break
    train_wall = time.perf_counter() - t0 - eval_time
    last = evals[-1] if evals and evals[-1]["iteration"] == learner.iteration else run_eval(train_wall)
    chosen = last if args.last or best[1] is None else best[2]
    te = time.perf_counter()
    policy = learner.policy_file(meta) if args.last or best[1] is None else best[1]
    final = evaluate(policy, make_env(meta, num_envs=args.test_envs), seed=TEST_SEED + args.seed,
                     steps=args.max_steps)
    test_wall = time.perf_counter() - te
    hold = None
    if args.task == "hover":  # the same policy holding from hover starts (HOLD_START), other test seeds
        hold = evaluate(policy, make_env(meta, num_envs=args.test_envs, **HOLD_START), seed=TEST_SEED + 1_000_000
                        + args.seed, steps=args.max_steps)
    policy.meta = {**meta, "train": {"env_steps": learner.env_steps, "wall_s": train_wall,
                                     "chosen_iteration": chosen["iteration"], "validation": chosen, "test": final}}
    save_policy(out / "policy.npz", policy)
    for name, rows in (("curve.csv", curve), ("eval.csv", evals)):
        with (out / name).open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    title = (f"PPO, {args.task}{' ' + args.shape if args.task == 'track' else ''}, {args.action}, crazyflie21, "
             f"{cfg.num_envs} envs: {learner.env_steps / 1e6:.1f} M steps in {train_wall / 60:.1f} min")
    plot_curve(curve, evals, title, out / "learning_curve.png", chosen, SELECT_KEYS[args.select])
    result, err = fly(policy, seed=TEST_SEED + args.seed)  # the first test start
    quadsim.write_results(result, out / "flight")
    summary = {"args": vars(args), "ppo": dataclasses.asdict(cfg), "iterations": learner.iteration,
               "env_steps": learner.env_steps, "train_wall_s": train_wall, "eval_wall_s": eval_time,
               "test_wall_s": test_wall, "total_wall_s": time.perf_counter() - t_start,
               "loadavg_start": load, "loadavg_end": os.getloadavg(), "chosen": chosen, "test": final,
               "test_hold": hold, "hold_start": HOLD_START if hold is not None else None, "flight_error_mean": err}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    print(f"trained {learner.env_steps / 1e6:.2f} M steps in {train_wall:.1f} s (+{eval_time:.1f} s validation, "
          f"{summary['total_wall_s']:.1f} s in all; load {load[0]:.1f} -> {os.getloadavg()[0]:.1f}); the policy of "
          f"iteration {chosen['iteration']} ({chosen['wall_s']:.1f} s) on {final['episodes']} fresh test "
          f"episodes: mean position error {100 * final['error_mean']:.2f} cm (median {100 * final['error_median']:.2f}, "
          f"second half {100 * final['error_second_half']:.2f}, final {100 * final['error_final']:.2f}), crashed "
          f"{final['crashed']}{hold_line(hold)}; wrote {out}/ (quadsim view {out / 'flight'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
