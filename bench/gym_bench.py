"""Env-steps per second of quadsim's vector env (agent 100 Hz over 1 kHz physics, 10 sub-steps).

    PYTHONPATH=src python bench/gym_bench.py [--sizes 1 1024 16384] [--steps 200] [--crazyflow]

Rows: vehicles, action (rotor_speed, ctbr), env-steps/s of ``QuadVectorEnv.step`` (the whole
Gymnasium step: action scaling, the compiled batch step, observations, reward, termination,
autoreset, info), physics vehicle-steps/s, the time of one step, and where it goes: ``physics``
the simulator's compiled step (``BatchSimulator.advance``: kernel and argument passing),
``rest`` everything else (``= step - physics``), split into ``compiled`` (the other two
compiled calls: action scaling, and observation + reward + termination + info) and ``python``
(the Python around them: ``rest - compiled``), and ``python cpu`` the main thread's CPU time
in that Python (``time.thread_time``: what the Python costs, without the waits for a core that
inflate the wall times on a shared machine), which includes the autoresets (``resets/step``:
vehicles whose episode ended, on this task crashes into the ground after a few seconds of the
zero action from a tilted start; ``--calm`` starts every vehicle at rest on the target, so
none ends). Times are the median over 5 batches of timed
steps, ``best/s`` the env-steps/s of the fastest batch (on a machine shared with other work the
median can be several times slower: a parallel step waits for both threads to get a core);
warm-up steps (compilation) are not timed. ``--crazyflow`` adds crazyflow's vector env
on the same task (``quadsim.benchmark.case_gym_crazyflow``, its own process) for the sizes from
1,024 and prints the ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import quadsim.gym  # noqa: F401
import quadsim.gym.core as gym_core


#: ``--calm``: every vehicle starts at rest on the target, so the zero action hovers and no episode ends.
CALM = dict(start_position=0.0, start_velocity=0.0, start_tilt_deg=0.0, start_rate=0.0)


def _env(n: int, action: str, calm: bool = False):
    env = gym.make_vec("quadsim/Hover-v0", num_envs=n, vectorization_mode="vector_entry_point", action=action,
                       max_steps=10_000, max_distance=1e9, **(CALM if calm else {}))
    env.reset(seed=0)
    return env


def _timed(fn, spent: list[float]):
    """``fn`` adding its wall time to ``spent[0]`` and the calling thread's CPU time to ``spent[1]``."""
    def call(*args):
        t, c = time.perf_counter(), time.thread_time()
        out = fn(*args)
        spent[1] += time.thread_time() - c
        spent[0] += time.perf_counter() - t
        return out
    return call


def bench(n: int, action: str, steps: int, batches: int = 5, calm: bool = False) -> dict:
    env = _env(n, action, calm)
    A = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(5):
        env.step(A)
    sim = env.unwrapped.core.sim
    physics, compiled = [0.0, 0.0], [0.0, 0.0]
    sim.advance = _timed(sim.advance, physics)
    originals = {name: getattr(gym_core, name) for name in ("scale_actions", "step_outputs")}
    for name, fn in originals.items():
        setattr(gym_core, name, _timed(fn, compiled))
    walls, phys, comp, cpu = [], [], [], []
    core, resets = env.unwrapped.core, 0
    try:
        for _ in range(batches):
            physics[:] = compiled[:] = [0.0, 0.0]
            t0, c0 = time.perf_counter(), time.thread_time()
            for _ in range(steps):
                env.step(A)
                resets += core.n_done
            cpu.append((time.thread_time() - c0 - physics[1] - compiled[1]) / steps)
            walls.append((time.perf_counter() - t0) / steps)
            phys.append(physics[0] / steps)
            comp.append(compiled[0] / steps)
    finally:
        for name, fn in originals.items():
            setattr(gym_core, name, fn)
    wall, kernel, other = statistics.median(walls), statistics.median(phys), statistics.median(comp)
    return {"n": n, "action": action, "env_steps_s": n / wall, "best_s": n / min(walls),
            "physics_steps_s": n * sim.n_sub / wall,
            "step_ms": wall * 1e3, "physics_ms": kernel * 1e3, "rest_us": (wall - kernel) * 1e6,
            "compiled_us": other * 1e6, "python_us": (wall - kernel - other) * 1e6,
            "python_cpu_us": statistics.median(cpu) * 1e6, "resets": resets / (batches * steps)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 1024, 16384])
    ap.add_argument("--steps", type=int, default=100, help="timed steps per batch (a tenth from 16,384 vehicles)")
    ap.add_argument("--crazyflow", action="store_true", help="also time crazyflow's vector env on the same task")
    ap.add_argument("--calm", action="store_true", help="start every vehicle at rest on the target (no autoresets)")
    args = ap.parse_args()
    print(f"cores: {os.cpu_count()}, numba threads: {__import__('numba').get_num_threads()}, "
          f"load average: {os.getloadavg()[0]:.1f}")
    print(f"{'vehicles':>9} {'action':>12} {'env-steps/s':>12} {'best/s':>10} {'physics/s':>12} {'step ms':>9} {'physics ms':>11}"
          f" {'rest us':>9} {'compiled us':>12} {'python us':>10} {'python cpu us':>14} {'resets/step':>11}")
    ours = {}
    for action in ("rotor_speed", "ctbr"):
        for n in args.sizes:
            r = bench(n, action, args.steps if n < 16384 else max(10, args.steps // 10), calm=args.calm)
            ours[(action, n)] = r["env_steps_s"]
            print(f"{r['n']:>9} {r['action']:>12} {r['env_steps_s']:>12.4g} {r['best_s']:>10.4g} {r['physics_steps_s']:>12.4g}"
                  f" {r['step_ms']:>9.3f} {r['physics_ms']:>11.3f} {r['rest_us']:>9.1f} {r['compiled_us']:>12.1f}"
                  f" {r['python_us']:>10.1f} {r['python_cpu_us']:>14.1f} {r['resets']:>11.2f}", flush=True)
    if args.crazyflow:
        from quadsim.benchmark import GYM_SUB_STEPS, _run_child

        for n in (n for n in args.sizes if n >= 1024):
            row = _run_child("gym_crazyflow", n, GYM_SUB_STEPS * max(10, args.steps // (10 if n >= 16384 else 1)), 3)
            if row.seconds != row.seconds:
                print(f"crazyflow {n}: {row.note}")
                continue
            env_steps = row.vehicle_steps_per_s / GYM_SUB_STEPS
            print(f"{n:>9} {'crazyflow':>12} {env_steps:>12.4g} {'':>10} {row.vehicle_steps_per_s:>12.4g}  quadsim "
                  f"rotor_speed {ours[('rotor_speed', n)] / env_steps:.1f}x, ctbr {ours[('ctbr', n)] / env_steps:.1f}x"
                  f" ({row.note})")


if __name__ == "__main__":
    main()
