"""``tricod/Platoon-v0``: the TriCoD platoon world as a gymnasium environment.

* observation: (N, K, 6) float32 local observations, one per CAV (``world.observation``);
  ``global_observation()`` gives the centralized critic's input;
* action: ``MultiDiscrete([5] * N)``, the paper's meta-actions per CAV (``world.actions``);
  ``step_commands`` also takes direct accelerations (LQR) and the minimal-risk fallback;
* reward: the paper's R_global; per-CAV rewards, crashes and terminations in ``info``;
* termination when a platoon member crashes, truncation at the scenario's duration.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv

from world.actions import FALLBACK_COMMAND, N_ACTIONS, CavCommand, commands_for  # noqa: F401 - re-exported
from world.metrics import ROLE_CAV, ROLE_STALLED, Trace, episode_metrics, ttc_ahead
from world.observation import FEATURES, Snapshot, global_observation, local_observations
from world.rss import violation_share as rss_violation_share
from world.reward import platoon_reward
from world.scenario_config import ScenarioConfig, ScenarioFile, load_scenario_file
from world.scenarios import LANE_WIDTH, Scene, build_scene, realized_density
from world.shield import DEFAULT_SHIELD
from world.typed_config import ConfigError


class PlatoonEnv(AbstractEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}

    def __init__(self, scenario: str = "human_interference", density: float | str | None = None,
                 variant: str | None = None, n_cavs: int | None = None, overrides: dict | None = None,
                 config: ScenarioConfig | None = None, render_mode: str | None = None):
        gym.Env.__init__(self)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} not in {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.viewer = None
        self._record_video_wrapper = None
        self.enable_auto_render = False
        ov = dict(overrides or {})
        if density is not None:
            ov["density"] = density
        if n_cavs is not None:
            ov["n_cavs"] = n_cavs
        if config is not None:
            self.scenario_file = ScenarioFile(name=config.name, description="", path=Path(config.name),
                                              variants={config.variant: config})
        else:
            self.scenario_file = load_scenario_file(scenario, ov)
        if variant is not None:
            self.scenario_file.variant(variant)  # raises naming the variants
        self.fixed_variant = variant
        first = self.scenario_file.variants[variant or sorted(self.scenario_file.variants)[0]]
        for c in self.scenario_file.variants.values():
            if (c.n_cavs, c.obs_vehicles, c.lanes) != (first.n_cavs, first.obs_vehicles, first.lanes):
                raise ConfigError(f"{self.scenario_file.path}: variants differ in n_cavs/obs_vehicles/lanes")
        self.cfg: ScenarioConfig = first
        self.n_cavs = first.n_cavs
        self.config = AbstractEnv.default_config()
        self.config.update({"simulation_frequency": first.frequency, "policy_frequency": first.frequency,
                            "screen_width": 900, "screen_height": 180, "scaling": 4.0,
                            "centering_position": [0.35, 0.5], "offscreen_rendering": True})
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(self.n_cavs, first.obs_vehicles, len(FEATURES)),
                                            dtype=np.float32)
        self.action_space = spaces.MultiDiscrete([N_ACTIONS] * self.n_cavs)
        self.observation_type = None
        self.action_type = None
        self.road = None
        self.controlled_vehicles = []
        self.scene: Scene | None = None
        self.time = 0.0
        self.steps = 0
        self.done = False
        self._obs = None

    # ----------------------------------------------------------------- scene
    def define_spaces(self) -> None:  # spaces are fixed at construction
        pass

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        gym.Env.reset(self, seed=seed)
        options = options or {}
        name = options.get("variant", self.fixed_variant)
        if name is None:
            names = sorted(self.scenario_file.variants)
            name = names[int(self.np_random.integers(len(names)))]
        self.cfg = self.scenario_file.variant(name)
        self.scene = build_scene(self.cfg, self.np_random)
        self.road = self.scene.road
        self.controlled_vehicles = list(self.scene.cavs)
        self.cavs = self.scene.cavs
        self.time = 0.0
        self.steps = 0
        self.done = False
        self.hdv_only_crashes = 0
        self.density = realized_density(self.road, self.scene.segment, self.cfg.lanes)
        ents = self.road.vehicles + self.road.objects
        self._role = np.array([getattr(e, "role", ROLE_STALLED) for e in ents], dtype=int)
        self._length = np.array([e.LENGTH for e in ents], dtype=float)
        self._cav_cols = np.arange(self.n_cavs)
        self._trace: dict[str, list] = {k: [] for k in ("x", "y", "vx", "lane", "crashed", "active")}
        self._accel = np.zeros(self.n_cavs)
        snap = self._observe_state()
        self._obs = local_observations(snap, self.cfg.lanes, self.cfg.d_vision, self.cfg.obs_vehicles, LANE_WIDTH)
        info = {"variant": self.cfg.variant, "density": self.density, "time": 0.0, "step": 0}
        return self._obs, info

    def _observe_state(self) -> Snapshot:
        ents = self.road.vehicles + self.road.objects
        m = len(ents)
        pos = np.empty((m, 2))
        vel = np.empty((m, 2))
        lane = np.empty(m, dtype=int)
        crashed = np.empty(m, dtype=bool)
        for k, e in enumerate(ents):
            pos[k] = e.position
            vel[k] = e.velocity
            lane[k] = e.lane_index[2]
            crashed[k] = e.crashed
        is_vehicle = np.zeros(m, dtype=bool)
        is_vehicle[: len(self.road.vehicles)] = True
        active = np.zeros(m, dtype=bool)
        for c in self.cavs:
            active[c.cav_index] = not c.broken
        self._trace["x"].append(pos[:, 0].copy())
        self._trace["y"].append(pos[:, 1].copy())
        self._trace["vx"].append(vel[:, 0].copy())
        self._trace["lane"].append(lane)
        self._trace["crashed"].append(crashed)
        self._trace["active"].append(active)
        self._last = (pos, vel, lane, crashed, active)
        return Snapshot(pos=pos, vel=vel, is_vehicle=is_vehicle, is_cav=active, cav_rows=self._cav_cols)

    # ------------------------------------------------------------------ step
    def step(self, action):
        a = np.asarray(action, dtype=np.int64).reshape(-1)
        if a.shape != (self.n_cavs,) or (a < 0).any() or (a >= N_ACTIONS).any():
            raise ValueError(f"action {action!r}: expected {self.n_cavs} meta-actions in [0, {N_ACTIONS - 1}]")
        return self.step_commands([CavCommand("meta", int(x)) for x in a])

    def step_commands(self, commands):
        if self.scene is None:
            raise RuntimeError("call reset() before step()")
        if len(commands) != self.n_cavs:
            raise ValueError(f"expected {self.n_cavs} commands, got {len(commands)}")
        for cav in self.cavs:
            cav.check_breakdown(self.time)
        for cav, cmd in zip(self.cavs, commands):
            if cmd.kind == "meta":
                cav.command_meta(cmd.action)
            elif cmd.kind == "accel":
                cav.command_accel(cmd.accel)
            elif cmd.kind == "fallback":
                cav.command_fallback()
            elif cmd.kind == "brake":
                cav.command_brake()
            else:
                raise ValueError(f"unknown command kind {cmd.kind!r}")
        self.road.act()
        self._accel = np.array([c.action["acceleration"] for c in self.cavs], dtype=float)
        self.road.step(1.0 / self.cfg.frequency)
        self.time = self.road.time
        self.steps += 1
        for a, b in self.road.collision_pairs:
            if getattr(a, "role", None) != ROLE_CAV and getattr(b, "role", None) != ROLE_CAV:
                self.hdv_only_crashes += 1
        snap = self._observe_state()
        self._obs = local_observations(snap, self.cfg.lanes, self.cfg.d_vision, self.cfg.obs_vehicles, LANE_WIDTH)
        reward, info = self._reward_info()
        terminated = bool(any(c.crashed for c in self.cavs))
        truncated = self.steps >= self.cfg.max_steps
        self.done = terminated or truncated
        info["agents_terminated"] = tuple([terminated] * self.n_cavs)
        if self.done:
            info["episode_metrics"] = self.episode_metrics()
        return self._obs, reward, terminated, truncated, info

    def _reward_info(self):
        pos, vel, lane, crashed, active = self._last
        members = [c for c in self.cavs if not c.broken]
        idx = np.array([c.cav_index for c in members], dtype=int)
        if len(idx) == 0:
            idx = np.arange(self.n_cavs)
        w = self.cfg.reward
        ttc = ttc_ahead(self.trace(last=True))[0, idx] if w.ttc else None
        terms = platoon_reward(
            crashed=crashed[idx], y=pos[idx, 1], lane_center_y=lane[idx] * LANE_WIDTH, speed=vel[idx, 0],
            accel=self._accel[idx], x=pos[idx, 0], lane=lane[idx], length=self._length[idx],
            n_lanes=self.cfg.lanes, w=w, ttc=ttc)
        agents = np.zeros(self.n_cavs)
        agents[idx] = terms.r_ind + terms.r_sys
        info = {
            "time": self.time,
            "step": self.steps,
            "variant": self.cfg.variant,
            "crashed": bool(crashed[: self.n_cavs].any()),
            "agents_crashed": tuple(bool(c.crashed) for c in self.cavs),
            "agents_rewards": tuple(float(r) for r in agents),
            "reward_terms": terms.as_dict(),
            "hdv_only_crashes": self.hdv_only_crashes,
        }
        return terms.r_global, info

    # --------------------------------------------------------------- queries
    def observation(self) -> np.ndarray:
        return self._obs

    def global_observation(self) -> np.ndarray:
        return global_observation(self._obs)

    def trace(self, last: bool = False) -> Trace:
        """The episode so far, one row per step (``last``: only the last step, one row)."""
        t = {k: np.array(v[-1:] if last else v) for k, v in self._trace.items()}
        return Trace(x=t["x"], y=t["y"], vx=t["vx"], lane=t["lane"], crashed=t["crashed"], active=t["active"],
                     role=self._role, length=self._length, cav_cols=self._cav_cols)

    def episode_metrics(self) -> dict:
        broken = [c.cav_index for c in self.cavs if c.broken]
        trace = self.trace()
        m = episode_metrics(trace, self.scene.hazard_x, self.scene.hazard_end_x, broken[0] if broken else None,
                            self.cfg.frequency)
        m["rss_violation_share"] = rss_violation_share(trace, DEFAULT_SHIELD, self.cfg.dt)  # the shield's contract
        m["hdv_only_crashes"] = self.hdv_only_crashes
        m["density"] = self.density
        m["variant"] = self.cfg.variant
        return m

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return AbstractEnv.render(self)
