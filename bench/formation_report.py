"""``bench formation``: dissolution and reformation in the leader-breakdown case, and routine headway.

* Leader breakdown (in-process, FSM on): the step at which every follower has repositioned
  (all active members clear of the broken leader's lane or past it) and the step at which
  the formation is restored (all active members in one lane and the FSM back in S1).
* Routine traffic: average headway with the FSM (LQR in S1) against DRL alone, same seeds.
"""

from __future__ import annotations

import numpy as np

from bench.agent_node import AgentLogic
from bench.coordinator_node import make_decider
from bench.decision import AgentProposal
from bench.inprocess import run_inprocess
from world.env import PlatoonEnv
from world.twin import TwinScene


def breakdown_case(policy: str = "tricod", seed: int = 0, variant: str = "breakdown_early",
                   steps: int = 600) -> dict:
    env = PlatoonEnv(scenario="hil_leader_breakdown", variant=variant)
    obs, _ = env.reset(seed=seed)
    n = env.n_cavs
    agents = [AgentLogic(v, policy, seed) for v in range(n)]
    decider = make_decider(n, "priority", 15, seed, True)
    repositioned = restored = broken_at = None
    collision = False
    for step in range(steps):
        scene = TwinScene.from_env(env)
        props = {v: agents[v].propose(0, step, np.asarray(obs[v], np.float32)) for v in range(n)}
        d = decider.decide(scene, {v: AgentProposal(p.kind, tuple(p.probs), p.accel) for v, p in props.items()},
                           0, step)
        obs, _, term, trunc, _ = env.step_commands(d.commands)
        leader = env.cavs[0]
        if leader.broken and broken_at is None:
            broken_at = step
        if broken_at is not None:
            followers = [c for c in env.cavs if c.active]
            clear = all(c.lane_index[2] != leader.lane_index[2] or c.position[0] > leader.position[0]
                        for c in followers)
            if repositioned is None and clear and followers:
                repositioned = step
            same_lane = len({c.lane_index[2] for c in followers}) == 1 and all(
                c.lane_index == c.target_lane_index for c in followers)
            if repositioned is not None and restored is None and same_lane and decider.fsm.mode == "S1":
                restored = step
        if term:
            collision = True
            break
        if trunc:
            break
    return {"policy": policy, "seed": seed, "breakdown_step": broken_at, "repositioned_step": repositioned,
            "restored_step": restored, "collision": collision, "steps": step + 1}


def routine_headway(policy: str = "tricod", seeds=range(5), steps: int = 300) -> dict:
    out = {}
    for fsm in (True, False):
        r = run_inprocess("human_interference", seed=0, episodes=len(list(seeds)), policy=policy, fsm=fsm,
                          variant="aggressive_crowd", density=3.0, max_steps=steps)
        out["fsm" if fsm else "drl_only"] = {"avg_headway": r["avg_headway"], "avg_speed": r["avg_speed"],
                                             "collision_rate": r["collision_rate"], "s1_share": r["s1_steps"] / r["steps"]}
    return out


def main(args) -> int:
    import json

    cases = [breakdown_case(args.policy, s) for s in range(args.seeds)]
    routine = routine_headway(args.policy, range(args.seeds))
    if args.json:
        print(json.dumps({"breakdown": cases, "routine": routine}))
        return 0
    print("leader breakdown (hil_leader_breakdown/breakdown_early, FSM on, priority projection)")
    for c in cases:
        print(f"  seed {c['seed']}: breakdown at step {c['breakdown_step']}, all repositioned at step "
              f"{c['repositioned_step']}, formation restored at step {c['restored_step']}, collision {c['collision']}")
    print("routine traffic (human_interference/aggressive_crowd, 3 veh/km/lane, 300 steps)")
    for k, v in routine.items():
        print(f"  {k:>8}: avg headway {v['avg_headway']:.2f} m, avg speed {v['avg_speed']:.2f} m/s, "
              f"collision rate {v['collision_rate']:.2f}, S1 share {v['s1_share']:.2f}")
    return 0
