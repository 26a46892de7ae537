"""Vehicles of the platoon world: HDVs (IDM + MOBIL), Level-K HDVs, CAVs and stalled vehicles.

HDVs are highway-env ``IDMVehicle`` s whose IDM/MOBIL parameters are set per instance
from a driver style; a few carry a rule-based script (cut-in, emergency braking,
stop-and-go speed wave).  A ``LevelKHDV`` of level k >= 1 chooses its lane and desired
speed by the Level-K game of ``world.levelk`` instead of MOBIL; it follows by IDM.  CAVs are ``MDPVehicle`` s that take the paper's meta-actions,
a direct acceleration (LQR), or fall back to minimal-risk IDM following; lane keeping
and lane changes stay highway-env's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import MDPVehicle
from highway_env.vehicle.objects import Obstacle

from world.actions import ACCELERATE, DECELERATE, HIGHWAY_ACTION, LEFT, RIGHT
from world.dimensions import CAV_ACC_MAX, CAV_BRAKE_MAX, DEFAULT_FREQUENCY, VEHICLE_LENGTH, VEHICLE_WIDTH
from world.fast_control import FastControlMixin, FastIDMMixin
from world.levelk import Driver, GameParams, Traffic, action_plan, decide
from world.metrics import ROLE_CAV, ROLE_HDV, ROLE_STALLED  # noqa: F401 - defined once, with the metrics
from world.shield import DEFAULT_SHIELD, ShieldConfig, required_gap


@dataclass(frozen=True)
class DriverStyle:
    """Uniform ranges [low, high] of IDM/MOBIL parameters of one driver style."""

    time_wanted: tuple[float, float]  # T [s]
    acc_max: tuple[float, float]  # IDM a (COMFORT_ACC_MAX) [m/s^2]
    acc_min: tuple[float, float]  # IDM -b (COMFORT_ACC_MIN) [m/s^2]
    distance_wanted: tuple[float, float]  # s0 + vehicle length [m]
    politeness: tuple[float, float]  # MOBIL p []
    lane_change_gain: tuple[float, float]  # MOBIL a_th [m/s^2]
    target_speed: tuple[float, float]  # v0 [m/s]
    delta: tuple[float, float] = (3.5, 4.5)  # IDM exponent []


DRIVER_STYLES: dict[str, DriverStyle] = {
    "aggressive": DriverStyle(
        time_wanted=(0.8, 1.1), acc_max=(3.5, 4.5), acc_min=(-6.0, -5.0), distance_wanted=(6.5, 8.0),
        politeness=(0.0, 0.1), lane_change_gain=(0.05, 0.15), target_speed=(28.0, 32.0),
    ),
    "neutral": DriverStyle(
        time_wanted=(1.3, 1.7), acc_max=(2.5, 3.5), acc_min=(-5.0, -4.0), distance_wanted=(9.0, 11.0),
        politeness=(0.2, 0.4), lane_change_gain=(0.15, 0.3), target_speed=(23.0, 28.0),
    ),
    "conservative": DriverStyle(
        time_wanted=(1.8, 2.4), acc_max=(1.5, 2.5), acc_min=(-4.0, -3.0), distance_wanted=(11.0, 14.0),
        politeness=(0.5, 0.8), lane_change_gain=(0.3, 0.5), target_speed=(19.0, 24.0),
    ),
}
STYLE_NAMES = tuple(DRIVER_STYLES)


class HDVMixin:
    """Driver style and rule-based scripts on top of highway-env's ``IDMVehicle``."""

    def __init__(self, road, position, heading=0.0, speed=0.0, target_lane_index=None,
                 target_speed=None, route=None, enable_lane_change=True, timer=None):
        super().__init__(road, position, heading, speed, target_lane_index, target_speed, route,
                         enable_lane_change, timer)
        self.vid = -1
        self.role = ROLE_HDV
        self.style = "neutral"
        # scripts (times in road time [s])
        self.cut_in: tuple[float, int] | None = None  # (time, lane id)
        self.brake: tuple[float, float, float] | None = None  # (t_start, t_end, decel)
        self.speed_wave: tuple[float, float, float, float] | None = None  # (period, low, high, phase)
        self.cut_in_done = False

    def apply_style(self, style: str, rng: np.random.Generator) -> None:
        s = DRIVER_STYLES[style]
        self.style = style
        u = lambda r: float(rng.uniform(r[0], r[1]))  # noqa: E731
        self.TIME_WANTED = u(s.time_wanted)
        self.COMFORT_ACC_MAX = u(s.acc_max)
        self.COMFORT_ACC_MIN = u(s.acc_min)
        self.DISTANCE_WANTED = u(s.distance_wanted)
        self.POLITENESS = u(s.politeness)
        self.LANE_CHANGE_MIN_ACC_GAIN = u(s.lane_change_gain)
        self.DELTA = u(s.delta)
        self.target_speed = u(s.target_speed)

    def act(self, action=None):
        if self.crashed:
            return
        t = getattr(self.road, "time", 0.0)
        if self.speed_wave is not None:
            period, low, high, phase = self.speed_wave
            self.target_speed = low if ((t + phase) % period) < period / 2 else high
        if self.cut_in is not None and not self.cut_in_done and t >= self.cut_in[0]:
            lane = (self.lane_index[0], self.lane_index[1], self.cut_in[1])
            if self.cut_in_gap_ok(lane, DEFAULT_SHIELD):  # the scenarios' contract
                self.target_lane_index = lane
                self.enable_lane_change = False
                self.cut_in_done = True
        super().act()
        if self.brake is not None and self.brake[0] <= t < self.brake[1]:
            self.action["acceleration"] = -self.brake[2]
        # no reversing on a highway: highway-env's IDM lets a car stopped close behind another roll
        # backwards (and MOBIL then turn it into the next lane), an artefact no driver and no shield expects
        freq = getattr(self.road, "frequency", DEFAULT_FREQUENCY)
        self.action["acceleration"] = max(self.action["acceleration"], -max(self.speed, 0.0) * freq)

    def cut_in_gap_ok(self, lane, shield: ShieldConfig) -> bool:
        """A cut-in starts only where it fits the shield's assumptions: the vehicle behind in ``lane`` could
        still stop if this one braked at the most the shield assumes of an HDV, and this one could stop
        behind the vehicle ahead there braking as hard (no cut-in beside or onto a car)."""
        front, rear = self.road.neighbour_vehicles(self, lane)
        b = shield.hdv_brake_max
        for lead, follow, b_f in ((self, rear, shield.cav_brake_max), (front, self, b)):
            if lead is None or follow is None:
                continue
            if getattr(follow, "role", None) != ROLE_CAV:
                b_f = b
            gap = lead.position[0] - follow.position[0] - (lead.LENGTH + follow.LENGTH) / 2
            if gap < required_gap(follow.speed, lead.speed, shield.response_hdv, b_f, b, shield.d_min):
                return False
        return True

    @property
    def scripted(self) -> bool:
        return self.cut_in is not None or self.brake is not None or self.speed_wave is not None


class HDV(HDVMixin, FastIDMMixin, IDMVehicle):
    """A human-driven vehicle: IDM + MOBIL with per-instance parameters and an optional script."""


class LevelKHDV(HDV):
    """An HDV that, at level k >= 1, plays the Level-K game (``world.levelk``) every ``period_steps``
    simulation steps: the chosen meta-action sets its target lane (a lane change only once the last
    one is done) or its desired speed (never above the style's desired speed, ``desired_speed``).
    At level 0 it is a plain IDM/MOBIL ``HDV``.  ``choices`` logs (road time [s], meta-action)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.level = 0
        self.game = GameParams()
        self.period_steps = 8
        self.desired_speed = 0.0
        self.choices: list[tuple[float, int]] = []
        self._countdown = 0

    def set_level(self, level: int, game: GameParams, period_steps: int) -> None:
        if level not in (0, 1, 2):
            raise ValueError(f"level {level!r}: expected 0, 1 or 2")
        self.level, self.game, self.period_steps = int(level), game, max(int(period_steps), 1)
        self.desired_speed = float(self.target_speed)
        if level >= 1:
            self.enable_lane_change = False  # lanes are the game's, not MOBIL's

    def act(self, action=None):
        if self.level >= 1 and not self.crashed:
            if self._countdown <= 0:
                self._decide()
                self._countdown = self.period_steps
            self._countdown -= 1
        super().act()

    def _decide(self) -> None:
        traffic = road_traffic(self.road)
        col = self.road.shared_views["levelk_cols"][id(self)]
        driver = Driver(a=self.COMFORT_ACC_MAX, b=-self.COMFORT_ACC_MIN, s0=self.DISTANCE_WANTED,
                        T=self.TIME_WANTED, delta=self.DELTA, desired_speed=self.desired_speed,
                        target_speed=float(self.target_speed))
        a = decide(traffic, col, self.level, driver, self.game)
        lane = self.target_lane_index[2]
        changing = self.lane_index != self.target_lane_index or abs(self.position[1] - self.lane.start[1]) > 0.5
        if a in (LEFT, RIGHT):
            if changing:
                return
            self.target_lane_index = (self.lane_index[0], self.lane_index[1], lane + (1 if a == RIGHT else -1))
        elif a in (ACCELERATE, DECELERATE):
            self.target_speed = action_plan(a, lane, traffic.n_lanes, float(self.speed), float(self.target_speed),
                                            self.desired_speed, self.game)[1]
        self.choices.append((round(float(self.road.time), 6), int(a)))


def road_traffic(road) -> Traffic:
    """The ``world.levelk.Traffic`` of ``road`` now, built once per step for all Level-K drivers."""
    views = road.shared_views
    if "levelk" not in views:
        ents = road.vehicles + road.objects
        nv = len(road.vehicles)
        x = np.array([e.position[0] for e in ents], dtype=float)
        v = np.array([e.speed if k < nv else 0.0 for k, e in enumerate(ents)], dtype=float)
        lane = np.array([e.lane_index[2] for e in ents], dtype=int)
        tl = np.array([e.target_lane_index[2] if k < nv else lane[k] for k, e in enumerate(ents)], dtype=int)
        length = np.array([e.LENGTH for e in ents], dtype=float)
        static = np.array([k >= nv or e.crashed for k, e in enumerate(ents)], dtype=bool)
        views["levelk"] = Traffic(x, v, lane, tl, length, static, len(road.network.graph["0"]["1"]))
        views["levelk_cols"] = {id(e): k for k, e in enumerate(ents)}
    return views["levelk"]


class CavMixin:
    """A CAV: meta-actions (paper order), a direct acceleration, fallback, or broken down."""

    DEFAULT_TARGET_SPEEDS = np.linspace(0.0, 30.0, 7)  # [m/s] 0, 5, ..., 30
    ACC_MAX = CAV_ACC_MAX  # [m/s^2] longitudinal command limits
    BRAKE_MAX = CAV_BRAKE_MAX  # [m/s^2]
    # minimal-risk fallback: IDM following, keep lane, bounded braking
    FALLBACK_BRAKE_MAX = 6.0  # [m/s^2]
    FALLBACK_ACC_MAX = 2.0  # [m/s^2]
    COMFORT_ACC_MAX = 2.0  # IDM parameters of the fallback [m/s^2]
    COMFORT_ACC_MIN = -5.0  # [m/s^2]
    DISTANCE_WANTED = 10.0  # [m] s0 + length
    TIME_WANTED = 1.5  # [s]
    DELTA = 4.0

    desired_gap = IDMVehicle.desired_gap

    def __init__(self, road, position, heading=0.0, speed=0.0, target_lane_index=None,
                 target_speed=None, target_speeds=None, route=None):
        super().__init__(road, position, heading, speed, target_lane_index, target_speed,
                         target_speeds, route)
        self.vid = -1
        self.role = ROLE_CAV
        self.cav_index = -1
        self.mode = "meta"  # meta | accel | brake | fallback | broken
        self.accel_command = 0.0
        self.breakdown: tuple[float, float] | None = None  # (time, decel)
        self.last_action: int | None = None

    @property
    def broken(self) -> bool:
        return self.mode == "broken"

    @property
    def active(self) -> bool:
        return self.mode != "broken" and not self.crashed

    def check_breakdown(self, t: float) -> None:
        if self.breakdown is not None and t >= self.breakdown[0] and self.mode != "broken":
            self.mode = "broken"
            self.target_lane_index = self.lane_index

    # --- commands (called once per decision step) ---
    def command_meta(self, action: int) -> None:
        if self.broken:
            return
        self.mode = "meta"
        self.last_action = int(action)
        MDPVehicle.act(self, HIGHWAY_ACTION[int(action)])

    def command_accel(self, accel: float) -> None:
        if self.broken:
            return
        self.mode = "accel"
        self.accel_command = float(accel)
        self.last_action = None
        # keep the MDP speed index consistent for a later switch back to meta-actions
        self.target_speed = self.speed
        self.speed_index = self.speed_to_index(self.speed)
        MDPVehicle.act(self)

    def command_brake(self) -> None:
        """The shield's emergency brake: ``BRAKE_MAX`` to standstill, the committed target lane held."""
        if self.broken:
            return
        self.mode = "brake"
        self.last_action = None
        self.target_speed = self.speed  # a later CRUISE holds the speed reached, not the old target
        self.speed_index = self.speed_to_index(self.speed)
        MDPVehicle.act(self)

    def command_fallback(self) -> None:
        if self.broken:
            return
        self.mode = "fallback"
        self.last_action = None
        self.target_lane_index = self.lane_index
        MDPVehicle.act(self)

    def fallback_accel(self) -> float:
        """The minimal-risk fallback's acceleration now [m/s^2]: IDM behind the vehicle ahead in the lane, bounded."""
        front, _ = self.road.neighbour_vehicles(self, self.lane_index)
        a = IDMVehicle.acceleration(self, ego_vehicle=self, front_vehicle=front)
        return min(max(a, -self.FALLBACK_BRAKE_MAX), self.FALLBACK_ACC_MAX)

    # --- low-level control (called every simulation step) ---
    def speed_control(self, target_speed: float) -> float:
        if self.mode == "broken":
            dec = self.breakdown[1] if self.breakdown else self.BRAKE_MAX
            freq = getattr(self.road, "frequency", DEFAULT_FREQUENCY)
            return -min(dec, max(self.speed, 0.0) * freq)
        if self.mode == "brake":
            return -min(self.BRAKE_MAX, max(self.speed, 0.0) * getattr(self.road, "frequency", DEFAULT_FREQUENCY))
        if self.mode == "accel":
            a = self.accel_command
        elif self.mode == "fallback":
            a = self.fallback_accel()
        else:
            a = self.KP_A * (target_speed - self.speed)
        a = min(max(a, -self.BRAKE_MAX), self.ACC_MAX)
        # never backwards: IDM following (fallback) or a commanded deceleration at standstill would reverse
        return float(max(a, -max(self.speed, 0.0) * getattr(self.road, "frequency", DEFAULT_FREQUENCY)))


class PlatoonVehicle(CavMixin, FastControlMixin, MDPVehicle):
    """A CAV of the platoon (see ``CavMixin``)."""


class StalledVehicle(Obstacle):
    """A stopped car (accident, breakdown): a vehicle-sized obstacle."""

    LENGTH = VEHICLE_LENGTH
    WIDTH = VEHICLE_WIDTH

    def __init__(self, road, position, heading=0.0, speed=0.0):
        super().__init__(road, position, heading, speed)
        self.vid = -1
        self.role = ROLE_STALLED
