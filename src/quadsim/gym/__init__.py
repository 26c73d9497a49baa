"""Gymnasium environments on quadsim's compiled plant (optional extra ``gym``: ``pip install quadsim[gym]``).

Importing this package registers, when Gymnasium is installed:

* ``quadsim/Hover-v0``, ``quadsim/Track-v0``, ``quadsim/Recover-v0``: the tasks of
  :mod:`quadsim.gym.core`, single vehicle (:class:`~quadsim.gym.env.QuadEnv`, ``gymnasium.make``)
  and native vector (:class:`~quadsim.gym.vector.QuadVectorEnv`, ``gymnasium.make_vec``);
* the steppable simulators with scenario constructors: :mod:`quadsim.gym.simulators`
  (work without Gymnasium).

docs/gym.md documents observations, actions, rewards and termination.
"""

from __future__ import annotations

from quadsim.gym.simulators import BatchSimulator, Simulator

TASK_IDS = {"hover": "quadsim/Hover-v0", "track": "quadsim/Track-v0", "recover": "quadsim/Recover-v0"}


def register_envs() -> bool:
    """Register the environments with Gymnasium (idempotent); False if Gymnasium is missing."""
    try:
        import gymnasium
    except ImportError:
        return False
    for task, env_id in TASK_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="quadsim.gym.env:QuadEnv",
                               vector_entry_point="quadsim.gym.vector:QuadVectorEnv", kwargs={"task": task},
                               max_episode_steps=None, disable_env_checker=False)
    return True


register_envs()

__all__ = ["BatchSimulator", "Simulator", "TASK_IDS", "register_envs"]
