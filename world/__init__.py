"""The TriCoD platoon world: scenarios, observation, actions, reward, metrics, twin world.

Importing ``world`` registers the gymnasium environment ``tricod/Platoon-v0``;
``world.parallel_env(**kwargs)`` builds the PettingZoo ``ParallelEnv`` (``world.parallel``).
``world`` imports nothing else of this project.
"""

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium as _gym  # noqa: E402

import world.provenance  # noqa: E402,F401 - under bench report: a command's inputs recorded

ENV_ID = "tricod/Platoon-v0"

if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="world.env:PlatoonEnv")


def parallel_env(**kwargs):
    """The platoon world as a PettingZoo ``ParallelEnv`` (``world.parallel.PlatoonParallelEnv``); keyword
    arguments as ``world.env.PlatoonEnv``'s."""
    from world.parallel import (  # lazy: pettingzoo: only for the ParallelEnv
        PlatoonParallelEnv,  # pettingzoo and the simulator only when asked for
    )

    return PlatoonParallelEnv(**kwargs)
