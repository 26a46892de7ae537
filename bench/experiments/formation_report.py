"""``bench formation``: dissolution and reformation in the paper's two hardware-in-the-loop cases, and
routine headway.

* Leader breakdown (``hil_leader_breakdown``): the step the leader breaks down, the step every
  follower has repositioned (clear of the broken leader's lane or past it) and the step the
  platoon has reformed.
* Static obstruction (``hil_static_obstruction``): the step the leader starts its lane change,
  the step every member is past the obstruction, and the step the platoon has reformed.
* Reformed: all active members in one lane, not changing lanes, each within
  ``world.metrics.FORMATION_GAP`` of its platoon predecessor, and the FSM in S1 (LQR).
* Routine traffic: average headway with the FSM (LQR in S1) against DRL alone, same seeds.

The paper (HIL figures): breakdown: all vehicles repositioned by step ~70, reformed by ~455;
obstruction: the lead vehicle moves at step 30, the obstruction is cleared by step 220.
"""

from __future__ import annotations

from bench.runtime.agent_node import AgentLogic
from bench.runtime.coordinator_node import make_decider
from bench.runtime.inprocess import decide_tick, run_inprocess
from world.env import PlatoonEnv
from world.metrics import FORMATION_GAP
from world.shield import DEFAULT_SHIELD

PAPER = {"hil_leader_breakdown": {"repositioned_step": 70, "reformed_step": 455},
         "hil_static_obstruction": {"leader_moves_step": 30, "cleared_step": 220}}


def _formed(env: PlatoonEnv) -> bool:
    members = sorted((c for c in env.cavs if c.active), key=lambda c: -c.position[0])
    if not members or len({c.lane_index[2] for c in members}) != 1:
        return False
    if any(c.lane_index != c.target_lane_index for c in members):
        return False
    return all(a.position[0] - b.position[0] - (a.LENGTH + b.LENGTH) / 2 <= FORMATION_GAP
               for a, b in zip(members, members[1:]))


def reformation_case(scenario: str, variant: str, policy: str = "tricod", seed: int = 0,
                     steps: int = 600, checkpoint: str | None = None) -> dict:
    """Steps of one HIL case's events (None: did not happen within ``steps``)."""
    env = PlatoonEnv(scenario=scenario, variant=variant)
    obs, _ = env.reset(seed=seed)
    n = env.n_cavs
    agents = [AgentLogic(v, policy, seed, checkpoint) for v in range(n)]
    decider = make_decider(n, "priority", 15, seed, True, shield=DEFAULT_SHIELD)
    ev = {"breakdown_step": None, "repositioned_step": None, "leader_moves_step": None, "cleared_step": None,
          "reformed_step": None}
    collision, s1 = False, 0
    end = env.scene.hazard_end_x
    for step in range(steps):
        d = decide_tick(env, obs, agents, decider, 0, step)
        s1 += d.mode == "S1"
        obs, _, term, trunc, _ = env.step_commands(d.commands)
        leader = env.cavs[0]
        followers = [c for c in env.cavs if c.active]
        if leader.broken and ev["breakdown_step"] is None:
            ev["breakdown_step"] = step
        if ev["breakdown_step"] is not None and ev["repositioned_step"] is None and followers and all(
                c.lane_index[2] != leader.lane_index[2] or c.position[0] > leader.position[0] for c in followers):
            ev["repositioned_step"] = step
        if ev["leader_moves_step"] is None and leader.target_lane_index != leader.lane_index:
            ev["leader_moves_step"] = step
        if end is not None and ev["cleared_step"] is None and all(c.position[0] > end for c in followers):
            ev["cleared_step"] = step
        started = ev["repositioned_step"] if scenario == "hil_leader_breakdown" else ev["cleared_step"]
        if started is not None and ev["reformed_step"] is None and d.mode == "S1" and _formed(env):
            ev["reformed_step"] = step
        if term:
            collision = True
            break
        if trunc:
            break
    return {"scenario": scenario, "variant": variant, "policy": policy, "seed": seed, **ev,
            "collision": collision, "s1_share": s1 / (step + 1), "steps": step + 1}


def breakdown_case(policy: str = "tricod", seed: int = 0, variant: str = "breakdown_early",
                   steps: int = 600) -> dict:
    return reformation_case("hil_leader_breakdown", variant, policy, seed, steps)


def routine_headway(policy: str = "tricod", seeds=range(5), steps: int = 300, checkpoint: str | None = None) -> dict:
    out = {}
    for fsm in (True, False):
        r = run_inprocess("human_interference", seed=0, episodes=len(list(seeds)), policy=policy, fsm=fsm,
                          variant="aggressive_crowd", density=3.0, max_steps=steps, checkpoint=checkpoint)
        out["fsm" if fsm else "drl_only"] = {"avg_headway": r["avg_headway"], "avg_speed": r["avg_speed"],
                                             "collision_rate": r["collision_rate"], "s1_share": r["s1_steps"] / r["steps"]}
    return out


CASES = (("hil_leader_breakdown", "breakdown_early"), ("hil_static_obstruction", "block_center_and_left"),
         ("hil_static_obstruction", "block_center_and_right"))


def main(args) -> int:
    import json

    cases = [reformation_case(sc, var, args.policy, s, checkpoint=args.checkpoint) for sc, var in CASES
             for s in range(args.seeds)]
    routine = routine_headway(args.policy, range(args.seeds), checkpoint=args.checkpoint)
    if args.json:
        print(json.dumps({"cases": cases, "routine": routine, "paper": PAPER}))
        return 0
    for sc, var in CASES:
        paper = ", ".join(f"{k.replace('_step', '')} {v}" for k, v in PAPER[sc].items())
        print(f"{sc}/{var} (FSM on, priority projection; the paper: {paper})")
        for c in (c for c in cases if (c["scenario"], c["variant"]) == (sc, var)):
            keys = (("breakdown_step", "repositioned_step") if sc == "hil_leader_breakdown"
                    else ("leader_moves_step", "cleared_step")) + ("reformed_step",)
            print(f"  seed {c['seed']}: " + ", ".join(f"{k.replace('_step', '')} at {c[k]}" for k in keys)
                  + f", S1 share {c['s1_share']:.2f}, collision {c['collision']}")
    print("routine traffic (human_interference/aggressive_crowd, 3 veh/km/lane, 300 steps)")
    for k, v in routine.items():
        print(f"  {k:>8}: avg headway {v['avg_headway']:.2f} m, avg speed {v['avg_speed']:.2f} m/s, "
              f"collision rate {v['collision_rate']:.2f}, S1 share {v['s1_share']:.2f}")
    return 0
