"""Build the road and place vehicles for a scenario variant (seeded).

Placement: the platoon drives in formation in ``platoon_lane``; HDVs fill the spawn
segment ``[leader_x - spawn_behind, leader_x + spawn_ahead]`` so that the segment holds
``density`` vehicles per km and lane (CAVs included, stalled vehicles excluded).  Each
HDV's initial speed is capped so that it can stop behind its leader, so that no crash is
built into the initial scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from highway_env.road.lane import StraightLane
from highway_env.road.road import RoadNetwork

from world.dimensions import LANE_WIDTH, VEHICLE_LENGTH  # noqa: F401 - LANE_WIDTH re-exported
from world.fastroad import FastRoad
from world.scenario_config import ScenarioConfig
from world.shield import DEFAULT_SHIELD, ShieldConfig, required_gap
from world.vehicles import HDV, STYLE_NAMES, LevelKHDV, PlatoonVehicle, StalledVehicle

MIN_SPAWN_GAP = 6.0  # [m] bumper-to-bumper between spawned vehicles
SPAWN_BRAKE = 4.0  # [m/s^2] initial speeds are capped to stop behind the leader at this rate


@dataclass
class Scene:
    road: FastRoad
    cavs: list[PlatoonVehicle]
    hdvs: list[HDV]
    stalled: list[StalledVehicle]
    segment: tuple[float, float]  # spawn segment [m]
    hazard_x: float | None = None  # x of the first static hazard ahead of the platoon [m]
    hazard_end_x: float | None = None  # x beyond which the static hazard is passed [m]
    special: dict = field(default_factory=dict)  # disturbance vehicles by name


def lane_y(lane: int) -> float:
    return lane * LANE_WIDTH


def make_road(cfg: ScenarioConfig, rng: np.random.Generator) -> FastRoad:
    net = RoadNetwork.straight_road_network(cfg.lanes, start=0.0, length=20000.0, speed_limit=cfg.speed_limit)
    return FastRoad(network=net, np_random=rng, record_history=False, frequency=cfg.frequency)


def _style_probs(cfg: ScenarioConfig) -> np.ndarray:
    d = cfg.drivers
    w = np.array([getattr(d, s) for s in STYLE_NAMES], dtype=float)
    return w / w.sum()


def _sample_speeds(cfg: ScenarioConfig, rng: np.random.Generator, n: int) -> np.ndarray:
    s = cfg.hdv_speed
    if s.kind == "uniform":
        v = rng.uniform(s.low, s.high, size=n)
    else:
        first = rng.random(n) < s.weight
        v = np.where(first, rng.normal(s.modes[0], s.std, n), rng.normal(s.modes[1], s.std, n))
    return np.clip(v, 0.0, cfg.speed_limit)


def _free_positions(lo: float, hi: float, blocked: list[tuple[float, float]], k: int,
                    rng: np.random.Generator) -> list[float]:
    """k positions spread evenly (with jitter) over [lo, hi] minus the blocked intervals."""
    if k <= 0:
        return []
    pieces = []
    cur = lo
    for a, b in sorted(blocked):
        if b <= cur or a >= hi:
            continue
        if a > cur:
            pieces.append((cur, a))
        cur = max(cur, b)
    if cur < hi:
        pieces.append((cur, hi))
    total = sum(b - a for a, b in pieces)
    if total <= 0:
        return []
    spacing = total / k
    out = []
    for i in range(k):
        u = (i + 0.5 + rng.uniform(-0.3, 0.3)) * spacing  # position along the concatenated free length
        for a, b in pieces:
            if u <= b - a:
                out.append(a + u)
                break
            u -= b - a
    out.sort()
    # enforce a minimum spacing by dropping the vehicles that do not fit
    kept = []
    for x in out:
        if not kept or x - kept[-1] >= VEHICLE_LENGTH + MIN_SPAWN_GAP:
            kept.append(x)
    return kept


def build_scene(cfg: ScenarioConfig, rng: np.random.Generator) -> Scene:
    road = make_road(cfg, rng)
    lane_ids = [("0", "1", i) for i in range(cfg.lanes)]
    dist = cfg.disturbances
    x_lead = cfg.leader_x
    seg = (x_lead - cfg.spawn_behind, x_lead + cfg.spawn_ahead)
    seg_len_km = (seg[1] - seg[0]) / 1000.0
    blocked: dict[int, list[tuple[float, float]]] = {i: [] for i in range(cfg.lanes)}
    scene = Scene(road=road, cavs=[], hdvs=[], stalled=[], segment=seg)

    # --- the platoon ---
    spacing = cfg.platoon_gap + VEHICLE_LENGTH
    pl = cfg.platoon_lane
    for i in range(cfg.n_cavs):
        x = x_lead - i * spacing
        cav = PlatoonVehicle(road, [x, lane_y(pl)], 0.0, cfg.platoon_speed, target_lane_index=lane_ids[pl],
                             target_speed=cfg.platoon_speed)
        cav.cav_index = i
        scene.cavs.append(cav)
    x_tail = x_lead - (cfg.n_cavs - 1) * spacing
    blocked[pl].append((x_tail - 20.0, x_lead + 12.0))
    if dist.leader_breakdown is not None:
        scene.cavs[0].breakdown = (dist.leader_breakdown.at_s, dist.leader_breakdown.decel)

    # --- static hazards ---
    hazard_xs = []
    stoppable = x_lead + _stoppable_ahead(cfg, DEFAULT_SHIELD)  # the scenarios' contract
    if dist.accident is not None:
        acc = dist.accident
        x0 = x_lead + acc.ahead_m + (rng.uniform(-acc.jitter_m, acc.jitter_m) if acc.jitter_m else 0.0)
        x0 = max(x0, stoppable)
        for k in range(acc.vehicles):
            lane = acc.lanes[k % len(acc.lanes)]
            x = x0 + (acc.spread_m * k / max(acc.vehicles - 1, 1))
            heading = float(rng.uniform(-0.25, 0.25))
            o = StalledVehicle(road, [x, lane_y(lane) + rng.uniform(-0.5, 0.5)], heading)
            scene.stalled.append(o)
            hazard_xs.append(x)
        for lane in set(acc.lanes):
            blocked[lane].append((x0 - 80.0, x0 + acc.spread_m + 15.0))
    if dist.stalled is not None:
        st = dist.stalled
        for k in range(st.count):
            lane = st.lanes[k % len(st.lanes)] if st.lanes else int(rng.integers(cfg.lanes))
            x = max(x_lead + float(rng.uniform(*st.ahead_m)), stoppable)
            o = StalledVehicle(road, [x, lane_y(lane)], 0.0)
            scene.stalled.append(o)
            hazard_xs.append(x)
            blocked[lane].append((x - 80.0, x + 15.0))
    if hazard_xs:
        scene.hazard_x = min(hazard_xs) - VEHICLE_LENGTH
        scene.hazard_end_x = max(hazard_xs) + VEHICLE_LENGTH

    # --- scripted HDVs ---
    specials: list[HDV] = []
    if dist.cut_in is not None:
        ci = dist.cut_in
        sides = [s for s in (pl - 1, pl + 1) if 0 <= s < cfg.lanes]
        if ci.side == "left" and pl - 1 >= 0:
            sides = [pl - 1]
        elif ci.side == "right" and pl + 1 < cfg.lanes:
            sides = [pl + 1]
        lane = sides[int(rng.integers(len(sides)))]
        x = x_lead + ci.ahead_m
        v = HDV(road, [x, lane_y(lane)], 0.0, cfg.platoon_speed + ci.speed_delta, target_lane_index=lane_ids[lane])
        v.apply_style("aggressive", rng)
        v.POLITENESS = 0.0
        v.target_speed = cfg.platoon_speed + ci.speed_delta
        v.cut_in = (ci.at_s, pl)
        specials.append(v)
        scene.special["cut_in"] = v
        blocked[lane].append((x - 25.0, x + 25.0))
        blocked[pl].append((x_lead, x + 30.0))
    if dist.emergency_brake is not None:
        eb = dist.emergency_brake
        x = x_lead + eb.ahead_m + VEHICLE_LENGTH
        v = HDV(road, [x, lane_y(pl)], 0.0, cfg.platoon_speed, target_lane_index=lane_ids[pl])
        v.apply_style("neutral", rng)
        v.target_speed = cfg.platoon_speed
        v.enable_lane_change = False
        v.brake = (eb.at_s, eb.at_s + eb.duration_s, eb.decel)
        specials.append(v)
        scene.special["emergency_brake"] = v
        blocked[pl].append((x_lead, x + 40.0))

    # --- background HDVs to the target density ---
    n_total = int(round(cfg.density * seg_len_km * cfg.lanes))
    n_hdv = max(n_total - cfg.n_cavs - len(specials), 0)
    base, extra = divmod(n_hdv + cfg.n_cavs + len(specials), cfg.lanes)
    per_lane_total = [base + (1 if i < extra else 0) for i in range(cfg.lanes)]
    # lanes holding the platoon/specials get fewer background vehicles
    occupied = {i: 0 for i in range(cfg.lanes)}
    occupied[pl] += cfg.n_cavs
    for v in specials:
        occupied[v.lane_index[2]] += 1
    per_lane = [max(per_lane_total[i] - occupied[i], 0) for i in range(cfg.lanes)]
    probs = _style_probs(cfg)
    background: list[HDV] = []
    hdv_class = LevelKHDV if cfg.levelk is not None else HDV
    for lane in range(cfg.lanes):
        xs = _free_positions(seg[0], seg[1], blocked[lane], per_lane[lane], rng)
        for x in xs:
            v = hdv_class(road, [x, lane_y(lane)], 0.0, 0.0, target_lane_index=lane_ids[lane])
            v.apply_style(STYLE_NAMES[int(rng.choice(len(STYLE_NAMES), p=probs))], rng)
            background.append(v)
    speeds = _sample_speeds(cfg, rng, len(background))
    if not cfg.shuffle_speeds:
        # ordered flow: within each lane, faster vehicles ahead (no closing in at start)
        lanes_of = np.array([v.lane_index[2] for v in background], dtype=int)
        xs_of = np.array([v.position[0] for v in background], dtype=float)
        for lane in range(cfg.lanes):
            idx = np.flatnonzero(lanes_of == lane)
            idx = idx[np.argsort(xs_of[idx], kind="stable")]
            speeds[idx] = np.sort(speeds[idx])
    for v, s in zip(background, speeds):
        v.speed = float(s)

    if cfg.levelk is not None:
        _assign_levels(cfg, background, x_tail, x_lead, rng)

    if dist.stop_and_go is not None:
        sg = dist.stop_and_go
        ahead = [v for v in background if v.position[0] > x_lead + 40.0]
        ahead.sort(key=lambda v: v.position[0])
        for k, v in enumerate(ahead[: sg.wave_makers]):
            v.speed_wave = (sg.period_s, sg.low_speed, sg.high_speed, float(rng.uniform(0, sg.period_s)))
            scene.special.setdefault("wave_makers", []).append(v)

    scene.hdvs = specials + background
    road.vehicles = list(scene.cavs) + scene.hdvs
    road.objects = list(scene.stalled)
    _cap_initial_speeds(road)
    for v in _unsurvivable_fronts(road, scene.cavs, DEFAULT_SHIELD):  # the scenarios' contract
        road.vehicles.remove(v)
        scene.hdvs.remove(v)
    for k, v in enumerate(road.vehicles + road.objects):
        v.vid = k
    road.invalidate()
    return scene


def _assign_levels(cfg: ScenarioConfig, background: list, x_tail: float, x_lead: float,
                   rng: np.random.Generator) -> None:
    """Level 1 / 2 for background HDVs near the platoon, by the shares of ``cfg.levelk`` (see ``LevelK``)."""
    lk = cfg.levelk
    game = lk.game()
    period = max(int(round(lk.decision_period_s * cfg.frequency)), 1)
    for v in background:
        x = v.position[0]
        if not (x_tail - lk.near_m <= x <= x_lead + lk.near_m):
            continue
        u = float(rng.random())
        level = 1 if u < lk.level1 else 2 if u < lk.level1 + lk.level2 else 0
        v.set_level(level, game, period)


def _cap_initial_speeds(road: FastRoad) -> None:
    """Cap HDV speeds so that each can stop behind its leader: v <= sqrt(v_f^2 + 2 b gap)."""
    ents = road.vehicles + road.objects
    by_lane: dict[int, list] = {}
    for e in ents:
        by_lane.setdefault(e.lane_index[2], []).append(e)
    for lane_ents in by_lane.values():
        lane_ents.sort(key=lambda e: -e.position[0])
        for front, back in zip(lane_ents, lane_ents[1:]):
            if not isinstance(back, HDV):
                continue
            gap = front.position[0] - back.position[0] - VEHICLE_LENGTH - 2.0
            vmax = float(np.sqrt(max(front.speed, 0.0) ** 2 + 2 * SPAWN_BRAKE * max(gap, 0.0)))
            if back.speed > vmax:
                back.speed = vmax


def _stoppable_ahead(cfg: ScenarioConfig, shield: ShieldConfig) -> float:
    """The nearest [m, centre to centre] a standing hazard may start ahead of the leader: where the leader can still
    stop at the shield's assumed braking (``world.shield.required_gap`` to a standing body), plus both half lengths
    and 1 m for a body turned across the lane.  A hazard drawn nearer (an ``ahead_m`` less its ``jitter_m`` below it:
    the falsifier found one 41 m ahead of a platoon at 27 m/s) is placed here: no scene starts unsurvivable."""
    need = required_gap(cfg.platoon_speed, 0.0, shield.response_hdv, shield.cav_brake_max, 1.0, shield.d_min)
    return need + VEHICLE_LENGTH + 1.0


def _unsurvivable_fronts(road: FastRoad, cavs: list[PlatoonVehicle], shield: ShieldConfig) -> list:
    """Background HDVs spawned so close ahead of a CAV that it could not stop if they braked at the most the
    shield assumes (``world.shield.required_gap``): removed, so that no scene starts unsurvivable."""
    out = []
    for cav in cavs:
        lane = cav.lane_index[2]
        ahead = sorted((e for e in road.vehicles + road.objects
                        if e.lane_index[2] == lane and e.position[0] > cav.position[0] and e not in cavs),
                       key=lambda e: e.position[0])
        for e in ahead:
            gap = e.position[0] - cav.position[0] - (e.LENGTH + cav.LENGTH) / 2
            b = shield.hdv_brake_max if isinstance(e, HDV) else 1.0
            v_e = e.speed if isinstance(e, HDV) else 0.0
            if gap >= required_gap(cav.speed, v_e, shield.response_hdv, shield.cav_brake_max, b, shield.d_min):
                break
            if not isinstance(e, HDV) or e.scripted:
                break  # a stalled car or a scripted disturbance is the scenario's point: kept
            out.append(e)
    return list(dict.fromkeys(out))


def realized_density(road: FastRoad, segment: tuple[float, float], lanes: int) -> float:
    """Moving vehicles (HDVs and CAVs) per km and lane inside ``segment`` [veh/km/lane]."""
    lo, hi = segment
    n = sum(1 for v in road.vehicles if lo <= v.position[0] <= hi)
    return n / ((hi - lo) / 1000.0 * lanes)
