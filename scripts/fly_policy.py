"""Fly a trained policy file (``scripts/train_ppo.py``) as a quadsim run folder that ``quadsim view`` opens.

    PYTHONPATH=src python scripts/fly_policy.py POLICY.npz OUT_FOLDER [--seed 0] [--steps 1000]

Needs NumPy and Gymnasium only (no JAX): the policy is a tanh MLP evaluated here in NumPy. The
vehicle flies one episode of the task the policy was trained on (the same options and base
scenario, from the file), with the deterministic action (the Gaussian's mean, clipped to
[-1, 1]); the folder holds the trajectory at the agent rate with the target as the reference
columns (``x_ref, y_ref, z_ref, yaw_ref``), written by :func:`quadsim.write_results`, and the
mean position error in ``summary.json``'s metrics. Then: ``quadsim view OUT_FOLDER``.

The policy file (``.npz``): ``pi_W{i}``, ``pi_b{i}`` (actor layers), ``v_W{i}``, ``v_b{i}``
(critic), ``log_std``, ``obs_mean``, ``obs_var`` (the observation normaliser) and ``meta`` (a
JSON string: the environment id and options, hidden sizes, training summary).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

#: Normalised observations are clipped to this many standard deviations (train_ppo's normaliser).
OBS_CLIP = 10.0
OBS_EPS = 1e-8


def normalise(obs: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """(obs - mean) / sqrt(var + eps), clipped to +-OBS_CLIP (float32)."""
    return np.clip((obs - mean) / np.sqrt(var + OBS_EPS), -OBS_CLIP, OBS_CLIP).astype(np.float32)


def mlp(layers: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray) -> np.ndarray:
    """tanh hidden layers, linear output (NumPy; the JAX trainer's network)."""
    for W, b in layers[:-1]:
        x = np.tanh(x @ W + b)
    W, b = layers[-1]
    return x @ W + b


@dataclasses.dataclass
class PolicyFile:
    """The arrays and metadata of a policy file (:func:`save_policy` / :func:`load_policy`)."""

    pi: list[tuple[np.ndarray, np.ndarray]]
    v: list[tuple[np.ndarray, np.ndarray]]
    log_std: np.ndarray
    obs_mean: np.ndarray
    obs_var: np.ndarray
    meta: dict[str, Any]

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action (the mean, clipped to [-1, 1]) for raw observations (N, n_obs)."""
        x = normalise(np.asarray(obs, dtype=np.float64), self.obs_mean, self.obs_var)
        return np.clip(mlp(self.pi, x.astype(np.float64)), -1.0, 1.0).astype(np.float32)

    def value(self, obs: np.ndarray) -> np.ndarray:
        """The critic's value (N,) of raw observations (N, n_obs)."""
        x = normalise(np.asarray(obs, dtype=np.float64), self.obs_mean, self.obs_var)
        return mlp(self.v, x.astype(np.float64))[:, 0]


def save_policy(path, policy: PolicyFile) -> Path:
    """Write ``policy`` to ``path`` (``.npz``, see the module docstring); returns the path."""
    arrays: dict[str, np.ndarray] = {}
    for name in ("pi", "v"):
        for i, (W, b) in enumerate(getattr(policy, name)):
            arrays[f"{name}_W{i}"], arrays[f"{name}_b{i}"] = np.asarray(W), np.asarray(b)
    arrays.update(log_std=np.asarray(policy.log_std), obs_mean=np.asarray(policy.obs_mean),
                  obs_var=np.asarray(policy.obs_var), meta=np.array(json.dumps(policy.meta)))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    return path


def load_policy(path) -> PolicyFile:
    """The policy written by :func:`save_policy`; ValueError naming the file if it is not one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a policy file ({exc})") from None
    try:
        layers = {name: [(data[f"{name}_W{i}"].astype(np.float64), data[f"{name}_b{i}"].astype(np.float64))
                         for i in range(sum(k.startswith(f"{name}_W") for k in data))] for name in ("pi", "v")}
        return PolicyFile(pi=layers["pi"], v=layers["v"], log_std=data["log_std"], obs_mean=data["obs_mean"],
                          obs_var=data["obs_var"], meta=json.loads(str(data["meta"])))
    except (KeyError, ValueError) as exc:
        raise ValueError(f"{path}: not a policy file (missing or bad {exc})") from None


def make_env(meta: dict[str, Any], num_envs: int | None = None, **overrides: Any):
    """The environment of a policy's ``meta`` (single if ``num_envs`` is None, else the vector env)."""
    import gymnasium as gym

    import quadsim.gym  # noqa: F401  (registers the environments)

    options = {**meta["env_options"], **overrides}
    if num_envs is None:
        return gym.make(meta["env_id"], **options).unwrapped
    return gym.make_vec(meta["env_id"], num_envs=num_envs, vectorization_mode="vector_entry_point", **options)


def fly(policy: PolicyFile, seed: int = 0, steps: int | None = None):
    """One deterministic episode of ``policy`` from the start drawn with ``seed``: a SimResult
    (agent-rate rows, the target as reference), and the episode's mean position error [m]."""
    from quadsim.integrate.status import RunStatus
    from quadsim.sim.fly import REF_UNITS
    from quadsim.sim.metrics import REF_COLUMNS
    from quadsim.sim.result import SimResult, column_units

    opts = {} if steps is None else {"max_steps": int(steps)}
    env = make_env(policy.meta, **opts)
    core = env.core
    obs, _ = env.reset(seed=seed)
    rows, refs, errs = [core.sim.table()[0]], [np.append(core.P_T[0], 0.0)], [float(core.err[0, 0])]
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy.act(obs[None, :])[0])
        rows.append(core.sim.table()[0])
        refs.append(np.append(core.P_T[0], 0.0))
        errs.append(float(info["position_error"]))
    data = np.column_stack([np.array(rows), np.array(refs)])
    n_rot = core.n_rot
    units = column_units(n_rot)
    units.update(REF_UNITS)
    setup = core.sim.setup
    scenario = json.loads(json.dumps(setup.scenario, default=str))
    scenario["name"] = f"ppo-{policy.meta['env_options'].get('task', 'task')}"
    duration = float(data[-1, 0])
    scenario.setdefault("simulation", {})["duration"] = duration
    status = RunStatus.DIVERGED if terminated else RunStatus.COMPLETED
    err = np.array(errs)
    half = len(err) // 2
    result = SimResult(
        data=data, columns=core.sim.table_columns + REF_COLUMNS, units=units, status=status,
        reason="terminated (crash, bounds or tilt)" if terminated else "", frame="NED",
        attitude_model=setup.model.name.lower(), integrator=setup.integrator, dt=setup.dt, duration=duration,
        steps=len(rows) - 1, wall_time_s=0.0, scenario=scenario, scenario_hash=setup.scenario_hash,
        version=_version(),
        metrics={"position_error_mean": float(err.mean()), "position_error_mean_second_half": float(err[half:].mean()),
                 "position_error_final": float(err[-1])})
    return result, float(err.mean())


def _version() -> str:
    from quadsim._version import __version__

    return __version__


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", help="policy file (.npz) written by scripts/train_ppo.py")
    ap.add_argument("out", help="run folder to write (replaced if it is a run folder)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the start")
    ap.add_argument("--steps", type=int, default=None, help="agent steps (default: the task's max_steps)")
    args = ap.parse_args(argv)
    import quadsim

    try:
        policy = load_policy(args.policy)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    result, err = fly(policy, seed=args.seed, steps=args.steps)
    quadsim.write_results(result, args.out)
    print(f"wrote {args.out}: {result.steps} steps, {result.status.label}, mean position error {err * 100:.1f} cm "
          f"(second half {result.metrics['position_error_mean_second_half'] * 100:.1f} cm); quadsim view {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
