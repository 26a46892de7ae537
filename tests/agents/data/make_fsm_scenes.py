"""Regenerate ``fsm_scenes.npz``: twin-world scenes recorded from TriCoD episodes (in-process
pipeline, shipped policy) around the FSM's transitions in ordinary traffic.

    .venv/bin/python tests/agents/data/make_fsm_scenes.py SCENARIO SEED

Stores the scenes of the first 100 steps of one episode (arrays per field, ragged over steps).
"""

import sys
from pathlib import Path

import numpy as np

from bench.runtime.agent_node import AgentLogic
from bench.runtime.coordinator_node import make_decider
from agents.tricod.decision import AgentProposal
from world.env import PlatoonEnv
from agents.tricod.twin import FIELDS_B, FIELDS_F, FIELDS_I, TwinScene
from world.shield import DEFAULT_SHIELD


def record(scenario: str, seed: int, max_steps: int) -> dict:
    from agents.checkpoints import resolve_checkpoint

    env = PlatoonEnv(scenario=scenario)
    n = env.n_cavs
    ck = str(resolve_checkpoint(None, scenario))
    agents = [AgentLogic(v, "tricod", 0, ck) for v in range(n)]
    dec = make_decider(n, "priority", 15, 0, True, shield=DEFAULT_SHIELD)
    obs, _ = env.reset(seed=seed)
    dec.reset()
    out, sizes = {k: [] for k in FIELDS_F + FIELDS_I + FIELDS_B}, []
    for step in range(max_steps):
        scene = TwinScene.from_env(env)
        for k in out:
            out[k].append(scene[k])
        sizes.append(scene.size)
        props = {v: agents[v].propose(0, step, np.asarray(obs[v], dtype=np.float32)) for v in range(n)}
        pr = {v: AgentProposal(p.kind, tuple(p.probs) if p.kind == "probs" else (), p.accel) for v, p in props.items()}
        obs, _, term, trunc, _ = env.step_commands(dec.decide(scene, pr, 0, step).commands)
        if term or trunc:
            break
    arrays = {k: np.concatenate(v) for k, v in out.items()}
    arrays["sizes"] = np.array(sizes)
    arrays["n_cavs"] = np.array(n)
    arrays["lanes"] = np.array(env.cfg.lanes)
    return arrays


if __name__ == "__main__":
    sc, seed = sys.argv[1], int(sys.argv[2])
    np.savez_compressed(Path(__file__).parent / "fsm_scenes.npz", scenario=sc, seed=seed, **record(sc, seed, 100))
