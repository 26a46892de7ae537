"""The twin world: a copy of the current scene as arrays, simulated ahead for candidate actions.

``TwinScene.from_env(env)`` copies the in-process world; ``TwinScene.from_arrays(d)``
rebuilds it from a world-state message (``to_arrays``).  ``TwinScene.predict`` runs the
numba kernel of ``agents.tricod.twin_kernel`` for a batch of candidate meta-actions of the CAVs:
the candidate is applied at the first step and its targets held afterwards (what a
meta-action does in highway-env).  Only entities near the platoon are simulated (the
window of ``window``): nothing farther can reach it within the horizon.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.tricod import scene_kernel
from world.dimensions import DEFAULT_FREQUENCY, HDV_ACC_MAX, IDM_DEFAULTS, LANE_WIDTH, VEHICLE_LENGTH, VEHICLE_WIDTH
from world.actions import BRAKE, SHIELD_ACTIONS
from agents.tricod.scene_columns import FIELDS_B, FIELDS_F, FIELDS_I  # noqa: F401 - re-exported: the scene's columns
from world.shield import ShieldConfig
from agents.tricod.twin_kernel import (
    FREE,
    KIND_BROKEN,
    KIND_CAV,
    KIND_GHOST,
    KIND_HDV,
    KIND_STATIC,
    priority_search,
    simulate,
)

WINDOW_BEHIND = 25.0  # [m] simulated beyond the platoon's tail ...
WINDOW_AHEAD = 35.0  # [m] ... and ahead of its leader,
WINDOW_SPEED = 20.0  # [m/s] plus this relative speed times the horizon
CAV_SPEEDS = np.linspace(0.0, 30.0, 7)  # PlatoonVehicle.DEFAULT_TARGET_SPEEDS [m/s]


@dataclass
class TwinScene:
    """Per-entity arrays (see FIELDS_*); ``cav_index`` is -1 for non-CAV rows."""

    arrays: dict[str, np.ndarray]
    n_lanes: int
    lane_width: float = LANE_WIDTH
    speed_limit: float = 33.3
    dt: float = 1.0 / DEFAULT_FREQUENCY
    n_cavs: int = field(default=0)

    def __post_init__(self):
        ci = self.arrays["cav_index"]
        self.n_cavs = int(ci.max()) + 1 if (ci >= 0).any() else 0

    def __getitem__(self, k: str) -> np.ndarray:
        return self.arrays[k]

    @property
    def size(self) -> int:
        return len(self.arrays["x"])

    def cav_rows(self) -> np.ndarray:
        """Row of each CAV (-1 where it is gone); computed once per scene (a scene is a snapshot)."""
        rows = self.__dict__.get("_cav_rows")
        if rows is None:
            rows = np.full(self.n_cavs, -1, dtype=np.int64)
            ci = self.arrays["cav_index"]
            at = np.flatnonzero(ci >= 0)
            rows[ci[at]] = at
            self.__dict__["_cav_rows"] = rows
        return rows.copy()

    # ------------------------------------------------------------- building
    @classmethod
    def from_env(cls, env) -> "TwinScene":
        return cls.from_road(env.road, env.cfg.lanes, env.cfg.speed_limit, 1.0 / env.cfg.frequency)

    @classmethod
    def from_road(cls, road, n_lanes: int, speed_limit: float, dt: float) -> "TwinScene":
        ents = road.vehicles + road.objects
        m = len(ents)
        a = {k: np.zeros(m) for k in FIELDS_F}
        a.update({k: np.zeros(m, dtype=np.int64) for k in FIELDS_I})
        a.update({k: np.zeros(m, dtype=bool) for k in FIELDS_B})
        for r, e in enumerate(ents):
            a["vid"][r] = getattr(e, "vid", r)
            a["x"][r], a["y"][r] = e.position
            a["heading"][r] = e.heading
            a["speed"][r] = e.speed
            a["length"][r], a["width"][r] = e.LENGTH, e.WIDTH
            a["crashed"][r] = e.crashed
            act = getattr(e, "action", None)
            a["accel0"][r] = float(act["acceleration"]) if act else 0.0
            a["lane"][r] = e.lane_index[2] if e.lane_index else 0
            a["cav_index"][r] = -1
            mode = getattr(e, "mode", None)
            if mode is not None:  # CAV
                a["kind"][r] = KIND_BROKEN if mode == "broken" else KIND_CAV
                a["cav_index"][r] = e.cav_index
                a["target_lane"][r] = e.target_lane_index[2]
                a["target_speed"][r] = e.target_speed
                a["brake_decel"][r] = e.breakdown[1] if e.breakdown else 0.0
                # IDM parameters a CAV is judged with by others' MOBIL (unused for its own control)
                a["a"][r], a["b"][r], a["t_wanted"][r], a["s0"][r], a["delta"][r] = 3.0, -5.0, 1.5, 10.0, 4.0
            elif hasattr(e, "TIME_WANTED"):  # HDV
                a["kind"][r] = KIND_HDV
                a["target_lane"][r] = e.target_lane_index[2]
                a["target_speed"][r] = e.target_speed
                a["a"][r], a["b"][r] = e.COMFORT_ACC_MAX, e.COMFORT_ACC_MIN
                a["t_wanted"][r], a["s0"][r], a["delta"][r] = e.TIME_WANTED, e.DISTANCE_WANTED, e.DELTA
                a["politeness"][r], a["lc_gain"][r] = e.POLITENESS, e.LANE_CHANGE_MIN_ACC_GAIN
                a["lc_max_brake"][r], a["acc_max"][r] = e.LANE_CHANGE_MAX_BRAKING_IMPOSED, e.ACC_MAX
                a["timer"][r] = e.timer
                a["lc_enabled"][r] = e.enable_lane_change
            else:
                a["kind"][r] = KIND_STATIC
                a["target_lane"][r] = a["lane"][r]
                a["a"][r], a["b"][r], a["t_wanted"][r], a["s0"][r], a["delta"][r] = 3.0, -5.0, 1.5, 10.0, 4.0
        return cls(a, n_lanes=n_lanes, speed_limit=speed_limit, dt=dt)

    def to_arrays(self) -> dict[str, list]:
        return {k: v.tolist() for k, v in self.arrays.items()}

    @classmethod
    def from_arrays(cls, d: dict, n_lanes: int, speed_limit: float, dt: float) -> "TwinScene":
        a = {}
        for k in FIELDS_F:
            a[k] = np.asarray(d[k], dtype=float)
        for k in FIELDS_I:
            a[k] = np.asarray(d[k], dtype=np.int64)
        for k in FIELDS_B:
            a[k] = np.asarray(d[k], dtype=bool)
        return cls(a, n_lanes=n_lanes, speed_limit=speed_limit, dt=dt)

    # ------------------------------------------------------------ quantities
    def ahead_row(self, row: int) -> int:
        """Row of the nearest entity ahead of ``row`` in its lane (-1 if none; of equally near ones the
        first row); all rows' at the first call (a scene is a snapshot)."""
        return int(self.ahead_rows()[row])

    def ahead_rows(self) -> np.ndarray:
        """``ahead_row`` of every row (computed once, ``agents.tricod.scene_kernel``)."""
        ahead = self.__dict__.get("_ahead")
        if ahead is None:
            ahead = self.__dict__["_ahead"] = scene_kernel.ahead_rows(self["x"], self["lane"])
        return ahead

    def headway(self, row: int) -> float:
        """Bumper gap [m] from ``row`` to the nearest entity ahead in its lane (inf if none)."""
        return float(self.headways(np.array([row]))[0])

    def headways(self, rows: np.ndarray) -> np.ndarray:
        """``headway`` of each of ``rows``."""
        j = self.ahead_rows()[rows]
        x, ln = self["x"], self["length"]
        return np.where(j >= 0, x[j] - x[rows] - (ln[j] + ln[rows]) / 2, np.inf)

    def window(self, horizon_s: float) -> np.ndarray:
        """Rows that can interact with the platoon within ``horizon_s`` seconds: from ``WINDOW_BEHIND`` behind its
        tail to ``WINDOW_AHEAD`` ahead of its leader, each plus ``WINDOW_SPEED`` times the horizon."""
        return scene_kernel.window_rows(self["x"], self["cav_index"], WINDOW_BEHIND + WINDOW_SPEED * horizon_s,
                                        WINDOW_AHEAD + WINDOW_SPEED * horizon_s)

    def ghosts(self, rows: np.ndarray) -> np.ndarray:
        """For each lane, the nearest entity ahead of the window: the leaders of its frontmost vehicles.
        They are simulated with their current acceleration held (``KIND_GHOST``)."""
        return scene_kernel.ghost_rows(self["x"], self["lane"], np.asarray(rows, dtype=np.int64), self.n_lanes)

    def _cav_targets(self, rows: np.ndarray):
        """The steerable CAVs within ``rows``: (CAV indices (K,), their columns (K,), target lane and
        target speed per action (K, SHIELD_ACTIONS): LEFT / RIGHT re-target the lane, ACCELERATE /
        DECELERATE the speed, the others keep the current targets)."""
        return scene_kernel.cav_targets(np.asarray(rows, dtype=np.int64), self.cav_rows(), self["kind"],
                                        self["target_lane"], self["target_speed"], self["speed"], self.n_lanes,
                                        CAV_SPEEDS)

    def candidate_targets(self, actions: np.ndarray, steps: int = 15, accels: np.ndarray | None = None,
                          brake: float | None = None):
        """Target lanes, speeds and fixed accelerations (B, M') of the simulated rows when the CAVs take
        ``actions`` (B, N; ``BRAKE`` = -``brake`` [m/s^2] to standstill).  ``accels`` (B, N), where not
        NaN, gives a CAV a commanded acceleration instead (the LQR's) with its target lane held."""
        actions = np.asarray(actions, dtype=np.int64)
        _rows, _args, _cav_rows, (ks, cols, lane_of, speed_of), (lanes, speeds) = self._prepared(steps)
        tl = np.tile(lanes, (actions.shape[0], 1))
        tv = np.tile(speeds, (actions.shape[0], 1))
        ac = np.full(tl.shape, 2 * FREE)
        if len(ks):
            act = actions[:, ks]
            k = np.arange(len(ks))
            tl[:, cols], tv[:, cols] = lane_of[k, act], speed_of[k, act]
            fixed = ac[:, cols]
            fixed[act == BRAKE] = -brake
            if accels is not None:
                given = accels[:, ks]
                fixed = np.where(np.isfinite(given), given, fixed)
            ac[:, cols] = fixed
        return tl, tv, ac

    def memo(self, key, compute):
        """``compute()`` once per scene and ``key``: a scene is a snapshot, and what depends on it alone is computed
        by ``prepare`` (the coordinator's, while the proposals are on their way) or by its first user.  The result
        is shared: its users do not change it."""
        cache = self.__dict__.setdefault("_memo", {})
        if key not in cache:
            cache[key] = compute()
        return cache[key]

    def prepare(self, steps: int) -> None:
        """Compute now what every prediction of ``steps`` steps reuses (the simulated rows, the kernel's
        arguments, each entity's leader): a coordinator does it while the proposals are on their way."""
        self._prepared(steps)
        self.ahead_rows()

    def _prepared(self, steps: int):
        """The simulated rows (window + ghosts) and the kernel's per-entity arguments, once per horizon.
        A scene is a snapshot: its arrays are not changed after the first prediction."""
        cache = self.__dict__.setdefault("_prep", {})
        if steps not in cache:
            core = self.window(steps * self.dt)
            ghost = self.ghosts(core)
            rows = np.concatenate([core, ghost]).astype(np.int64)
            sub = {k: np.ascontiguousarray(v[rows]) for k, v in self.arrays.items()}
            movable = (np.arange(len(rows)) >= len(core)) & (sub["kind"] == KIND_HDV)
            sub["kind"] = np.where(movable, KIND_GHOST, sub["kind"])
            cav_rows = np.full(self.n_cavs, -1, dtype=np.int64)
            at = np.flatnonzero(sub["cav_index"] >= 0)
            cav_rows[sub["cav_index"][at]] = at
            args = tuple(sub[k] for k in ("x", "y", "heading", "speed", "lane", "kind", "crashed",
                                          "length", "width", "a", "b", "t_wanted", "s0", "delta", "politeness",
                                          "lc_gain", "lc_max_brake", "acc_max", "timer",
                                          "lc_enabled", "brake_decel", "accel0"))
            cache[steps] = rows, args, cav_rows, self._cav_targets(rows), (sub["target_lane"], sub["target_speed"])
        return cache[steps]

    def predict(self, actions: np.ndarray, steps: int = 15, record: bool = False, *, shield: ShieldConfig,
                accels: np.ndarray | None = None):
        """Simulate candidates ``actions`` (B, N) for ``steps`` steps (see ``candidate_targets``).

        Returns (margin (B, N) [m]: the shield's margin, min over the steps, -1 after a collision;
        collided (B, N); x/y/speed (B, steps, M', 3) or None; rows (M',)).
        """
        rows, args, cav_rows, _, _ = self._prepared(steps)
        tl, tv, ac = self.candidate_targets(actions, steps, accels, shield.cav_brake_max)
        margin, collided, traj = simulate(*args, tl, tv, ac, cav_rows, shield.kernel_params, self.n_lanes,
                                          self.lane_width, self.speed_limit, self.dt, steps, record)
        return margin, collided, (traj if record else None), rows

    def priority_search(self, opts: np.ndarray, feasible: np.ndarray, changing: np.ndarray, active: np.ndarray,
                        order: list[int], steps: int = 15, *, shield: ShieldConfig):
        """The priority projection's search, compiled (``agents.tricod.twin_kernel.priority_search``; its arguments and
        returns there)."""
        rows, args, cav_rows, (ks, cols, lane_of, speed_of), targets = self._prepared(steps)
        return priority_search(*args, *targets, ks, cols, lane_of,
                               speed_of, cav_rows, shield.kernel_params, self.n_lanes, self.lane_width,
                               self.speed_limit, self.dt, steps, shield.cav_brake_max,
                               np.ascontiguousarray(opts, dtype=np.int64), np.ascontiguousarray(feasible),
                               np.ascontiguousarray(changing, dtype=np.int64), np.ascontiguousarray(active),
                               np.asarray(order, dtype=np.int64), shield.lane_change_discipline,
                               shield.emergency_brake)


def warm_up(shield: ShieldConfig) -> None:
    """Load (or compile) the numba kernels now, not at the first decision: one CAV, one HDV ahead."""
    a = {k: np.zeros(2) for k in FIELDS_F}
    a.update({k: np.zeros(2, dtype=np.int64) for k in FIELDS_I})
    a.update({k: np.zeros(2, dtype=bool) for k in FIELDS_B})
    a["x"][:] = (0.0, 30.0)
    a["speed"][:] = 25.0
    a["target_speed"][:] = 25.0
    a["length"][:], a["width"][:] = VEHICLE_LENGTH, VEHICLE_WIDTH
    idm = IDM_DEFAULTS
    a["a"][:], a["b"][:], a["t_wanted"][:], a["s0"][:], a["delta"][:] = idm["a"], -idm["b"], idm["T"], idm["s0"], \
        idm["delta"]
    a["acc_max"][:] = HDV_ACC_MAX
    a["kind"][:] = (KIND_CAV, KIND_HDV)
    a["cav_index"][:] = (0, -1)
    scene = TwinScene(a, n_lanes=3)
    scene.ahead_rows()
    scene.predict(np.array([[4]]), 2, shield=shield)
    scene.predict(np.array([[4]]), 2, record=True, shield=shield)
    scene.priority_search(np.array([[4, 0, 1, 2, 3, BRAKE]]), np.ones((1, SHIELD_ACTIONS), bool), np.zeros(1),
                          np.ones(1, bool), [0], 2, shield=shield)
