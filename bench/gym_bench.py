"""Env-steps per second of quadsim's vector env (agent 100 Hz over 1 kHz physics, 10 sub-steps).

    PYTHONPATH=src python bench/gym_bench.py [--sizes 1 1024 16384] [--steps 200]

Rows: vehicles, action (rotor_speed, ctbr), env-steps/s of ``QuadVectorEnv.step`` (the whole
Gymnasium step: action scaling, the compiled batch step, observations, reward, termination,
autoreset), physics vehicle-steps/s, and the time of one step; plus the Python overhead per
``step`` at 1,024 vehicles: the step's wall time minus the simulator step's own time inside
the same calls (the compiled kernel). Warm-up steps (compilation) are not timed.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import quadsim.gym  # noqa: F401


def _env(n: int, action: str):
    env = gym.make_vec("quadsim/Hover-v0", num_envs=n, vectorization_mode="vector_entry_point", action=action,
                       max_steps=10_000, max_distance=1e9)
    env.reset(seed=0)
    return env


def bench(n: int, action: str, steps: int) -> dict:
    env = _env(n, action)
    A = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(5):
        env.step(A)
    sim = env.unwrapped.core.sim
    inner = sim.advance
    spent = [0.0]

    def timed():  # the simulator's step (the compiled physics kernel and its argument passing)
        t = time.perf_counter()
        inner()
        spent[0] += time.perf_counter() - t

    sim.advance = timed
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(A)
    wall = (time.perf_counter() - t0) / steps
    kernel = spent[0] / steps
    return {"n": n, "action": action, "env_steps_s": n / wall, "physics_steps_s": n * sim.n_sub / wall,
            "step_ms": wall * 1e3, "kernel_ms": kernel * 1e3, "overhead_us": (wall - kernel) * 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 1024, 16384])
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args()
    print(f"cores: {os.cpu_count()}, numba threads: {__import__('numba').get_num_threads()}")
    print(f"{'vehicles':>9} {'action':>12} {'env-steps/s':>12} {'physics/s':>12} {'step ms':>9} {'kernel ms':>10}"
          f" {'overhead us':>12}")
    for action in ("rotor_speed", "ctbr"):
        for n in args.sizes:
            r = bench(n, action, args.steps if n <= 1024 else max(10, args.steps // 10))
            print(f"{r['n']:>9} {r['action']:>12} {r['env_steps_s']:>12.4g} {r['physics_steps_s']:>12.4g}"
                  f" {r['step_ms']:>9.3f} {r['kernel_ms']:>10.3f} {r['overhead_us']:>12.1f}")


if __name__ == "__main__":
    main()
