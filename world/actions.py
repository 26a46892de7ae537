"""The paper's five meta-actions per CAV and the quinary joint action space.

Paper order (used everywhere in this project, on the wire and in policies)::

    0 LEFT   1 RIGHT   2 ACCELERATE   3 DECELERATE   4 CRUISE

highway-env's ``DiscreteMetaAction`` uses another order
(``{0: LANE_LEFT, 1: IDLE, 2: LANE_RIGHT, 3: FASTER, 4: SLOWER}``); the maps below
translate.  A joint action of N CAVs is encoded in base 5 with the first CAV as the
most significant digit: ``a = sum_i a_i * 5**(N-1-i)`` (125 joint actions for N = 3,
``25 i + 5 j + k``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

N_ACTIONS = 5
LEFT, RIGHT, ACCELERATE, DECELERATE, CRUISE = range(N_ACTIONS)
ACTION_NAMES: tuple[str, ...] = ("LEFT", "RIGHT", "ACCELERATE", "DECELERATE", "CRUISE")

# paper index -> highway-env meta-action name
HIGHWAY_ACTION: tuple[str, ...] = ("LANE_LEFT", "LANE_RIGHT", "FASTER", "SLOWER", "IDLE")
# paper index -> highway-env DiscreteMetaAction index
TO_HIGHWAY_INDEX: tuple[int, ...] = (0, 2, 3, 4, 1)
FROM_HIGHWAY_INDEX: tuple[int, ...] = tuple(TO_HIGHWAY_INDEX.index(i) for i in range(N_ACTIONS))


# The conservative proposal (paper order): cruise, else decelerate; a lane change last.  The cruise
# policy proposes it, and the coordinator stands it in for a CAV whose proposal did not come.
CRUISE_PROBS: tuple[float, ...] = (0.02, 0.02, 0.03, 0.13, 0.80)

# The shield's own sixth action (never a policy output): the minimal-risk emergency brake,
# braking at the CAV's maximum deceleration to standstill in the lane it is committed to.
BRAKE = N_ACTIONS
SHIELD_ACTIONS = N_ACTIONS + 1
SHIELD_ACTION_NAMES: tuple[str, ...] = ACTION_NAMES + ("BRAKE",)

# What the world executes per CAV and step (``world.env.CavCommand.kind``); the index is the code
# on the wire and in recordings: append only.
COMMAND_KINDS: tuple[str, ...] = ("meta", "accel", "fallback", "brake")


def joint_size(n_cavs: int) -> int:
    return N_ACTIONS**n_cavs


def encode_joint(actions: Sequence[int]) -> int:
    """Per-CAV actions -> joint index (first CAV most significant)."""
    code = 0
    for a in actions:
        a = int(a)
        if not 0 <= a < N_ACTIONS:
            raise ValueError(f"action {a} not in [0, {N_ACTIONS - 1}]")
        code = code * N_ACTIONS + a
    return code


def decode_joint(code: int, n_cavs: int) -> tuple[int, ...]:
    """Joint index -> per-CAV actions."""
    code = int(code)
    if not 0 <= code < joint_size(n_cavs):
        raise ValueError(f"joint action {code} not in [0, {joint_size(n_cavs) - 1}] for {n_cavs} CAVs")
    out = []
    for _ in range(n_cavs):
        out.append(code % N_ACTIONS)
        code //= N_ACTIONS
    return tuple(reversed(out))


def all_joint_actions(n_cavs: int, n_actions: int = N_ACTIONS) -> np.ndarray:
    """Every joint action as rows of per-CAV actions, in joint-index order: (n_actions**N, N)
    (``SHIELD_ACTIONS`` for the shield's table, BRAKE included)."""
    idx = np.arange(n_actions**n_cavs)
    digits = [(idx // n_actions ** (n_cavs - 1 - i)) % n_actions for i in range(n_cavs)]
    return np.stack(digits, axis=1).astype(np.int64)


@dataclass(frozen=True)
class CavCommand:
    """What one CAV is told to do for one decision step."""

    kind: str = "meta"  # one of COMMAND_KINDS; brake = the shield's emergency brake
    action: int = 4  # paper meta-action (kind == meta)
    accel: float = 0.0  # [m/s^2] (kind == accel)


def commands_for(actions) -> list[CavCommand]:
    """The commands that execute a shield's joint action (meta-actions; ``BRAKE`` as a ``brake`` command)."""
    return [CavCommand("brake", BRAKE) if int(a) == BRAKE else CavCommand("meta", int(a)) for a in actions]


FALLBACK_COMMAND = CavCommand("fallback")
