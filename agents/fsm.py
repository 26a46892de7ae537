"""The adaptive switching mechanism (the paper's Algorithm 2) as a two-state machine.

S1 (LQR formation keeping) when the scene is routine: every active CAV is in the same
lane and not changing lanes, and no other traffic participant is in that lane within
``l_safe`` ahead of the leader or behind the tail, nor changing lanes into it there.
S2 (safety-enhanced DRL) otherwise.

Against chattering: S2 -> S1 only after the routine condition has held for
``enter_dwell`` consecutive steps; S1 -> S2 after it has failed for ``exit_dwell`` steps
(default 1: leaving the routine state is never delayed, for safety).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from world.twin import TwinScene
from world.twin_kernel import KIND_CAV


@dataclass
class PlatoonFSM:
    l_safe: float = 50.0  # [m]
    enter_dwell: int = 30  # [steps] 2 s at 15 Hz
    exit_dwell: int = 1  # [steps]

    def __post_init__(self):
        self.reset()

    def reset(self) -> None:
        self.mode = "S2"
        self._count = 0

    def routine(self, scene: TwinScene) -> bool:
        kind, lane, tlane, x = scene["kind"], scene["lane"], scene["target_lane"], scene["x"]
        rows = [r for r in scene.cav_rows() if r >= 0 and kind[r] == KIND_CAV]
        if not rows:
            return False
        lanes = {int(lane[r]) for r in rows} | {int(tlane[r]) for r in rows}
        if len(lanes) != 1:
            return False
        pl = lanes.pop()
        lo = min(x[r] for r in rows) - self.l_safe
        hi = max(x[r] for r in rows) + self.l_safe
        others = np.ones(scene.size, bool)
        others[rows] = False
        near = others & (x >= lo) & (x <= hi) & ((lane == pl) | (tlane == pl))
        return not near.any()

    def update(self, scene: TwinScene, step: int = 0) -> tuple[str, bool]:
        """Advance one step; returns (mode, switched)."""
        ok = self.routine(scene)
        want = "S1" if ok else "S2"
        if want == self.mode:
            self._count = 0
            return self.mode, False
        self._count += 1
        need = self.enter_dwell if want == "S1" else self.exit_dwell
        if self._count >= need:
            self.mode, self._count = want, 0
            return self.mode, True
        return self.mode, False
