"""Executing the coordinator's verified plans where the commands apply, in real time (pure: no transport).

A command is a plan: computed from the state of step ``step`` and checked by the twin world over its
horizon, up to ``valid_until``.  Each tick the world executes, for every CAV, the step of one plan (joint
plans only: steps of two commands are never mixed across CAVs):

* the plan of the newest state it has (``PlanBook.offer``), not the newest arrival;
* its actions applied once, at the first tick the world has the plan, then held as the twin world held them
  in its prediction (``held``): a meta-action's targets kept (``CRUISE``), the emergency brake kept, and in
  formation mode (S1, LQR accelerations) the formation controller kept running where the command is applied
  (the world's own LQR on the CAV's local observation, re-decided every tick);
* past ``valid_until``, or with no plan, the minimal-risk fallback (keep the lane, IDM following).

Every tick that is not fresh (held, or on the fallback) is checked on the true state with the shield's margin
over one tick (``unsafe``: the twin kernel's lead, rear and lane-change margins and contact): a CAV whose
margin fails brakes at the shield's assumed CAV braking (``cav_brake_max``) within that tick, and the plan
ends, for every CAV (the state contradicts it).  That check, not the plan's age, is what carries safety: the
plan was verified against the twin's IDM/MOBIL prediction, which the true traffic need not follow; at or above
the margin after the tick, the emergency brake is still available at the next (the shield's S1 rule).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_CAV
from world.actions import BRAKE, CRUISE, FALLBACK_COMMAND, CavCommand
from world.shield import ShieldConfig

FRESH, HELD, FALLBACK = "fresh", "held", "fallback"


@dataclass
class Plan:
    """One joint command as a plan: from the state of ``step``, checked up to ``valid_until``."""

    step: int
    valid_until: int
    mode: str
    commands: tuple[CavCommand, ...]
    first_applied: int = -1  # the step at which the world first executed it (-1: not yet)


class PlanBook:
    """The plan a world executes: the one computed from the newest state (``offer``)."""

    def __init__(self):
        self.plan: Plan | None = None

    def reset(self) -> None:
        self.plan = None

    def offer(self, plan: Plan) -> bool:
        """Take ``plan`` if it was computed from a newer state than the current one's."""
        if self.plan is None or plan.step > self.plan.step:
            self.plan = plan
            return True
        return False

    def end(self) -> None:
        self.plan = None

    def at(self, step: int) -> tuple[str, Plan | None]:
        """How step ``step`` is executed: ``fresh`` (the plan of this very state), ``held`` (a plan of an earlier
        state whose horizon covers ``step``) or ``fallback``; and the plan."""
        p = self.plan
        if p is None or not p.step <= step <= p.valid_until:
            return FALLBACK, None
        return (FRESH if step == p.step else HELD), p


def held(plan: Plan, step: int, formation_accels) -> list[CavCommand]:
    """What each CAV executes at ``step`` under ``plan``: its actions where the world executes the plan for the
    first time (marked), else held; ``formation_accels[i]``: CAV i's formation controller's acceleration now."""
    first = plan.first_applied < 0
    if first:
        plan.first_applied = step
    out = []
    for i, c in enumerate(plan.commands):
        if c.kind == "accel":  # formation keeping: the plan's own acceleration once, then the controller
            out.append(c if first and step == plan.step else CavCommand("accel", CRUISE, float(formation_accels[i])))
        elif c.kind == "meta":
            out.append(c if first else CavCommand("meta", CRUISE))  # targets kept
        else:  # brake, fallback: kept
            out.append(c)
    return out


def candidates(commands: list[CavCommand] | None, n: int, fallback_accels=None) -> tuple[np.ndarray, np.ndarray]:
    """One tick's joint command as twin candidates (1, n): meta-actions, the brake, accelerations (NaN: none); a
    fallback command accelerates at ``fallback_accels[i]`` where given; a missing command or CAV is held
    (``CRUISE``: targets kept)."""
    actions = np.full((1, n), CRUISE, dtype=np.int64)
    accels = np.full((1, n), np.nan)
    for i, c in enumerate((commands or [])[:n]):
        if c.kind == "meta":
            actions[0, i] = c.action
        elif c.kind == "brake":
            actions[0, i] = BRAKE
        elif c.kind == "accel":
            accels[0, i] = c.accel
        elif fallback_accels is not None:
            accels[0, i] = fallback_accels[i]
    return actions, accels


def unsafe(scene: TwinScene, commands: list[CavCommand], fallback_accels, shield: ShieldConfig) -> list[int]:
    """The active CAVs whose margin (or contact) fails within one tick if every CAV executes ``commands`` from the
    true ``scene``; ``fallback_accels[i]``: CAV i's fallback acceleration now (its IDM following)."""
    n = len(commands)
    actions, accels = candidates(commands, n, fallback_accels)
    margin, collided, _, _ = scene.predict(actions, 1, shield=shield, accels=accels)
    rows = scene.cav_rows()
    return [i for i in range(n) if rows[i] >= 0 and scene["kind"][rows[i]] == KIND_CAV
            and commands[i].kind != "brake" and (collided[0, i] or margin[0, i] < 0.0)]


def execute(book: PlanBook, step: int, scene: TwinScene, shield: ShieldConfig, formation_accels,
            fallback_accels) -> tuple[list[CavCommand], str, list[int], Plan | None]:
    """The joint command the world executes at ``step`` (real time): (commands, how: fresh | held | fallback, the
    CAVs braked by the check, the plan executed or None).  A failed check ends the plan."""
    how, plan = book.at(step)
    n = len(formation_accels)
    if plan is None:
        cmds = [FALLBACK_COMMAND] * n
    else:
        cmds = held(plan, step, formation_accels)
    if how == FRESH:
        return cmds, how, [], plan
    braked = unsafe(scene, cmds, fallback_accels, shield)
    if braked:
        cmds = [CavCommand("brake", BRAKE) if i in braked else c for i, c in enumerate(cmds)]
        book.end()
    return cmds, how, braked, plan
