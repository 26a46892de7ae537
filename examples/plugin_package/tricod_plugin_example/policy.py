"""A per-CAV policy: keep to the right lane, slow down behind a close vehicle (agents.interface.Policy)."""

from agents.interface import ACTIONS, Policy, denormalise


class KeepRight(Policy):
    name = "keep-right"

    def probs(self, obs):
        me = denormalise(obs[0])
        ahead = [denormalise(r) for r in obs[1:] if r[0] > 0]
        close = any(0 < o["x"] < 25.0 and abs(o["y"]) < 2.0 for o in ahead)
        p = [0.05] * len(ACTIONS)
        want = "DECELERATE" if close else ("RIGHT" if me["y"] < 7.0 else "CRUISE")
        p[ACTIONS.index(want)] = 0.8
        return p
