"""The scene where a late command applies: a state advanced by the commands still in flight (pure: no transport).

In real time under delay a command computed from the state of step ``k`` is executed ``lag`` ticks later.  In
between, the world executes the commands of steps ``k - lag`` .. ``k - 1``, one per tick, each for the first time
(``agents.tricod.execution``).  Deciding on the state as it is would plan from where traffic was, not from where it
will be: the platoon's own in-flight actions would be applied twice (a target speed raised twice) or not at all,
and every margin would be short by ``lag`` ticks of motion.  ``advance`` moves the scene over those ticks with the
twin world's own model: each tick one simulated step of the twin kernel, the CAVs executing that tick's in-flight
command (a meta-action's new targets, the brake, a formation acceleration held over the tick), every other vehicle
its IDM/MOBIL.  Vehicles outside the twin's window move at constant speed.

The projection predicts the platoon exactly (its commands are known) and traffic by the twin's model, which real
drivers need not follow: the world's check on every held tick, with the shield's margin on the true state, is what
carries safety (``agents.tricod.execution``); the coordinator also answers HDVs ``lag`` ticks later than a fresh state
would let it (``response_hdv`` grown by the lag).
"""

from __future__ import annotations

import numpy as np

from agents.tricod.execution import candidates
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_CAV, KIND_HDV
from world.actions import CavCommand
from world.shield import ShieldConfig


def step_scene(scene: TwinScene, commands: list[CavCommand] | None, shield: ShieldConfig) -> TwinScene:
    """``scene`` one tick later, the CAVs executing ``commands`` (see the module's docstring)."""
    actions, accels = candidates(commands, scene.n_cavs)  # a fallback or missing command: held
    _m, _c, traj, rows = scene.predict(actions, 1, record=True, shield=shield, accels=accels)
    tl, tv, _ac = scene.candidate_targets(actions, 1, accels, shield.cav_brake_max)
    a = {k: v.copy() for k, v in scene.arrays.items()}
    dt, x0, y0, v0, h0 = scene.dt, scene["x"], scene["y"], scene["speed"], scene["heading"]
    a["x"] = x0 + v0 * np.cos(h0) * dt  # outside the twin's window: constant speed (standing objects stay)
    a["y"] = y0 + v0 * np.sin(h0) * dt
    x1, y1, v1 = traj[0, 0, :, 0], traj[0, 0, :, 1], traj[0, 0, :, 2]
    dx, dy = x1 - x0[rows], y1 - y0[rows]
    a["heading"][rows] = np.where(np.hypot(dx, dy) > 1e-6, np.arctan2(dy, dx), h0[rows])
    a["accel0"][rows] = (v1 - v0[rows]) / dt
    a["x"][rows], a["y"][rows], a["speed"][rows] = x1, y1, v1
    a["lane"] = np.clip(np.floor(a["y"] / scene.lane_width + 0.5), 0, scene.n_lanes - 1).astype(np.int64)  # nearest
    cav = a["kind"][rows] == KIND_CAV  # the CAVs' targets as their command set them
    a["target_lane"][rows[cav]], a["target_speed"][rows[cav]] = tl[0][cav], tv[0][cav]
    hdv = a["kind"] == KIND_HDV
    a["timer"][hdv] += dt
    return TwinScene(a, n_lanes=scene.n_lanes, lane_width=scene.lane_width, speed_limit=scene.speed_limit, dt=dt)


def in_flight(sent: dict[int, list[CavCommand]], step: int, lag: int) -> list[list[CavCommand] | None]:
    """The commands executed between the state of ``step`` and the tick its command applies, ``lag`` ticks on: those
    sent for the ``lag`` steps before it, oldest first (None: none was sent, the world holds its plan)."""
    return [sent.get(step - lag + j) for j in range(lag)]


def advance(scene: TwinScene, in_flight: list[list[CavCommand] | None], shield: ShieldConfig) -> TwinScene:
    """``scene`` advanced over ``len(in_flight)`` ticks, tick ``t`` executing ``in_flight[t]`` (oldest first)."""
    for commands in in_flight:
        scene = step_scene(scene, commands, shield)
    return scene
