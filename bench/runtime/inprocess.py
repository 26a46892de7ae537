"""The same decision pipeline in one process (no transport): for training checks and evaluations.

Agents (``AgentLogic``), the coordinator's ``Decider`` and the world are the very objects
the distributed processes run; only the wires are missing.  A lockstep ``bench run``
must reproduce this run exactly (``tests/bench/test_runtime.py::test_episode_recorded_and_equal_to_inprocess``).
"""

from __future__ import annotations

import numpy as np

from agents.checkpoints import resolve_checkpoint
from bench.runtime.agent_node import AgentLogic
from bench.runtime.coordinator_node import make_decider
from agents.tricod.decision import AgentProposal
from world.env import PlatoonEnv
from world.metrics import aggregate
from world.shield import load_shield
from agents.tricod.twin import TwinScene


def decide_tick(env: PlatoonEnv, obs, agents: list[AgentLogic], decider, episode: int, step: int):
    """One tick of the pipeline without the wires: every agent proposes on its local observation, the
    coordinator's ``Decider`` decides on the world's scene.  Returns the ``Decision``."""
    scene = TwinScene.from_env(env)
    props = {v: AgentProposal.of(a.propose(episode, step, np.asarray(obs[v], dtype=np.float32), env.cfg.dt))
             for v, a in enumerate(agents)}
    return decider.decide(scene, props, episode, step)


def run_inprocess(scenario: str, seed: int = 0, episodes: int = 1, policy: str = "rule",
                  projection: str = "priority", fsm: bool = True, horizon: int = 15, variant=None, density=None,
                  n_cavs=None, max_steps=None, checkpoint=None, keep_trace: bool = False, shield=None,
                  overrides: dict | None = None) -> dict:
    env = PlatoonEnv(scenario=scenario, density=density, variant=variant, n_cavs=n_cavs, overrides=overrides)
    n = env.n_cavs
    if policy == "tricod" and checkpoint is None:

        checkpoint = str(resolve_checkpoint(None, scenario))
    agents = [AgentLogic(v, policy, seed, checkpoint) for v in range(n)]
    decider = make_decider(n, projection, horizon, seed, fsm, shield=shield or load_shield())
    eps, traces, counters = [], [], {"replaced": 0, "mode_switches": 0, "s1_steps": 0, "steps": 0}
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        decider.reset(seed=seed + ep)
        step, total, s1_steps = 0, 0.0, 0
        while True:
            d = decide_tick(env, obs, agents, decider, ep, step)
            counters["replaced"] += len(d.replaced)
            counters["mode_switches"] += sum(1 for e in d.events if e[0] == "mode_switch")
            counters["s1_steps"] += d.mode == "S1"
            s1_steps += d.mode == "S1"
            obs, r, term, trunc, info = env.step_commands(d.commands)
            total += r
            step += 1
            counters["steps"] += 1
            if max_steps and step >= max_steps:
                trunc = True
            if term or trunc:
                break
        m = env.episode_metrics()
        m["reward"] = total
        m["seed"] = seed + ep
        m["s1_share"] = s1_steps / max(step, 1)
        eps.append(m)
        if keep_trace:
            traces.append(env.trace())
    out = aggregate(eps)
    out.update(counters)
    out["per_episode"] = eps
    if keep_trace:
        out["traces"] = traces
    return out
