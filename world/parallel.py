"""The platoon world as a PettingZoo ``ParallelEnv``: one agent per CAV, ``cav_0`` ... ``cav_{N-1}``.

* observation: the agent's local observation, ``Box(-1, 1, (K, 6), float32)`` (``world.observation``);
  ``state()`` is the centralized critic's global observation (``state_space``);
* action: ``Discrete(5)``, the paper's meta-actions (``world.actions``);
* reward: the agent's own reward as the paper defines it, r_ind + r_sys of that CAV
  (``PlatoonEnv``'s ``info["agents_rewards"]``; 0 for a broken-down CAV);
* termination: the world ends the episode for every agent when a platoon member crashes
  (``terminations`` all True, the crashed one flagged in its ``infos[agent]["crashed"]``);
  truncation for all at the scenario's duration.  Agents then leave ``agents``.

``world.parallel_env(scenario=..., ...)`` builds one; its keyword arguments are
``PlatoonEnv``'s.  RLlib (``ParallelPettingZooEnv``) and torchrl take it as it is.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from world.actions import N_ACTIONS
from world.env import PlatoonEnv


class PlatoonParallelEnv(ParallelEnv):
    metadata = {"name": "tricod_platoon_v0", "render_modes": ["rgb_array"], "render_fps": 15,
                "is_parallelizable": True}

    def __init__(self, **kwargs):
        self.world = PlatoonEnv(**kwargs)
        self.render_mode = self.world.render_mode
        n = self.world.n_cavs
        self.possible_agents = [f"cav_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        box = self.world.observation_space
        self._obs_space = {a: spaces.Box(-1.0, 1.0, shape=box.shape[1:], dtype=np.float32) for a in self.possible_agents}
        self._act_space = {a: spaces.Discrete(N_ACTIONS) for a in self.possible_agents}
        self.state_space = spaces.Box(-1.0, 1.0, shape=(int(np.prod(box.shape)),), dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_space[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents: {self.possible_agents}")
        return agent

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, info = self.world.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        infos = {a: {"variant": info["variant"], "density": info["density"]} for a in self.agents}
        return {a: obs[i] for a, i in self._index.items()}, infos

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("the episode is over: call reset() before step()")
        unknown = sorted(set(actions) - set(self.agents))
        missing = [a for a in self.agents if a not in actions]
        if unknown or missing:
            raise ValueError(f"actions: unknown or finished agents {unknown}, missing agents {missing}; "
                             f"expected one meta-action per agent of {self.agents}")
        joint = np.empty(len(self.possible_agents), dtype=np.int64)
        for a, i in self._index.items():
            act = actions[a]
            if np.ndim(act) != 0 or not float(act).is_integer() or not 0 <= int(act) < N_ACTIONS:
                raise ValueError(f"actions[{a!r}]: {act!r} is not a meta-action in [0, {N_ACTIONS - 1}]")
            joint[i] = int(act)
        obs, _, terminated, truncated, info = self.world.step(joint)
        out = {a: obs[i] for a, i in self._index.items()}
        rewards = {a: float(info["agents_rewards"][i]) for a, i in self._index.items()}
        terms = dict.fromkeys(self.agents, bool(terminated))
        truncs = dict.fromkeys(self.agents, bool(truncated and not terminated))
        infos = {a: {"crashed": info["agents_crashed"][i], "step": info["step"], "time": info["time"]}
                 for a, i in self._index.items()}
        if terminated or truncated:
            for a in infos:
                infos[a]["episode_metrics"] = info["episode_metrics"]
            self.agents = []
        return out, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        return self.world.global_observation()

    def render(self):
        return self.world.render()

    def close(self) -> None:
        self.world.close()
