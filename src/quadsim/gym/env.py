"""The single-vehicle ``gymnasium.Env`` (``gymnasium.make("quadsim/Hover-v0")`` and the others).

Observation: float32 ``Box`` (docs/gym.md: position error, velocity error, attitude, body rates,
previous action); action: float32 ``Box`` in [-1, 1], meaning chosen by ``action``
(:mod:`quadsim.gym.core`). ``reset(seed=...)`` seeds the episode generator
(``self.np_random``) that draws the start and the domain randomisation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from quadsim.gym.core import TaskCore


def spaces_of(core: TaskCore) -> tuple[spaces.Box, spaces.Box]:
    """(observation space, action space) of one vehicle of ``core``."""
    obs = spaces.Box(-np.inf, np.inf, shape=(core.obs_size,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(core.action_size,), dtype=np.float32)
    return obs, act


def step_info(core: TaskCore, i: int) -> dict[str, Any]:
    """The info of vehicle ``i`` after a step: position error [m], time [s], status code."""
    return {"position_error": float(core.err[i, 0]), "time": float(core.sim.time[i]),
            "status": int(core.sim.status[i])}


class QuadEnv(gym.Env):
    """One vehicle flying a task (:class:`~quadsim.gym.core.TaskConfig` options; ``scenario`` the base)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: Any = None, **options: Any) -> None:
        self.core = TaskCore(1, scenario, parallel=False, **options)
        self.observation_space, self.action_space = spaces_of(self.core)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.core.reset([self.np_random])
        return self.core.obs[0].copy(), step_info(self.core, 0)

    def step(self, action):
        reward, terminated, truncated = self.core.step(np.asarray(action).reshape(1, -1))
        return (self.core.obs[0].copy(), float(reward[0]), bool(terminated[0]), bool(truncated[0]),
                step_info(self.core, 0))
