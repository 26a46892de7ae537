"""The controller interface: what a policy implements, and what of the project a plug-in needs to import.

This module is the stable one: a plug-in imports ``Policy`` and the constants from here, never from elsewhere.

A **policy** is what an agent process runs for its CAV, every tick (``agents.policies`` has the built-ins, on this
same interface).  Name yours on the command line as ``PKG.MODULE:NAME`` (``bench run --policy mymod:MyPolicy``,
``bench agent``, ``bench eval``; the module on ``PYTHONPATH``), or install a package that registers it in the
``tricod_bench.policies`` entry-point group (``[project.entry-points."tricod_bench.policies"] mine =
"mymod:MyPolicy"``; then ``--policy mine``; a name of a built-in is refused).  ``NAME`` is a class (built with no
arguments, once per agent process) or a function of no arguments that returns the policy.

Every tick it receives the CAV's local observation ``obs``: a float32 array (K, 6).  Row 0 is the CAV itself, then
up to K - 1 vehicles and objects within the scenario's ``d_vision`` (ahead and behind), nearest first; padding rows
have ``presence`` 0.  Columns ``FEATURES``: presence, x, y, vx, vy, platoon (1 for a platoon member), normalised as
highway-env's ``KinematicObservation``: row 0 absolute, the others relative to it; x by ``X_RANGE`` [m], y by
``Y_RANGE`` [m], vx and vy by ``V_RANGE`` [m/s]: value / range, clipped to [-1, 1] (``denormalise`` undoes
it; row 0's absolute x is clipped, its lane y is not).

It returns

* ``probs(obs)``: five probabilities of the meta-actions in ``ACTIONS`` order (LEFT, RIGHT, ACCELERATE,
  DECELERATE, CRUISE), the upper layer.  They need not sum to 1 (they are normalised); they must be finite and
  not negative.  The coordinator's projection keeps, CAV by CAV, the most probable action that the twin world
  finds safe over the horizon (else the emergency brake).
* ``accel(obs)`` (optional): an acceleration [m/s^2] within [-``BRAKE_MAX``, ``ACC_MAX``] for formation mode, the
  lower layer; ``None`` (the default) keeps the built-in LQR.

``reset(seed)`` is called at the start of every episode with a seed for the policy's own randomness.

**When your controller is in the loop.**  The coordinator's state machine (``agents.tricod.fsm``) is in S1
(formation keeping) while the scene is routine: every CAV then drives its ``accel`` (yours, or the LQR's), each
checked by the shield for one tick; a veto sends the tick to S2.  Otherwise (S2: a hazard, a cut-in, a split
platoon) your ``probs`` go through the projection.  ``bench run --no-fsm``: always S2, so ``probs`` always decide.

**Contained.**  A policy that raises, returns the wrong shape, NaN or a negative probability gets the stand-in
for that tick (``CRUISE_PROBS``; the LQR for a bad ``accel``), the error is printed once with the policy's name,
counted (``policy_errors`` in the run's summary) and recorded (``agent/<vid>/policy_error``); the platoon goes
on.  A call's time is the tick's budget: in real time a proposal later than the tick's deadline is stood in for;
in lockstep calls over one tick are counted (``policy_over_budget``), never cut.  A call that has not returned
after ``--plugin-timeout`` seconds (30) is a hang: its agent ends with an error naming the policy, and so does
the run.

A **projection** is what the coordinator runs on the tick's probabilities in place of the built-in twin-world
projection: ``bench run --projection PKG.MODULE:NAME`` (or a name registered under ``tricod_bench.projections``).
``project(scene, probs)`` gets a ``Scene`` (the tick's entities, read only) and the (N, 5) probabilities, and
returns N actions: an index of ``ACTIONS``, or ``BRAKE`` (the emergency brake).  Nothing checks them before they
are driven: a run with one is labelled "user projection (unshielded)", and the built-in shield's verdict on each
of its joint actions is counted beside it (``projection_unsafe``).  A call that raises or returns a bad answer
gets the built-in priority projection for that tick (``projection_errors``).  In S1 (formation keeping) the
accelerations decide, as above, and no projection runs.

A policy of a few lines::

    from agents.interface import ACTIONS, Policy, denormalise

    class KeepRight(Policy):
        name = "keep-right"

        def probs(self, obs):
            me = denormalise(obs[0])
            p = [0.05] * len(ACTIONS)
            p[ACTIONS.index("RIGHT" if me["y"] < 7.0 else "CRUISE")] = 0.8
            return p
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from agents.tricod.scene_columns import FIELDS_B, FIELDS_F, FIELDS_I, KINDS
from world.actions import ACTION_NAMES, BRAKE, CRUISE_PROBS, N_ACTIONS
from world.dimensions import CAV_ACC_MAX, CAV_BRAKE_MAX
from world.observation import FEATURES, V_RANGE, X_RANGE, Y_RANGE_DEFAULT

ACTIONS: tuple[str, ...] = ACTION_NAMES  # the order of ``probs``
Y_RANGE = Y_RANGE_DEFAULT  # [m] the normalisation of y (every shipped road: 3 lanes of 4 m)
ACC_MAX, BRAKE_MAX = CAV_ACC_MAX, CAV_BRAKE_MAX  # [m/s^2] the range of ``accel``

__all__ = ["ACTIONS", "ACC_MAX", "BRAKE", "BRAKE_MAX", "COLUMNS", "CRUISE_PROBS", "FEATURES", "KINDS", "N_ACTIONS",
           "Policy", "Projection", "Scene", "V_RANGE", "X_RANGE", "Y_RANGE", "denormalise"]
COLUMNS = FIELDS_F + FIELDS_I + FIELDS_B  # a Scene's columns


class Policy:
    """A per-CAV controller (the module docstring).  Subclass it, or give any object a ``probs`` method."""

    name = "policy"

    def reset(self, seed: int) -> None:
        """A new episode begins; ``seed`` for the policy's own randomness."""

    def probs(self, obs: np.ndarray) -> Sequence[float]:
        """(K, 6) float32 local observation -> five action probabilities (``ACTIONS`` order)."""
        raise NotImplementedError

    def accel(self, obs: np.ndarray) -> float | None:
        """An acceleration [m/s^2] for formation mode, or None: the built-in LQR."""
        return None

    probs_rows = None  # a built-in's fast path: ``probs`` of the observation as rows of Python floats


def denormalise(row: np.ndarray) -> dict[str, float]:
    """One observation row in metres and metres per second (row 0 absolute, the others relative to it)."""
    x, y, vx, vy = (float(v) for v in row[1:5])
    return {"presence": float(row[0]), "x": x * X_RANGE, "y": y * Y_RANGE, "vx": vx * V_RANGE, "vy": vy * V_RANGE,
            "platoon": float(row[5])}


@dataclass(frozen=True)
class Scene:
    """What a projection sees of the tick: every entity of the twin world's scene, one entry per entity in each
    column (``COLUMNS``; read-only arrays).  The ones a projection needs most: ``x``, ``y`` [m], ``speed`` [m/s],
    ``heading`` [rad], ``length``, ``width`` [m], ``lane``, ``target_lane``, ``kind`` (an index of ``KINDS``),
    ``cav_index`` (the CAV's number, -1 for the others), ``crashed``; the rest are the drivers' IDM/MOBIL
    parameters (``agents.tricod.twin``)."""

    columns: Mapping[str, np.ndarray]
    cav_rows: np.ndarray  # (N,) the row of CAV i in the columns (-1: it has left the road)
    active: np.ndarray  # (N,) bool: CAV i is driving (not crashed, not gone)
    lanes: int
    dt: float  # [s] the tick
    speed_limit: float  # [m/s]


class Projection:
    """The coordinator's projection (the module docstring): probabilities in, the tick's joint action out."""

    name = "projection"

    def reset(self, seed: int) -> None:
        """A new episode begins."""

    def project(self, scene: Scene, probs: np.ndarray) -> Sequence[int]:
        """(N, 5) probabilities -> N actions (an index of ``ACTIONS``, or ``BRAKE``)."""
        raise NotImplementedError
