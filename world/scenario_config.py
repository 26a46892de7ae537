"""Scenario configuration: typed, frozen records loaded from ``configs/scenarios/*.yaml``.

A scenario file has the keys ``name``, ``description``, ``base`` (a :class:`ScenarioConfig`
mapping) and ``variants`` (name -> overrides of ``base``).  Every variant is fully
validated at load time, so nothing starts half-configured.

Units: distances [m], speeds [m/s], accelerations [m/s^2], times [s],
density [veh/km/lane].  Lanes are numbered 0 (left, y = 0 m) to lanes-1 (right).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Literal, Mapping

from world.config_files import CONFIG_DIR
from world.dimensions import DEFAULT_FREQUENCY
from world.shield import DEFAULT_SHIELD, SHIELD_FILE
from world.typed_config import Config, ConfigError, Range, deep_merge, load, read_yaml

if TYPE_CHECKING:
    from world.levelk import GameParams

SCENARIO_DIR = CONFIG_DIR / "scenarios"
PAPER_SCENARIOS = ("human_interference", "traffic_accident", "flow_oscillation")  # the paper's evaluation

DENSITY_LEVELS: dict[str, float] = {"simple": 10.0, "medium": 20.0, "hard": 30.0}
"""The paper's traffic density levels [veh/km/lane]."""

MAX_DENSITY = 60.0  # [veh/km/lane] above this vehicles no longer fit at highway speeds


class CutIn(Config):
    """An aggressive HDV in an adjacent lane cuts in front of the platoon leader."""

    at_s: Range(float, 0.0, 600.0) = 2.0  # trigger time [s]
    ahead_m: Range(float, 0.0, 200.0) = 14.0  # start ahead of leader [m]
    side: Literal["left", "right", "any"] = "any"
    speed_delta: Range(float, -10.0, 10.0) = 1.0  # faster than platoon [m/s]


class EmergencyBrake(Config):
    """An HDV ahead of the platoon, in its lane, brakes hard for a while."""

    at_s: Range(float, 0.0, 600.0) = 4.0
    ahead_m: Range(float, 5.0, 300.0) = 30.0
    decel: Range(float, 0.5, 10.0) = 6.0  # [m/s^2]
    duration_s: Range(float, 0.1, 60.0) = 2.5


class Stalled(Config):
    """Stalled vehicles at random positions ahead, in random (or the given) lanes."""

    count: Range(int, 1, 20) = 2
    ahead_m: tuple[Range(float, 20.0, 2000.0), Range(float, 20.0, 2000.0)] = (150.0, 350.0)
    lanes: tuple[int, ...] = ()  # empty: random lanes


class Accident(Config):
    """A multi-vehicle collision: stopped vehicles that block the given lanes."""

    ahead_m: Range(float, 20.0, 2000.0) = 200.0
    jitter_m: Range(float, 0.0, 500.0) = 0.0  # uniform +- on ahead_m
    lanes: tuple[int, ...] = (0, 1)
    vehicles: Range(int, 1, 20) = 5
    spread_m: Range(float, 0.0, 200.0) = 30.0


class LeaderBreakdown(Config):
    """The platoon leader breaks down and decelerates to a stop."""

    at_s: Range(float, 0.0, 600.0) = 3.0
    decel: Range(float, 0.5, 10.0) = 5.0  # [m/s^2]


class StopAndGo(Config):
    """HDVs ahead whose desired speed alternates between low and high: stop-and-go waves."""

    wave_makers: Range(int, 1, 20) = 3
    period_s: Range(float, 1.0, 600.0) = 12.0
    low_speed: Range(float, 0.0, 40.0) = 8.0
    high_speed: Range(float, 0.0, 40.0) = 26.0


class Disturbances(Config):
    cut_in: CutIn | None = None
    emergency_brake: EmergencyBrake | None = None
    stalled: Stalled | None = None
    accident: Accident | None = None
    leader_breakdown: LeaderBreakdown | None = None
    stop_and_go: StopAndGo | None = None


class SpeedDistribution(Config):
    """Initial HDV speeds: uniform [low, high] or a two-mode normal mixture."""

    kind: Literal["uniform", "bimodal"] = "uniform"
    low: Range(float, 0.0, 40.0) = 21.0
    high: Range(float, 0.0, 40.0) = 26.0
    modes: tuple[Range(float, 0.0, 40.0), Range(float, 0.0, 40.0)] = (14.0, 28.0)
    std: Range(float, 0.0, 10.0) = 1.5
    weight: Range(float, 0.0, 1.0) = 0.5  # share of the first mode

    def validate(self) -> None:
        if self.low > self.high:
            raise ConfigError(f"hdv_speed: low {self.low} > high {self.high}")


class DriverMix(Config):
    """Shares of HDV driver styles (normalised at use)."""

    aggressive: Range(float, 0.0, 1.0) = 0.2
    neutral: Range(float, 0.0, 1.0) = 0.6
    conservative: Range(float, 0.0, 1.0) = 0.2

    def validate(self) -> None:
        if self.aggressive + self.neutral + self.conservative <= 0:
            raise ConfigError("drivers: shares sum to zero")


class LevelK(Config):
    """Level-K drivers (``world.levelk``) among the background HDVs spawned near the platoon.

    Each background HDV spawned within ``near_m`` of the platoon (ahead of the leader or
    behind the tail) becomes level 1 with probability ``level1``, level 2 with ``level2``,
    and stays level 0 (IDM/MOBIL) otherwise; the draw is the scene's, so seeded."""

    level1: Range(float, 0.0, 1.0) = 0.5
    level2: Range(float, 0.0, 1.0) = 0.0
    near_m: Range(float, 0.0, 3000.0) = 150.0
    decision_period_s: Range(float, 0.01, 10.0) = 0.5
    horizon_s: Range(float, 0.25, 20.0) = 3.0
    speed_step: Range(float, 0.1, 10.0) = 2.5  # [m/s]
    lane_change_gain: Range(float, 0.0, 10.0) = 0.5  # [m/s]
    collision_margin: Range(float, 0.0, 10.0) = 1.0  # [m]
    reaction_s: Range(float, 0.0, 5.0) = 0.5  # [s]

    def validate(self) -> None:
        if self.level1 + self.level2 > 1.0 + 1e-9:
            raise ConfigError(f"levelk: shares level1 {self.level1} + level2 {self.level2} exceed 1")

    def game(self) -> GameParams:
        # lazy: world.levelk compiles with numba, which an agent process reading a scenario file
        # (agents.checkpoints) would import for nothing (0.23 s of its start)
        from world.levelk import GameParams

        return GameParams(horizon_s=self.horizon_s, speed_step=self.speed_step,
                          lane_change_gain=self.lane_change_gain, collision_margin=self.collision_margin,
                          reaction_s=self.reaction_s)


class RewardWeights(Config):
    """Weights and constants of the paper's reward (Section "Reward for Platooning").

    ``lane`` multiplies the paper's r_L = -cos(pi (y - y_c) / 4), which as printed is
    lowest (-1) at the lane centre; a negative weight therefore rewards lane discipline.
    """

    collision: float = 5.0  # w_C
    lane: float = -0.1  # w_L (see class docstring)
    speed: float = 0.4  # w_F
    accel: float = 0.1  # w_A
    lanes_used: float = 0.2  # w_M
    headway: float = 0.02  # w_H
    speed_sync: float = 0.05  # w_S
    v_min: Range(float, 0.0, 40.0) = 20.0  # [m/s]
    v_max: Range(float, 0.0, 40.0) = 30.0  # [m/s]
    a_max: Range(float, 0.1, 20.0) = 5.0  # [m/s^2]
    target_gap: Range(float, 0.5, 100.0) = 8.0  # d* [m], bumper to bumper
    # Caps on the errors of r_H and r_S (None: uncapped, as in the paper).  Capped, every step's
    # reward is bounded below, which is what lets a collision penalty outweigh any crash-free
    # future (``crash_margin``); uncapped, a split platoon earns ever less per step and ending
    # the episode by a crash can pay.
    gap_error_cap: Range(float, 0.0, 1000.0) | None = None  # [m]
    speed_error_cap: Range(float, 0.0, 100.0) | None = None  # [m/s]
    # Not in the paper: w_T of a time-to-collision term r_T = -max(0, 1 - TTC / ttc_horizon) per member,
    # TTC to the vehicle ahead in its lane (0 at or beyond the horizon, -1 at contact); 0 leaves it out.
    # A dense warning before a crash, for the DRL baselines (docs/learning.md).
    ttc: Range(float, 0.0, 100.0) = 0.0  # w_T
    ttc_horizon: Range(float, 0.1, 60.0) = 3.0  # [s]

    def validate(self) -> None:
        if self.v_max <= self.v_min:
            raise ConfigError(f"reward: v_max {self.v_max} must exceed v_min {self.v_min}")

    def step_bounds(self, n_lanes: int, accel_bound: float) -> tuple[float, float]:
        """Lowest and highest R_global of a crash-free step (-inf when a term is uncapped).

        ``accel_bound``: the largest |acceleration| a CAV is commanded [m/s^2]."""
        def span(w, lo, hi):
            return min(w * lo, w * hi), max(w * lo, w * hi)

        parts = [span(self.lane, -1.0, 0.0),  # |y - y_c| <= half a lane (4 m): cos in [0, 1]
                 span(self.speed, 0.0, 1.0),
                 span(self.accel, 1.0 - accel_bound / self.a_max, 1.0),
                 span(self.lanes_used, 0.0, 1.0 - 1.0 / n_lanes),
                 span(self.ttc, -1.0, 0.0)]
        for w, cap in ((self.headway, self.gap_error_cap), (self.speed_sync, self.speed_error_cap)):
            parts.append(span(w, -cap, 0.0) if cap is not None else (0.0, 0.0) if w == 0 else
                         (-float("inf"), 0.0) if w > 0 else (0.0, float("inf")))
        return sum(p[0] for p in parts), sum(p[1] for p in parts)

    def crash_margin(self, n_cavs: int, n_lanes: int, gamma: float, accel_bound: float) -> float:
        """How much lower the return of a crash is than that of the worst crash-free future.

        A crash ends the episode: its return is at best the best step with one of the
        ``n_cavs`` members crashed, ``hi - collision / n_cavs``; going on returns at least
        ``lo / (1 - gamma)``.  Positive: a crash never pays, whatever the traffic."""
        lo, hi = self.step_bounds(n_lanes, accel_bound)
        future = lo / (1.0 - gamma) if gamma < 1.0 else (-float("inf") if lo < 0 else 0.0)
        return future - (hi - self.collision / n_cavs)


class ScenarioConfig(Config):
    name: str = "scenario"
    variant: str = "default"
    lanes: Range(int, 2, 5) = 3
    n_cavs: Range(int, 1, 10) = 3
    platoon_lane: Range(int, 0, 4) = 1
    platoon_gap: Range(float, 2.0, 60.0) = 8.0  # bumper to bumper [m]
    platoon_speed: Range(float, 0.0, 40.0) = 25.0
    leader_x: Range(float, 0.0, 5000.0) = 300.0
    density: float | str = "medium"  # simple | medium | hard | veh/km/lane
    spawn_behind: Range(float, 0.0, 2000.0) = 200.0
    spawn_ahead: Range(float, 50.0, 3000.0) = 400.0
    duration: Range(float, 0.5, 3600.0) = 30.0  # [s]
    frequency: Range(int, 1, 100) = DEFAULT_FREQUENCY  # simulation = decision rate [Hz]
    speed_limit: Range(float, 5.0, 40.0) = 33.3
    d_vision: Range(float, 10.0, 1000.0) = 200.0
    obs_vehicles: Range(int, 2, 50) = 10  # rows of the local observation
    hdv_speed: SpeedDistribution = SpeedDistribution()
    shuffle_speeds: bool = False  # random vehicle ordering (speeds independent of position)
    drivers: DriverMix = DriverMix()
    disturbances: Disturbances = Disturbances()
    levelk: LevelK | None = None  # Level-K drivers near the platoon (None: every HDV is IDM/MOBIL)
    reward: RewardWeights = RewardWeights()
    # A falsification scene beyond the shield's contract (``bench falsify --outside-contract``): its HDVs may brake
    # harder than ``hdv_brake_max``; its collisions are reported apart, not as the shield's failures.
    outside_contract: bool = False

    def validate(self) -> None:
        if not isinstance(self.density, float):
            raise ConfigError(f"key 'density': unresolved value {self.density!r}")
        if not (0.0 < self.density <= MAX_DENSITY):
            raise ConfigError(f"key 'density': value {self.density!r} out of range (0, {MAX_DENSITY}]")
        if self.platoon_lane >= self.lanes:
            raise ConfigError(f"key 'platoon_lane': value {self.platoon_lane} >= lanes ({self.lanes})")
        d = self.disturbances
        for key, spec in (("stalled", d.stalled), ("accident", d.accident)):
            if spec is not None:
                for lane in spec.lanes:
                    if not 0 <= lane < self.lanes:
                        raise ConfigError(
                            f"key 'disturbances.{key}.lanes': lane {lane} not in [0, {self.lanes - 1}]"
                        )
        if d.accident is not None and len(set(d.accident.lanes)) >= self.lanes:
            raise ConfigError("key 'disturbances.accident.lanes': blocks every lane; nothing can pass")
        if (d.emergency_brake is not None and d.emergency_brake.decel > DEFAULT_SHIELD.hdv_brake_max
                and not self.outside_contract):
            raise ConfigError(f"key 'disturbances.emergency_brake.decel': value {d.emergency_brake.decel} exceeds "
                              f"the most an HDV brakes in the shield's assumptions ({DEFAULT_SHIELD.hdv_brake_max}, "
                              f"hdv_brake_max in {SHIELD_FILE}; a falsification scene beyond it sets "
                              f"outside_contract: true)")
        if d.cut_in is not None and self.lanes < 2:
            raise ConfigError("key 'disturbances.cut_in': needs at least two lanes")

    @property
    def dt(self) -> float:
        return 1.0 / self.frequency

    @property
    def max_steps(self) -> int:
        return int(round(self.duration * self.frequency))


def resolve_density(value: object, source: object = None, key: str = "density") -> float:
    """``simple``/``medium``/``hard`` or a number [veh/km/lane] -> float, validated."""
    where = f"{source}: key '{key}'" if source else f"key '{key}'"
    if isinstance(value, str):
        if value in DENSITY_LEVELS:
            return DENSITY_LEVELS[value]
        try:
            value = float(value)
        except ValueError:
            raise ConfigError(
                f"{where}: value {value!r} is not one of {sorted(DENSITY_LEVELS)} or a number"
            ) from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: value {value!r} is not one of {sorted(DENSITY_LEVELS)} or a number")
    value = float(value)
    if not (0.0 < value <= MAX_DENSITY):
        raise ConfigError(f"{where}: value {value!r} out of range (0, {MAX_DENSITY}]")
    return value


class ScenarioFile(Config):
    name: str
    description: str
    path: Path
    variants: dict[str, ScenarioConfig]
    trained_on: str | None = None  # scenario whose shipped policies this one evaluates (none trained here)

    def variant(self, name: str) -> ScenarioConfig:
        if name not in self.variants:
            raise ConfigError(f"{self.path}: no variant {name!r}; variants: {sorted(self.variants)}")
        return self.variants[name]


def scenario_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        return p
    return SCENARIO_DIR / f"{name_or_path}.yaml"


def available_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def _build(raw: Mapping, source: Path, prefix: str, overrides: Mapping) -> ScenarioConfig:
    merged = deep_merge(raw, overrides)
    if "density" in merged:
        key = f"{prefix}.density" if prefix else "density"
        merged["density"] = resolve_density(merged["density"], source, key)
    else:
        merged["density"] = DENSITY_LEVELS["medium"]
    return load(ScenarioConfig, merged, source=source, prefix=prefix)


def load_scenario_file(name_or_path: str | Path, overrides: Mapping | None = None) -> ScenarioFile:
    """Load and validate a scenario file and every one of its variants.

    ``overrides`` (e.g. ``{"density": "hard", "n_cavs": 4}``) apply to every variant.
    """
    path = scenario_path(name_or_path)
    if not path.is_file():
        raise ConfigError(
            f"unknown scenario {str(name_or_path)!r}: no file {path}; available: {available_scenarios()}"
        )
    data = read_yaml(path)
    allowed = {"name", "description", "base", "variants", "trained_on", "search", "falsified"}  # the last two: bench
    # falsify's (world.search_space)
    for k in data:
        if k not in allowed:
            raise ConfigError(f"{path}: key '{k}': unknown key; known keys: {sorted(allowed)}")
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise ConfigError(f"{path}: key 'name': expected a string, got {name!r}")
    base = data.get("base", {}) or {}
    if not isinstance(base, Mapping):
        raise ConfigError(f"{path}: key 'base': expected a mapping, got {base!r}")
    raw_variants = data.get("variants") or {"default": {}}
    if not isinstance(raw_variants, Mapping):
        raise ConfigError(f"{path}: key 'variants': expected a mapping, got {raw_variants!r}")
    overrides = dict(overrides or {})
    variants: dict[str, ScenarioConfig] = {}
    for vname, vraw in raw_variants.items():
        if vraw is None:
            vraw = {}
        if not isinstance(vraw, Mapping):
            raise ConfigError(f"{path}: key 'variants.{vname}': expected a mapping, got {vraw!r}")
        merged = deep_merge(deep_merge(base, vraw), {"name": name, "variant": str(vname)})
        try:
            variants[str(vname)] = _build(merged, path, "", overrides)
        except ConfigError as exc:
            raise ConfigError(f"{exc} (in variant {vname!r})") from None
    trained_on = data.get("trained_on")
    if trained_on is not None and (not isinstance(trained_on, str) or not scenario_path(trained_on).is_file()):
        raise ConfigError(f"{path}: key 'trained_on': value {trained_on!r} is not a scenario; "
                          f"available: {available_scenarios()}")
    return ScenarioFile(name=name, description=str(data.get("description", "")), path=path, variants=variants,
                        trained_on=trained_on)
