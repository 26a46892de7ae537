"""A coordinator-side projection: each CAV's most probable action, but no speeding up and no lane change with a
vehicle within 30 m ahead in its lane (agents.interface.Projection).  Unshielded: the bench counts how often the
built-in shield would have disagreed."""

import numpy as np

from agents.interface import ACTIONS, Projection

ACCELERATE, DECELERATE = ACTIONS.index("ACCELERATE"), ACTIONS.index("DECELERATE")
LANE_CHANGES = (ACTIONS.index("LEFT"), ACTIONS.index("RIGHT"))


class Cautious(Projection):
    name = "cautious"

    def project(self, scene, probs):
        c = scene.columns
        out = np.argmax(probs, axis=1)
        for i, row in enumerate(scene.cav_rows):
            if row < 0 or not scene.active[i]:
                continue
            gap = c["x"] - c["x"][row] - c["length"]  # bumper to bumper [m], of everything on the road
            near = (c["lane"] == c["lane"][row]) & (c["x"] > c["x"][row]) & (gap < 30.0)
            if near.any() and (out[i] == ACCELERATE or out[i] in LANE_CHANGES):
                out[i] = DECELERATE
        return out
