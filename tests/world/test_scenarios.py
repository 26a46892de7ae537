import numpy as np
import pytest

from world.actions import CRUISE, DECELERATE
from world.env import PlatoonEnv
from world.scenario_config import (
    DENSITY_LEVELS,
    available_scenarios,
    load_scenario_file,
)
from world.vehicles import StalledVehicle
from world.scenario_config import PAPER_SCENARIOS


def test_every_scenario_file_loads_with_several_variants():
    names = available_scenarios()
    for required in ("human_interference", "traffic_accident", "flow_oscillation",
                     "hil_static_obstruction", "hil_leader_breakdown"):
        assert required in names
    for n in names:
        sf = load_scenario_file(n)
        assert len(sf.variants) >= 2, n


@pytest.mark.parametrize("level", ["simple", "medium", "hard"])
@pytest.mark.parametrize("scenario", PAPER_SCENARIOS)
def test_realized_density_within_15_percent(scenario, level):
    env = PlatoonEnv(scenario=scenario, density=level)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        target = DENSITY_LEVELS[level]
        assert abs(info["density"] - target) <= 0.15 * target, (seed, info["density"])


def test_accident_blocks_the_named_lanes_ahead():
    env = PlatoonEnv(scenario="traffic_accident", variant="block_left_two")
    env.reset(seed=0)
    stalled = [o for o in env.road.objects if isinstance(o, StalledVehicle)]
    assert len(stalled) == 5
    lead_x = env.cavs[0].position[0]
    assert {o.lane_index[2] for o in stalled} == {0, 1}
    assert all(o.position[0] > lead_x + 100 for o in stalled)


def test_stalled_random_positions_ahead():
    env = PlatoonEnv(scenario="traffic_accident", variant="stalled_random")
    positions = []
    for seed in range(3):
        env.reset(seed=seed)
        lead_x = env.cavs[0].position[0]
        st = env.road.objects
        assert len(st) == 3 and all(150 <= o.position[0] - lead_x <= 400 for o in st)
        positions.append(sorted((o.lane_index[2], round(o.position[0], 1)) for o in st))
    assert positions[0] != positions[1]


def test_leader_breaks_down_at_about_5_mps2():
    env = PlatoonEnv(scenario="hil_leader_breakdown", variant="breakdown_early")
    env.reset(seed=0)
    at = env.cfg.disturbances.leader_breakdown.at_s
    speeds = []
    for _ in range(int((at + 2.0) * 15)):
        env.step([DECELERATE if i else CRUISE for i in range(3)])
        speeds.append(env.cavs[0].speed)
    k0 = int(at * 15) + 2
    decel = -(speeds[k0 + 10] - speeds[k0]) / (10 / 15)
    assert decel == pytest.approx(5.0, abs=0.3)
    assert env.cavs[0].broken


def test_cut_in_happens_in_front_of_the_platoon():
    env = PlatoonEnv(scenario="human_interference", variant="cut_in_left")
    env.reset(seed=0)
    cutter = env.scene.special["cut_in"]
    lane = env.cfg.platoon_lane
    assert cutter.lane_index[2] != lane
    seen = False
    for _ in range(8 * 15):
        env.step([CRUISE] * 3)
        gap = cutter.position[0] - env.cavs[0].position[0]
        if cutter.lane_index[2] == lane and 0 < gap < 30:
            seen = True
            break
    assert seen


def test_scripted_cut_in_waits_for_a_gap():
    # the cutter alongside the leader when its time comes: it must not move over until a gap allows it
    env = PlatoonEnv(scenario="human_interference", variant="cut_in_left")
    env.reset(seed=0)
    cutter, leader = env.scene.special["cut_in"], env.cavs[0]
    lane = env.cfg.platoon_lane
    at = env.cfg.disturbances.cut_in.at_s
    for _ in range(int(at * 15) + 15):
        cutter.position[0] = leader.position[0] - 1.0  # held beside the leader
        cutter.speed = leader.speed
        env.step([CRUISE] * 3)
        assert not cutter.cut_in_done and cutter.target_lane_index[2] != lane
    cutter.position[0] = leader.position[0] + 40.0  # now well ahead at the platoon's speed: room to cut in
    env.step([CRUISE] * 3)
    assert cutter.cut_in_done and cutter.target_lane_index[2] == lane


@pytest.mark.parametrize("scenario", PAPER_SCENARIOS)
def test_no_cav_spawns_within_its_stopping_distance(scenario):
    """flow_oscillation seeds 3, 14, 18 spawned the leader at 25 m/s 10-15 m behind a 12 m/s HDV."""
    from world.shield import DEFAULT_SHIELD as S
    from world.shield import required_gap

    env = PlatoonEnv(scenario=scenario)
    for seed in list(range(20)):
        env.reset(seed=seed)
        ents = env.road.vehicles + env.road.objects
        for cav in env.cavs:
            ahead = [e for e in ents if e is not cav and e.lane_index[2] == cav.lane_index[2]
                     and e.position[0] > cav.position[0]]
            if not ahead:
                continue
            f = min(ahead, key=lambda e: e.position[0])
            gap = f.position[0] - cav.position[0] - (f.LENGTH + cav.LENGTH) / 2
            if f in env.cavs:
                continue  # mates brake in the same tick
            assert gap >= required_gap(cav.speed, f.speed, S.response_hdv, S.cav_brake_max, S.hdv_brake_max,
                                       S.d_min), (seed, cav.cav_index, gap, f.speed)


@pytest.mark.parametrize("disturbance", [{"accident": {"ahead_m": 80.0, "jitter_m": 40.0}},
                                         {"stalled": {"count": 3, "ahead_m": [20.0, 120.0]}}])
def test_no_standing_hazard_starts_within_the_platoons_stopping_distance(disturbance):
    """traffic_accident, falsification trial 180: an accident drawn 80 m +- 40 m ahead lay 41 m ahead of a platoon at
    27 m/s, which cannot stop in less than 51 m: a collision no controller avoids, counted at fault."""
    from world.shield import DEFAULT_SHIELD as S
    from world.shield import required_gap

    env = PlatoonEnv(scenario="traffic_accident", variant="stalled_random",
                     overrides={"platoon_speed": 30.0, "disturbances": disturbance})
    need = required_gap(30.0, 0.0, S.response_hdv, S.cav_brake_max, 1.0, S.d_min) + 5.0
    nearest = []
    for seed in range(10):
        env.reset(seed=seed)
        lead = env.cavs[0]
        nearest.append(min(o.position[0] for o in env.scene.stalled) - lead.position[0])
    assert min(nearest) >= need, (need, nearest)
    assert max(nearest) > min(nearest)  # still drawn: only the ones too near moved


def test_emergency_brake_ahead():
    env = PlatoonEnv(scenario="human_interference", variant="emergency_brake")
    env.reset(seed=0)
    braker = env.scene.special["emergency_brake"]
    assert braker.lane_index[2] == env.cfg.platoon_lane and braker.position[0] > env.cavs[0].position[0]
    at = env.cfg.disturbances.emergency_brake.at_s
    for _ in range(int(at * 15)):
        env.step([DECELERATE] * 3)
    v0 = braker.speed
    for _ in range(15):
        env.step([DECELERATE] * 3)
    assert v0 - braker.speed > 4.0


def test_flow_oscillation_has_bimodal_speeds_and_waves():
    env = PlatoonEnv(scenario="flow_oscillation", variant="waves_long", density="hard")
    env.reset(seed=0)
    v = np.array([h.speed for h in env.scene.hdvs])
    assert (v < 18).sum() > 5 and (v > 23).sum() > 5
    makers = env.scene.special["wave_makers"]
    assert len(makers) == 3
    targets = set()
    for _ in range(16 * 15):
        env.step([CRUISE] * 3)
        targets.add(makers[0].target_speed)
    assert {6.0, 27.0} <= targets


def _place(v, x, lane, speed):
    v.position = np.array([x, 4.0 * lane])
    v.heading = 0.0
    v.speed = speed
    v.lane_index = v.road.network.get_closest_lane_index(v.position, 0.0)
    v.lane = v.road.network.get_lane(v.lane_index)


def test_hdv_only_crashes_counted_apart():
    from world.metrics import ROLE_CAV

    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", density=1.0)
    env.reset(seed=0)
    hdvs = [v for v in env.road.vehicles if getattr(v, "role", None) != ROLE_CAV]
    far = max(v.position[0] for v in env.road.vehicles) + 200.0
    _place(hdvs[0], far, 0, 0.0)  # two HDVs far ahead of the platoon: one runs into the other
    _place(hdvs[1], far - 6.0, 0, 30.0)
    for _ in range(5):
        _, _, term, _, info = env.step([CRUISE] * 3)
    assert env.episode_metrics()["hdv_only_crashes"] == 1 == info["hdv_only_crashes"]
    assert not term and not env.episode_metrics()["collision"]  # not the platoon's collision
    # an HDV running into a CAV is the platoon's collision, never an HDV-only one
    env.reset(seed=0)
    hdv = next(v for v in env.road.vehicles if getattr(v, "role", None) != ROLE_CAV)
    tail = env.cavs[-1]
    _place(hdv, tail.position[0] - 6.0, tail.lane_index[2], tail.speed + 15.0)
    for _ in range(5):
        _, _, term, _, info = env.step([CRUISE] * 3)
        if term:
            break
    assert term and env.episode_metrics()["collision"] and env.episode_metrics()["hdv_only_crashes"] == 0
