"""The shield's elements one by one: stopping-distance margin, emergency brake, whole-body contact,
committed lane changes; each test fails on the shield of the paper's margin (2 m bumper gap over 1 s)."""

import numpy as np
import pytest
from highway_env import utils

from world.actions import ACCELERATE, BRAKE, CRUISE, DECELERATE, LEFT, RIGHT
from world.env import CavCommand, PlatoonEnv
from agents.tricod.projection import lane_changes, project_exhaustive, project_priority, safety_mask
from world.shield import DEFAULT_SHIELD, closing_distance, required_gap
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_HDV, KIND_STATIC, _collide

S = DEFAULT_SHIELD


def stepped_closing(v_f, v_l, rho, b_f, b_l, dt=1e-4):
    """The same worst case integrated with a small step."""
    x_f = x_l = best = t = 0.0
    while v_f > 0 or v_l > 0:
        a_f = -b_f if t >= rho else 0.0
        x_f += max(v_f, 0.0) * dt
        x_l += max(v_l, 0.0) * dt
        v_f = max(v_f + a_f * dt, 0.0)
        v_l = max(v_l - b_l * dt, 0.0)
        t += dt
        best = max(best, x_f - x_l)
    return best


@pytest.mark.parametrize("v_f,v_l,rho,b_f,b_l", [
    (25, 20, 0.0, 8, 6),  # the follower brakes harder: the closest approach is before both stand
    (25, 20, 0.2, 8, 6),
    (25, 0, 0.2, 8, 6), (25, 25, 1 / 15, 8, 8), (20, 25, 0.2, 8, 6), (30, 10, 0.5, 6, 8), (12, 30, 0.2, 8, 6),
])
def test_closing_distance_is_the_worst_case_of_both_braking_profiles(v_f, v_l, rho, b_f, b_l):
    assert closing_distance(v_f, v_l, rho, b_f, b_l) == pytest.approx(stepped_closing(v_f, v_l, rho, b_f, b_l),
                                                                        abs=5e-3)
    # where the follower brakes harder, comparing only the stopping points understates the need
    stops = v_f * rho + v_f**2 / (2 * b_f) - v_l**2 / (2 * b_l)
    if (v_f, v_l, rho) == (25, 20, 0.0):
        assert closing_distance(v_f, v_l, rho, b_f, b_l) > stops + 0.4


def scene_of(rows):
    """A TwinScene of (kind, x, lane, speed, cav_index) rows on 3 lanes, 5 x 2 m cars."""
    m = len(rows)
    a = {k: np.zeros(m) for k in ("x", "y", "heading", "speed", "length", "width", "a", "b", "t_wanted", "s0",
                                   "delta", "politeness", "lc_gain", "lc_max_brake", "acc_max", "target_speed",
                                   "timer", "brake_decel", "accel0")}
    a.update({k: np.zeros(m, dtype=np.int64) for k in ("vid", "kind", "lane", "target_lane", "cav_index")})
    a.update({k: np.zeros(m, dtype=bool) for k in ("crashed", "lc_enabled")})
    for r, (kind, x, lane, v, ci) in enumerate(rows):
        a["vid"][r], a["kind"][r], a["x"][r], a["lane"][r], a["target_lane"][r] = r, kind, x, lane, lane
        a["y"][r], a["speed"][r], a["target_speed"][r], a["cav_index"][r] = 4.0 * lane, v, v, ci
        a["length"][r], a["width"][r] = 5.0, 2.0
        a["a"][r], a["b"][r], a["t_wanted"][r], a["s0"][r], a["delta"][r] = 3.0, -5.0, 1.5, 10.0, 4.0
        a["acc_max"][r], a["lc_max_brake"][r], a["politeness"][r], a["lc_gain"][r] = 6.0, 2.0, 0.3, 0.2
    return TwinScene(a, 3)


def probs(*actions):
    p = np.full((len(actions), 5), 0.02)
    for i, a in enumerate(actions):
        p[i, a] = 0.92
    return p


CAV, HDV = 1, KIND_HDV


def test_stopping_distance_margin_rejects_what_the_bumper_gap_allows():
    # 25 m/s, a stopped car 40 m ahead: after 1 s of cruising 15 m of bumper gap remain (the old margin
    # passed it), but stopping from 25 m/s at 8 m/s^2 after 0.2 s needs 44 m + d_min
    sc = scene_of([(CAV, 0.0, 1, 25.0, 0), (KIND_STATIC, 45.0, 1, 0.0, -1)])
    m, c, _, _ = sc.predict(np.array([[CRUISE]]), 15, shield=S)
    assert not c[0, 0] and m[0, 0] < 0
    gap_after_1s = 45.0 - 5.0 - 25.0
    assert gap_after_1s > 2.0  # what the 2 m bumper-gap rule accepted
    need = 25.0 * S.response_hdv + 25.0**2 / (2 * S.cav_brake_max) + S.d_min
    assert m[0, 0] == pytest.approx(gap_after_1s - need, abs=0.1)  # smallest at the end of the horizon
    res = project_priority(sc, probs(CRUISE), shield=S)
    assert res.actions[0] == BRAKE


def test_mates_keep_formation_gaps():
    # 8 m behind a platoon mate at 25 m/s is safe (it brakes in the same tick as we do, no harder than we
    # can); the margin is the gap less one tick of travel and d_min
    need_mate = required_gap(25, 25, S.response_mate, S.cav_brake_max, S.cav_brake_max, S.d_min)
    assert need_mate == pytest.approx(25 * S.response_mate + S.d_min, abs=1e-3) and need_mate < 8.0
    mate = scene_of([(CAV, 13.0, 1, 25.0, 0), (CAV, 0.0, 1, 25.0, 1)])
    m, c, _, _ = mate.predict(np.array([[CRUISE, CRUISE]]), 15, shield=S)
    assert not c.any() and m[0, 1] == pytest.approx(8.0 - need_mate, abs=0.05)


def test_emergency_brake_is_chosen_when_nothing_else_is_safe_and_the_world_executes_it():
    # a stopped car 30 m ahead, cars beside in both neighbouring lanes: no meta-action is safe
    sc = scene_of([(CAV, 0.0, 1, 25.0, 0), (KIND_STATIC, 35.0, 1, 0.0, -1),
                   (HDV, 0.0, 0, 25.0, -1), (HDV, 0.0, 2, 25.0, -1)])
    margin, collided, _, _ = sc.predict(np.arange(6)[:, None], 15, shield=S)
    assert (collided[:5, 0] | (margin[:5, 0] < 0)).all()  # every meta-action unsafe
    assert not collided[BRAKE, 0]  # the brake stops in time
    res = project_priority(sc, probs(CRUISE), shield=S)
    assert res.actions[0] == BRAKE and res.replaced[0].new == BRAKE
    # the world brakes at the CAV's limit to standstill, never backwards
    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", density=1.0)
    env.reset(seed=0)
    cav = env.cavs[0]
    speeds = [cav.speed]
    for _ in range(70):
        env.step_commands([CavCommand("brake", BRAKE)] + [CavCommand("meta", DECELERATE)] * (env.n_cavs - 1))
        speeds.append(cav.speed)
    dv = np.diff(speeds) * env.cfg.frequency
    assert dv[0] == pytest.approx(-cav.BRAKE_MAX) and min(speeds) == 0.0 and speeds[-1] == 0.0


def rect(x, y, h, length=5.0, width=2.0):
    return dict(x=x, y=y, h=h, length=length, width=width)


def collide(a, b, dt=0.0):
    x = np.array([a["x"], b["x"]])
    y = np.array([a["y"], b["y"]])
    h = np.array([a["h"], b["h"]])
    v = np.array([a.get("v", 0.0), b.get("v", 0.0)])
    return _collide(0, 1, x, y, np.cos(h), np.sin(h), v, np.array([a["length"], b["length"]]),
                    np.array([a["width"], b["width"]]), dt) > 0


def polygon(r):
    c, s = np.cos(r["h"]), np.sin(r["h"])
    pts = np.array([[-r["length"] / 2, -r["width"] / 2], [-r["length"] / 2, r["width"] / 2],
                    [r["length"] / 2, r["width"] / 2], [r["length"] / 2, -r["width"] / 2]])
    pts = pts @ np.array([[c, s], [-s, c]]) + [r["x"], r["y"]]
    return np.vstack([pts, pts[:1]])


def test_corner_contact_is_detected():
    # front-right corner of one car in the rear-left corner of the other, 1.9 m apart laterally:
    # the three circles of radius width/2 along each car do not touch (centres 3.06 m apart)
    a, b = rect(0.0, 0.0, 0.0), rect(4.9, 1.9, 0.0)
    assert np.hypot(3.9 - 1.5, 1.9) > 2.0  # circles apart
    assert collide(a, b)
    # and the test agrees with highway-env's polygon test on random pairs near contact
    rng = np.random.default_rng(0)
    for _ in range(2000):
        a = rect(0.0, 0.0, rng.uniform(-0.4, 0.4))
        b = rect(rng.uniform(-7, 7), rng.uniform(-3.5, 3.5), rng.uniform(-0.4, 0.4))
        hw, _, _ = utils.are_polygons_intersecting(polygon(a), polygon(b), np.zeros(2), np.zeros(2))
        assert collide(a, b) == hw, (a, b)


def test_contact_within_one_step_counts_as_a_crash_as_in_highway_env():
    """highway-env crashes a pair whose swept projections overlap (``will_intersect``: an impact, crashed at the
    next step) although the bodies never touch: flow_oscillation seed 77, step 331, an HDV merging at 15 m/s
    with 17 degrees of heading 0.4 m behind the rear corner of the tail passing at 28.5 m/s.  The twin's test
    must count what highway-env counts, and more only where highway-env's pre-check (the first car's speed,
    where the twin takes the faster) skips the pair."""
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.kinematics import Vehicle

    dt = 1 / 15
    hdv, tail = dict(x=659.24, y=1.09, h=0.282, v=15.11), dict(x=663.33, y=4.0, h=0.0, v=28.48)
    hdv.update(length=5.0, width=2.0)
    tail.update(length=5.0, width=2.0)
    assert not collide(hdv, tail)  # the bodies apart ...
    assert collide(hdv, tail, dt)  # ... but within one step's travel
    road = Road(RoadNetwork.straight_road_network(3))
    rng = np.random.default_rng(1)
    extra = 0
    for _ in range(3000):
        a = dict(x=0.0, y=rng.uniform(-0.5, 0.5), h=rng.uniform(-0.35, 0.35), v=rng.uniform(0, 35),
                 length=5.0, width=2.0)
        b = dict(x=rng.uniform(-9, 9), y=rng.uniform(-4, 4), h=rng.uniform(-0.35, 0.35), v=rng.uniform(0, 35),
                 length=5.0, width=2.0)
        va, vb = (Vehicle(road, [r["x"], r["y"]], r["h"], r["v"]) for r in (a, b))
        hit, will, _ = va._is_colliding(vb, dt)
        ours = collide(a, b, dt)
        if hit or will:
            assert ours, (a, b)
        elif ours:  # only where highway-env's pre-check, on a's speed alone, skipped the pair
            extra += 1
            assert np.hypot(b["x"] - a["x"], b["y"] - a["y"]) > va.diagonal + a["v"] * dt, (a, b)
    assert extra < 100


def test_a_started_lane_change_stays_committed():
    # CAV 0 half-way from lane 0 to lane 1: another RIGHT would re-target lane 2, LEFT would abort
    sc = scene_of([(CAV, 0.0, 0, 25.0, 0)])
    sc.arrays["y"][0], sc.arrays["target_lane"][0] = 2.0, 1
    assert list(lane_changes(sc, shield=S)) == [1]
    assert project_priority(sc, probs(RIGHT), shield=S).actions[0] not in (LEFT, RIGHT)  # no second change
    assert project_priority(sc, probs(LEFT), shield=S).actions[0] not in (LEFT, RIGHT)  # no abort while it is safe
    assert not safety_mask(sc, shield=S)[0, RIGHT]
    # a car ahead in the target lane that makes going on unsafe: the abort is taken
    blocked = scene_of([(CAV, 0.0, 0, 25.0, 0), (KIND_STATIC, 25.0, 1, 0.0, -1)])
    blocked.arrays["y"][0], blocked.arrays["target_lane"][0] = 1.2, 1
    assert project_priority(blocked, probs(LEFT), shield=S).actions[0] == LEFT


def test_one_lane_change_at_a_time_unless_proven_safe():
    # CAV 1, far behind, is changing lanes between two stalled cars (below its margin whatever it does);
    # CAV 0's own change into the free left lane would be safe for CAV 0, but a second change at once
    # needs every other CAV safe: refused while CAV 1 is not
    rows = [(CAV, 0.0, 1, 25.0, 0), (CAV, -60.0, 1, 25.0, 1), (KIND_STATIC, -45.0, 2, 0.0, -1),
            (KIND_STATIC, -45.0, 1, 0.0, -1)]
    sc = scene_of(rows)
    sc.arrays["y"][1], sc.arrays["target_lane"][1] = 5.0, 2
    res = project_priority(sc, probs(LEFT, CRUISE), shield=S)
    assert res.actions[0] != LEFT and not res.safe[1]
    # with CAV 1 cruising safely in its lane, nothing is under way: CAV 0 changes
    calm = project_priority(scene_of(rows[:3]), probs(LEFT, CRUISE), shield=S)
    assert calm.safe.all() and calm.actions[0] == LEFT


def test_no_cav_command_rolls_backwards():
    # at standstill, the fallback's IDM following and a commanded deceleration used to reverse the CAV
    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", density=1.0)
    env.reset(seed=0)
    for cmd in (CavCommand("brake", BRAKE), CavCommand("accel", CRUISE, -3.0), CavCommand("fallback")):
        for _ in range(75):
            env.step_commands([CavCommand("brake", BRAKE)] * (env.n_cavs - 1) + [cmd])
        assert min(c.speed for c in env.cavs) >= 0.0, cmd


def scene_with(rows):
    """A TwinScene of rows (dicts: kind, x, lane, v, ci; optional y, target_lane, heading, crashed, brake_decel)."""
    sc = scene_of([(r["kind"], r["x"], r["lane"], r["v"], r["ci"]) for r in rows])
    for k, r in enumerate(rows):
        for name in ("y", "target_lane", "heading", "crashed", "brake_decel"):
            if name in r:
                sc.arrays[name][k] = r[name]
    return sc


def margin_of(rows, action=CRUISE):
    m, c, _, _ = scene_with(rows).predict(np.array([[action]]), 1, shield=S)
    return float(m[0, 0]), bool(c[0, 0])


def test_rear_term_a_lane_change_needs_room_behind_in_the_target_lane():
    # a CAV on its way from lane 1 to lane 2 (y 5.5 m), a faster HDV 12 m behind in lane 2: if the CAV braked, the
    # HDV (0.2 s response, 6 m/s^2) could not stop in time; nothing else on the road, so that is the margin
    cav = {"kind": CAV, "x": 100.0, "lane": 1, "v": 25.0, "ci": 0, "y": 5.5, "target_lane": 2}
    close = margin_of([cav, {"kind": HDV, "x": 88.0, "lane": 2, "v": 30.0, "ci": -1, "y": 8.0}])
    assert close[0] < 0 and not close[1]
    far = margin_of([cav, {"kind": HDV, "x": 76.0, "lane": 2, "v": 25.0, "ci": -1, "y": 8.0}])  # as fast, 19 m
    assert 0 <= far[0] < 1e3  # finite: the rear vehicle is judged, and it has room
    kept = margin_of([{**cav, "y": 4.0, "target_lane": 1},  # no lane change: the lane behind is not the CAV's
                      {"kind": HDV, "x": 88.0, "lane": 2, "v": 30.0, "ci": -1, "y": 8.0}])
    assert kept[0] > 1e3


def test_lead_term_every_lane_the_body_overlaps_not_only_the_target():
    # a CAV straddling lanes 1 and 2 (y 5.5 m) heading back to lane 1; a slow HDV close ahead in lane 2 only
    cav = {"kind": CAV, "x": 100.0, "lane": 1, "v": 25.0, "ci": 0, "y": 5.5, "target_lane": 1}
    slow = {"kind": HDV, "x": 120.0, "lane": 2, "v": 10.0, "ci": -1, "y": 8.0}
    assert margin_of([cav, slow])[0] < 0
    assert margin_of([{**cav, "y": 4.0}, slow])[0] > 1e3  # in lane 1 alone: lane 2 is not its path


def test_lead_term_the_target_lane_ahead_during_a_lane_change():
    cav = {"kind": CAV, "x": 100.0, "lane": 1, "v": 25.0, "ci": 0, "y": 4.0, "target_lane": 0}
    slow = {"kind": HDV, "x": 120.0, "lane": 0, "v": 10.0, "ci": -1, "y": 0.0}
    assert margin_of([cav, slow])[0] < 0  # the lane it heads for has a slow car close ahead
    assert margin_of([{**cav, "target_lane": 1}, slow])[0] > 1e3


def test_lead_term_a_broken_vehicle_brakes_at_its_known_deceleration():
    # a broken-down member ahead decelerating at 2 m/s^2 needs less room than one that may brake at 8 (a mate's)
    from agents.tricod.twin_kernel import KIND_BROKEN

    cav = {"kind": CAV, "x": 100.0, "lane": 1, "v": 25.0, "ci": 0}
    gentle = margin_of([cav, {"kind": KIND_BROKEN, "x": 118.0, "lane": 1, "v": 20.0, "ci": -1, "brake_decel": 2.0}])
    hard = margin_of([cav, {"kind": KIND_BROKEN, "x": 118.0, "lane": 1, "v": 20.0, "ci": -1, "brake_decel": 0.0}])
    assert gentle[0] > hard[0] + 5.0  # its known 2 m/s^2 instead of a mate's 8: 13 m less needed here


def test_lead_term_an_hdv_ahead_may_brake_harder_than_the_twin_predicts():
    # an HDV 8 m/s ahead of a 16 m/s CAV, on a free road, so IDM accelerates it; the world may brake it at 6 m/s^2
    # instead (a scripted emergency brake, an aggressive driver).  The margin after one step must hold for that HDV
    # too: judged at the speed it would have after braking its hardest within the step (falsification trial 153 of
    # human_interference: a 5.85 m/s^2 brake held 5.6 s, the CAV accepted ACCELERATE on IDM's optimism and hit it)
    dt = 1 / 15

    def after_one_step(gap, action=CRUISE):
        rows = [{"kind": CAV, "x": 100.0, "lane": 1, "v": 16.0, "ci": 0},
                {"kind": HDV, "x": 105.0 + gap, "lane": 1, "v": 8.0, "ci": -1}]
        sc = scene_with(rows)
        sc.arrays["target_speed"][1] = 30.0  # IDM: accelerates, nothing ahead
        m, c, _, _ = sc.predict(np.array([[action]]), 1, shield=S)
        return float(m[0, 0]), sc

    gap = 16.0
    m, sc = after_one_step(gap)
    gap_1 = gap + (8.0 - 16.0) * dt  # positions move at the step's starting speeds
    braked = required_gap(16.0, 8.0 - S.hdv_brake_max * dt, S.response_hdv, S.cav_brake_max, S.hdv_brake_max, S.d_min)
    predicted = required_gap(16.0, 8.0 + 2.0 * dt, S.response_hdv, S.cav_brake_max, S.hdv_brake_max, S.d_min)
    assert m == pytest.approx(gap_1 - braked, abs=0.02)
    assert gap_1 - predicted > m + 0.5  # what the margin was when it judged the HDV as IDM predicted it
    # a gap that the braking HDV leaves too small after one step: neither accelerating nor cruising passes
    tight = braked - 0.3 - (8.0 - 16.0) * dt
    assert after_one_step(tight)[0] < 0 and after_one_step(tight, ACCELERATE)[0] < 0
    res = project_priority(after_one_step(tight)[1], probs(ACCELERATE), shield=S)
    assert res.actions[0] in (DECELERATE, BRAKE)


@pytest.mark.xfail(strict=True, reason="the priority search leaves a member below its margin (docs/falsification.md)")
def test_a_member_is_not_left_below_its_margin_when_braking_together_is_safe():
    # human_interference counterexamples t631 and t1496 (results/falsification/hi-tricod/): a platoon 4 m apart at
    # 13.7 m/s behind an HDV at 7.5 m/s (braking in the world; IDM in the twin), every member proposing ACCELERATE.
    # The followers (smaller time headway) are assessed first, each against the others' proposals, the leader
    # last; the two passes leave a member below its margin (in the replays the leader, whose braking options
    # collide in the twin with the mate held at ACCELERATE behind it; here the tail, held at ACCELERATE behind a
    # leader that cruises).  Braking together keeps every member at or above its margin, and the exhaustive
    # projection finds an all-safe joint.
    rows = [{"kind": CAV, "x": 100.0, "lane": 1, "v": 13.7, "ci": 0},
            {"kind": CAV, "x": 91.0, "lane": 1, "v": 13.7, "ci": 1},
            {"kind": CAV, "x": 82.0, "lane": 1, "v": 13.7, "ci": 2},
            {"kind": HDV, "x": 120.0, "lane": 1, "v": 7.5, "ci": -1}]
    sc = scene_with(rows)
    sc.arrays["target_speed"][3] = 30.0
    all_brake, _, _, _ = sc.predict(np.array([[BRAKE] * 3]), 15, shield=S)
    assert (all_brake[0] >= 0.0).all()
    assert project_exhaustive(sc, probs(ACCELERATE, ACCELERATE, ACCELERATE), shield=S).safe.all()
    res = project_priority(sc, probs(ACCELERATE, ACCELERATE, ACCELERATE), shield=S, seed=[0, 0, 0])
    assert res.safe.all(), (res.actions, res.margins)
