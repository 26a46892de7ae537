"""The coordinator's decision for one tick, as pure computation (no transport).

proposals -> stand-ins for the missing -> FSM mode -> (S2) reformation or cohesion re-ranking
(``agents.tricod.reform``), twin-world projection of the ranked probabilities, and the LQR for the
followers directly behind a mate that keep their lane (when the check of S1 commands finds it
safe), or (S1) the LQR accelerations, checked by the same shield (a joint LQR command
the twin world does not find safe for every CAV is replaced, for this tick, by the projection
of the stand-in proposals) -> joint command.  The shield's ``BRAKE`` goes
out as a ``brake`` command.  The in-process
runner and the coordinator process call the same ``Decider.decide``, which is what makes
a lockstep distributed run reproduce the in-process run exactly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from agents.interface import Scene
from agents.lqr import LQRConfig
from agents.tricod.reform import cohere_probs, rejoin_probs
from world.actions import (
    ACCELERATE,
    CRUISE,
    CRUISE_PROBS,
    DECELERATE,
    CavCommand,
    commands_for,
)
from agents.tricod.projection import (
    joint_is_safe,
    lane_changes,
    prepare_priority,
    project_exhaustive,
    project_priority,
)
from world.shield import ShieldConfig
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_CAV

PROJECTIONS = ("identity", "priority", "exhaustive")
KEEP_LANE = (ACCELERATE, DECELERATE, CRUISE)
LQR_RANGE = LQRConfig().sense_range  # [m] the agents' LQR sees its predecessor this far
STAND_IN_PROBS = CRUISE_PROBS  # a missing proposal: the conservative one


@dataclass
class AgentProposal:
    kind: str = "probs"  # probs | accel
    probs: tuple = STAND_IN_PROBS
    accel: float = 0.0

    @classmethod
    def of(cls, p) -> "AgentProposal":
        """From an agent's proposal (a ``Proposal`` message or ``AgentLogic.propose``'s return)."""
        return cls(p.kind, tuple(p.probs) if p.kind == "probs" else (), p.accel)


@dataclass
class Decision:
    commands: list[CavCommand]
    mode: str = "S2"
    replaced: list[dict] = field(default_factory=list)
    stand_ins: list[int] = field(default_factory=list)
    events: list[tuple[str, int, dict]] = field(default_factory=list)  # (type, cav, detail)
    trajectories: np.ndarray | None = None
    traj_rows: np.ndarray | None = None
    decision_ms: float = 0.0


class Decider:
    def __init__(self, n_cavs: int, projection: str = "priority", horizon: int = 15, *, shield: ShieldConfig,
                 seed: int = 0, fsm=None, record_trajectories: bool = False, user=None):
        """``user``: a user's projection (``agents.plugins.GuardedProjection``), run in place of the built-in one
        (``projection`` is then its name): its joint actions are judged by the shield, counted, never changed."""
        if projection not in PROJECTIONS and user is None:
            raise ValueError(f"unknown projection {projection!r}; choose one of {PROJECTIONS}")
        self.user = user
        self.n, self.projection, self.horizon, self.shield = n_cavs, projection, horizon, shield
        self.seed = seed
        self.fsm = fsm  # agents.tricod.fsm.PlatoonFSM or None (always S2)
        self.record = record_trajectories
        self.now = shield  # the shield at the scene's rate (ShieldConfig.at_rate), set by prepare and decide

    def reset(self, seed: int | None = None) -> None:
        if self.fsm is not None:
            self.fsm.reset()
        if self.user is not None and seed is not None:
            self.user.reset(seed)

    def prepare(self, scene: TwinScene, episode: int | None = None, step: int | None = None) -> None:
        """What ``decide`` computes from the scene (of ``episode``, ``step``) alone, ahead (the choices are the same
        with or without)."""
        self.now = self.shield.at_rate(scene.dt)
        if self.projection == "identity":
            return
        if self.projection == "priority" or self.user is not None:  # (the user's fallback and verdict)
            seed = None if step is None else self._order_seed(episode, step)
            prepare_priority(scene, self.horizon, shield=self.now, seed=seed)
        else:
            scene.prepare(self.horizon)
        if self.fsm is not None and self.now.s1_check_steps != self.horizon:
            scene.prepare(self.now.s1_check_steps)

    def decide(self, scene: TwinScene, proposals: dict[int, AgentProposal], episode: int, step: int) -> Decision:
        t0 = time.perf_counter()
        self.now = self.shield.at_rate(scene.dt)
        stand_ins = [i for i in range(self.n) if i not in proposals]
        props = [proposals.get(i, AgentProposal()) for i in range(self.n)]
        events: list = [("stand_in", i, {}) for i in stand_ins]
        mode = "S2"
        if self.fsm is not None:
            mode, switched = self.fsm.update(scene, step)
            if switched:
                events.append(("mode_switch", -1, {"mode": mode}))
        rows = scene.cav_rows()
        active = (rows >= 0) & (scene["kind"][rows] == KIND_CAV)
        if mode == "S1":
            cmds = [CavCommand("fallback") if i in stand_ins else CavCommand("accel", 4, float(p.accel))
                    for i, p in enumerate(props)]  # no proposal: keep the lane and follow safely
            if self.projection == "identity" or self._s1_safe(scene, cmds, active):
                return Decision(cmds, "S1", [], stand_ins, events, decision_ms=(time.perf_counter() - t0) * 1e3)
            events.append(("s1_vetoed", -1, {}))
            self.fsm.veto()
            events.append(("mode_switch", -1, {"mode": "S2"}))
            props = [AgentProposal() for _ in props]  # this tick: the projection of the stand-ins
        probs = np.array([p.probs if p.kind == "probs" else STAND_IN_PROBS for p in props], dtype=float)
        holds: list[int] = []  # CAVs opening the gap for a member stuck behind an obstacle: not LQR-driven
        if self.fsm is not None and mode == "S2":
            reform = rejoin_probs(scene, self.fsm, holds)
            if reform is not None:
                probs = reform
                events.append(("reform", -1, {"why": self.fsm.last_threat}))
            else:
                probs = cohere_probs(scene, probs, self.fsm)
        traj = rows = None
        replaced = []
        if self.projection == "identity":
            actions = np.argsort(-probs, axis=1, kind="stable")[:, 0]
        elif self.user is not None:
            actions, replaced, traj, rows = self._user(scene, probs, active, episode, step, events)
        elif self.projection == "priority":
            res = project_priority(scene, probs, self.horizon, shield=self.now, record=self.record, active=active,
                                   seed=self._order_seed(episode, step))
            actions, replaced, traj, rows = res.actions, res.replaced, res.trajectories, res.rows
        else:
            res = project_exhaustive(scene, probs, self.horizon, shield=self.now, active=active)
            actions, replaced = res.actions, res.replaced
        rep = [{"cav": r.cav, "old": r.old, "new": r.new, "old_margin": _num(r.old_margin),
                "new_margin": _num(r.new_margin)} for r in replaced]
        events += [("replaced_action", r["cav"], r) for r in rep]
        cmds = commands_for(actions)
        if self.fsm is not None:
            followers = self._follow_mates(scene, cmds, props, stand_ins + holds, active)
            if followers:
                events.append(("lqr_follow", -1, {"cavs": followers}))
        return Decision(cmds, "S2", rep, stand_ins, events, traj, rows, (time.perf_counter() - t0) * 1e3)

    def _user(self, scene: TwinScene, probs: np.ndarray, active: np.ndarray, episode: int, step: int, events: list):
        """The user's projection on a read-only view of the scene; its joint action judged by the shield (counted,
        driven as it is); a failed call: the built-in priority projection for this tick."""
        view = Scene(columns=MappingProxyType({k: _frozen(v) for k, v in scene.arrays.items()}),
                     cav_rows=_frozen(scene.cav_rows()), active=_frozen(active), lanes=scene.n_lanes, dt=scene.dt,
                     speed_limit=scene.speed_limit)
        actions, error = self.user.project(view, probs)
        if actions is None:
            events.append(("projection_error", -1, {"error": error}))
            res = project_priority(scene, probs, self.horizon, shield=self.now, active=active,
                                   seed=self._order_seed(episode, step))
            return res.actions, res.replaced, None, None
        if not joint_is_safe(scene, actions, self.horizon, shield=self.now, active=active):
            self.user.unsafe += 1
            events.append(("projection_unsafe", -1, {"actions": actions.tolist()}))
        return actions, [], None, None

    def _order_seed(self, episode: int, step: int) -> list[int]:
        """The entropy of the projection order's noise (drawn only where it matters: ``priority_order``)."""
        return [self.seed, episode, step]

    def _follow_mates(self, scene: TwinScene, cmds: list[CavCommand], props: list[AgentProposal],
                      exclude: list[int], active: np.ndarray) -> list[int]:
        """In S2, a member directly behind a mate in its lane whose projected action keeps the lane
        follows with its LQR acceleration (formation keeping inside the split platoon), when the check of S1
        commands (``_lqr_safe``) finds it safe and no other CAV less safe; not those in ``exclude`` (stand-ins,
        and members holding a gap open for one stuck behind an obstacle); ``cmds`` is changed in place."""
        cav = scene.cav_rows()
        changing = lane_changes(scene, self.now)
        cand = [i for i, r in enumerate(cav)
                if active[i] and i not in exclude and cmds[i].kind == "meta" and cmds[i].action in KEEP_LANE
                and changing[i] == 0 and scene["lane"][r] == scene["target_lane"][r]
                and _mate_within(scene, r, LQR_RANGE)]  # the mate within the LQR's sensing range
        if not cand:
            return []
        actions = np.array([[c.action for c in cmds]] * 2)  # S2: meta-actions and the shield's BRAKE
        accels = np.full((2, self.n), np.nan)
        for i in cand:
            actions[1, i], accels[1, i] = CRUISE, props[i].accel
        safe = self._lqr_safe(scene, actions, accels)
        if not (safe[1, cand].all() and (safe[1] | ~safe[0])[active].all()):
            return []
        for i in cand:
            cmds[i] = CavCommand("accel", CRUISE, float(props[i].accel))
        return cand

    def _s1_safe(self, scene: TwinScene, cmds: list[CavCommand], active: np.ndarray) -> bool:
        """The joint LQR command keeps every active CAV collision-free and at or above the shield's margin."""
        accels = np.array([[c.accel if c.kind == "accel" else np.nan for c in cmds]])
        actions = np.full((1, self.n), CRUISE, dtype=np.int64)  # target lanes held
        return bool(self._lqr_safe(scene, actions, accels)[0][active].all())

    def _lqr_safe(self, scene: TwinScene, actions: np.ndarray, accels: np.ndarray) -> np.ndarray:
        """(B, N): each CAV at or above the shield's margin over the S1 look-ahead (``s1_check_steps``) and
        collision-free over the projection's horizon under each candidate (actions, fixed accelerations
        where not NaN, held).  The margin after one tick alone leaves the emergency brake for the next, which
        saves a CAV from what is ahead of it, not from a car merging into its side or rear (flow_oscillation
        seeds 77 and 1057: an HDV cutting in behind a member that passes it)."""
        margin, collided, _, _ = scene.predict(actions, self.now.s1_check_steps, shield=self.now, accels=accels)
        ok = ~collided & (margin >= 0.0)
        if self.horizon > self.now.s1_check_steps:
            _, collided, _, _ = scene.predict(actions, self.horizon, shield=self.now, accels=accels)
            ok &= ~collided
        return ok


def _mate_within(scene: TwinScene, row: int, gap: float) -> bool:
    """The nearest entity ahead of ``row`` in its lane is a platoon mate at most ``gap`` away (bumper)."""
    j = scene.ahead_row(row)
    if j < 0 or scene["kind"][j] != KIND_CAV:
        return False
    x, ln = scene["x"], scene["length"]
    return bool(x[j] - x[row] - (ln[j] + ln[row]) / 2 <= gap)


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (what a user's projection gets: it cannot change the scene)."""
    v = a.view()
    v.flags.writeable = False
    return v


def _num(x: float) -> float:
    x = float(x)
    return x if np.isfinite(x) else -1.0
