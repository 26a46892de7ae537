"""The metrics' input: per-step arrays of every entity of an episode, from a run or a recording."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROLE_HDV, ROLE_CAV, ROLE_STALLED = 0, 1, 2
ROLE_NAMES = {ROLE_HDV: "an HDV", ROLE_CAV: "a platoon mate", ROLE_STALLED: "a stalled vehicle"}  # as a partner


@dataclass
class Trace:
    """Per-step arrays of every entity (vehicles, then stalled objects), shape (T, M)."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray  # longitudinal speed [m/s]
    lane: np.ndarray  # int lane ids
    crashed: np.ndarray  # bool
    active: np.ndarray  # bool: member of the platoon and not broken down
    role: np.ndarray  # (M,) ROLE_*
    length: np.ndarray  # (M,) [m]
    cav_cols: np.ndarray  # (N,) column of each CAV

    @property
    def steps(self) -> int:
        return self.x.shape[0]
