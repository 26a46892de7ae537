"""The falsification property and its robustness (``bench falsify``): always, for every platoon member, no contact
and a time to collision of at least ``TTC_MIN`` with the vehicles ahead and behind in its lane.

Robustness of a step: the worst member's ``min(gap / GAP_SCALE, (TTC - TTC_MIN) / TTC_SCALE)``, -1 where a member
has crashed; of the episode: the minimum over its steps.  Each term is normalised (10 m of gap weigh as 5 s of TTC)
and is negative exactly when its part of the property fails (a bumper gap below 0 is contact), so the robustness
is negative exactly when the property fails.  Pure computation on a ``world.metrics.Trace``.
"""

from __future__ import annotations

import numpy as np

from world.metrics import ROLE_CAV, Trace, _pair, neighbours

TTC_MIN = 1.0  # [s]
GAP_SCALE = 10.0  # [m]
TTC_SCALE = 5.0  # [s] (a TTC beyond TTC_MIN + TTC_SCALE counts as much as GAP_SCALE of gap)


def robustness_series(trace: Trace) -> np.ndarray:
    """(T,) robustness of each step (+inf where no member has anything near in its lane)."""
    fa, fb = neighbours(trace)
    cav = np.broadcast_to(trace.cav_cols, fa.shape)
    act = trace.active[:, trace.cav_cols]
    out = np.full(fa.shape, np.inf)
    for follower, leader, other in ((cav, fa, fa), (fb, cav, fb)):
        gap, closing, valid = _pair(trace, follower, leader)
        ok = valid & act & (trace.role[np.where(other >= 0, other, 0)] != ROLE_CAV)  # mates cooperate
        ttc = np.where(ok & (closing > 0), np.maximum(gap, 0.0) / np.where(closing > 0, closing, 1.0), np.inf)
        term = np.minimum(gap / GAP_SCALE, (np.minimum(ttc, 1e9) - TTC_MIN) / TTC_SCALE)
        out = np.minimum(out, np.where(ok, term, np.inf))
    crashed = trace.crashed[:, trace.cav_cols].any(axis=1)  # a member's contact, with anything
    series = out.min(axis=1)
    return np.where(crashed, np.minimum(series, -1.0), series)


def robustness(trace: Trace) -> float:
    """The episode's robustness: negative exactly when the property fails at some step."""
    s = robustness_series(trace)
    return float(s.min()) if s.size else float("inf")
