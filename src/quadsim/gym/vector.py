"""The native ``gymnasium.vector.VectorEnv`` on the batch stepper (``gymnasium.make_vec(...)``).

All vehicles advance in one compiled call per step (:mod:`quadsim.sim.step_kernels`: blocks of
vehicles in parallel); every ``step`` returns new arrays (observation, reward, flags, info), so
none needs copying. Autoreset mode **same step** (``metadata["autoreset_mode"]``): a vehicle
whose episode ends is reset inside that ``step``; the returned observation is the new episode's
first, the last one is in ``infos["final_obs"]`` (rows where ``infos["_final_obs"]``), its info
in ``infos["final_info"]``.
``reset(seed=s)`` seeds vehicle i's episode generator with ``s + i`` (a list seeds each), the
generator a single :class:`~quadsim.gym.env.QuadEnv` reset with that seed gets, so vehicle i
flies the episodes of that single env to the bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quadsim.gym.core import TaskCore
from quadsim.gym.env import spaces_of


class QuadVectorEnv(VectorEnv):
    """``num_envs`` vehicles flying a task (options as :class:`~quadsim.gym.env.QuadEnv`)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, scenario: Any = None, **options: Any) -> None:
        self.num_envs = int(num_envs)
        self.core = TaskCore(self.num_envs, scenario, parallel=True, **options)
        self.single_observation_space, self.single_action_space = spaces_of(self.core)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for {self.num_envs} environments")
            self.rngs = [seeding.np_random(s)[0] for s in seeds]
        self.core.reset(self.rngs)
        return self.core.obs, dict(self.core.info)

    def step(self, actions):
        """One step of every vehicle (module docstring); the returned arrays are new at every step."""
        c = self.core
        reward, terminated, truncated = c.step(actions)
        infos = dict(c.info)
        if c.n_done:
            done = terminated | truncated
            infos["final_obs"] = c.obs.copy()
            infos["_final_obs"] = done
            infos["final_info"] = {k: v.copy() for k, v in c.info.items()}
            infos["_final_info"] = done
            c.reset(self.rngs, mask=done)
        return c.obs, reward, terminated, truncated, infos
