"""SUMO's surrogate safety measures that ``world.metrics`` lacks otherwise, with SUMO's names and thresholds."""

from __future__ import annotations

import numpy as np

from world.dimensions import DEFAULT_FREQUENCY
from world.trace import ROLE_CAV, Trace

PET_CAP = 30.0  # [s] an episode without a lane-change encroachment (capped as min_ttc, world.metrics.TTC_CAP)
PET_THRESHOLD = 2.0  # [s] SUMO's device.ssm default threshold for PET (MSDevice_SSM.cpp DEFAULT_THRESHOLD_PET)


def pet_events(trace: Trace, frequency: float = DEFAULT_FREQUENCY) -> list[float]:
    """SUMO's post-encroachment time (PET) of every lane-change encroachment between a member and another vehicle:
    at a step where one of the two enters the other's lane, the time [s] from then until the follower's front
    reaches where the leader's rear was (0 if it is already there: alongside; inf if it never gets there).
    Mates are left out, as in ``min_ttc``: they cooperate."""
    x, lane, half = trace.x, trace.lane, trace.length / 2.0
    others = np.flatnonzero(trace.role != ROLE_CAV)
    out = []
    for c in trace.cav_cols:
        act = trace.active[:, c]
        same = lane[:, others] == lane[:, [c]]
        joined = np.flatnonzero((same[1:] & ~same[:-1]).any(axis=1) & act[1:]) + 1
        for t in joined:
            for j in others[same[t] & ~same[t - 1]]:
                lead, foll = (j, c) if x[t, j] > x[t, c] else (c, j)
                mark = x[t, lead] - half[lead]  # where the leader's rear was
                front = x[t:, foll] + half[foll]
                k = int(np.argmax(front >= mark)) if (front >= mark).any() else -1
                if k < 0:
                    out.append(float("inf"))
                elif k == 0:
                    out.append(0.0)
                else:  # between steps k - 1 and k, linearly
                    frac = (mark - front[k - 1]) / (front[k] - front[k - 1])
                    out.append((k - 1 + frac) / frequency)
    return out
