import copy
from pathlib import Path

import numpy as np
import pytest

from agents.tricod import projection
from world.actions import ACCELERATE, BRAKE, CRUISE, DECELERATE, LEFT, RIGHT
from world.env import PlatoonEnv, commands_for
from agents.tricod.projection import (
    joint_is_safe,
    prepare_priority,
    priority_order,
    project_exhaustive,
    project_priority,
    safe_joint_exists,
    safety_mask,
    safety_priority,
)
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_BROKEN, KIND_CAV, KIND_HDV
from world.shield import DEFAULT_SHIELD


def empty_scene(speed=25.0):
    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", density=1.0)
    env.reset(seed=0)
    sc = TwinScene.from_env(env)
    keep = sc["cav_index"] >= 0
    return env, TwinScene({k: v[keep].copy() for k, v in sc.arrays.items()}, 3)


def add_hdv(sc: TwinScene, x, lane, speed):
    a = {k: np.append(v, v[-1]) for k, v in sc.arrays.items()}
    r = len(a["x"]) - 1
    a.update
    for k, val in dict(x=x, y=lane * 4.0, heading=0.0, speed=speed, lane=lane, target_lane=lane, kind=KIND_HDV,
                       cav_index=-1, target_speed=speed, a=3.0, b=-5.0, t_wanted=1.5, s0=10.0, delta=4.0,
                       politeness=0.3, lc_gain=0.2, lc_max_brake=2.0, acc_max=6.0, timer=0.0, lc_enabled=False,
                       crashed=False).items():
        a[k][r] = val
    return TwinScene(a, 3)


def probs_for(actions):
    p = np.full((len(actions), 5), 0.05)
    for i, a in enumerate(actions):
        p[i, a] = 0.8
    return p


def test_safe_action_passes_untouched():
    _, sc = empty_scene()
    res = project_priority(sc, probs_for([CRUISE] * 3), shield=DEFAULT_SHIELD)
    assert res.replaced == [] and list(res.actions) == [CRUISE] * 3


def test_lane_change_into_occupied_gap_is_replaced():
    _, sc = empty_scene()
    lead_x = sc["x"][sc.cav_rows()[0]]
    sc = add_hdv(sc, lead_x, 0, 25.0)  # a car right beside the leader in the left lane
    res = project_priority(sc, probs_for([LEFT, CRUISE, CRUISE]), shield=DEFAULT_SHIELD)
    assert [r.cav for r in res.replaced] == [0]
    assert res.actions[0] != LEFT
    assert res.replaced[0].old == LEFT and res.replaced[0].new_margin > res.replaced[0].old_margin


def test_hard_braking_leader_ahead_triggers_replacement():
    _, sc = empty_scene()
    lead_x = sc["x"][sc.cav_rows()[0]]
    sc = add_hdv(sc, lead_x + 16.0, 1, 0.0)  # stopped car 11 m ahead of the leader's bumper
    res = project_priority(sc, probs_for([CRUISE] * 3), shield=DEFAULT_SHIELD)
    assert 0 in [r.cav for r in res.replaced]
    assert res.actions[0] in (DECELERATE, LEFT, RIGHT)


def test_priority_order_is_minus_log_headway_over_speed():
    _, sc = empty_scene()
    sc = add_hdv(sc, sc["x"][sc.cav_rows()[0]] + 40.0, 1, 25.0)
    p = safety_priority(sc)
    hw = [min(max(sc.headway(r), 0.1), 500.0) for r in sc.cav_rows()]
    v = [sc["speed"][r] for r in sc.cav_rows()]
    assert p == pytest.approx(-np.log(np.array(hw) / np.array(v)))
    res = project_priority(sc, probs_for([CRUISE] * 3), rng=np.random.default_rng(0), shield=DEFAULT_SHIELD)
    assert res.order == list(np.argsort(-p, kind="stable"))


def test_exhaustive_finds_a_safe_joint_and_priority_misses_are_counted():
    env = PlatoonEnv(scenario="traffic_accident", variant="block_left_two", density="hard")
    found = misses = scenes = 0
    for seed in range(2):
        env.reset(seed=seed)
        for t in range(150):
            sc = TwinScene.from_env(env)
            if t % 10 == 0 and safe_joint_exists(sc, shield=DEFAULT_SHIELD):
                scenes += 1
                ex = project_exhaustive(sc, probs_for([CRUISE] * 3), shield=DEFAULT_SHIELD)
                found += joint_is_safe(sc, ex.actions, shield=DEFAULT_SHIELD)
                pr = project_priority(sc, probs_for([CRUISE] * 3), shield=DEFAULT_SHIELD)
                misses += not joint_is_safe(sc, pr.actions, shield=DEFAULT_SHIELD)
            res = project_priority(sc, probs_for([CRUISE] * 3), shield=DEFAULT_SHIELD)
            env.step_commands(commands_for(res.actions))
    assert scenes > 5 and found == scenes  # exhaustive always finds one where one exists
    print(f"priority mode missed a safe joint action in {misses} of {scenes} scenes")
    assert misses <= scenes // 10  # measured 1 of 30 with the shield's margin (docs/twin.md)


def test_safety_mask_blocks_unsafe_actions_only():
    _, sc = empty_scene()
    sc = add_hdv(sc, sc["x"][sc.cav_rows()[0]], 0, 25.0)
    mask = safety_mask(sc, shield=DEFAULT_SHIELD)
    assert not mask[0, LEFT] and mask[0, CRUISE]
    assert mask[1].sum() >= 3 and mask.any(axis=1).all()


@pytest.mark.parametrize("action", [LEFT, RIGHT, ACCELERATE, DECELERATE, CRUISE])
def test_fidelity_against_highway_env(action):
    """The twin's 15-step prediction of a meta-action (applied at the first step, its targets held after,
    as highway-env does) against highway-env stepping the same scene: position and speed error."""
    errs_p, errs_v = [], []
    for sc_name, seed in (("human_interference", 0), ("flow_oscillation", 1), ("traffic_accident", 2)):
        env = PlatoonEnv(scenario=sc_name, density="medium")
        env.reset(seed=seed)
        for _ in range(20):
            env.step([CRUISE] * 3)
        twin = TwinScene.from_env(env)
        _, _, traj, rows = twin.predict(np.array([[action] * 3]), 15, record=True, shield=DEFAULT_SHIELD)
        ref = copy.deepcopy(env)
        for k in range(15):
            ref.step([action if k == 0 else CRUISE] * 3)
            ents = ref.road.vehicles + ref.road.objects
            errs_p += [np.linalg.norm(ents[r].position - traj[0, k, r_i, :2]) for r_i, r in enumerate(rows)]
            errs_v += [abs(ents[r].speed - traj[0, k, r_i, 2]) for r_i, r in enumerate(rows)]
    e, ev = np.array(errs_p), np.array(errs_v)
    print(f"position error median {np.median(e):.4f} m p90 {np.percentile(e, 90):.4f} m; "
          f"speed error median {np.median(ev):.4f} m/s p90 {np.percentile(ev, 90):.4f} m/s over {len(e)} samples")
    assert np.median(e) < 0.05 and np.percentile(e, 90) < 0.5, (np.median(e), np.percentile(e, 90))
    assert np.median(ev) < 0.05 and np.percentile(ev, 90) < 0.5, (np.median(ev), np.percentile(ev, 90))


def test_steering_saturation_matches_highway_env():
    """A slow CAV told to change lanes steers at full lock: the twin must saturate where highway-env does."""
    env, sc = empty_scene()
    keep = sc["cav_index"] == 0  # the leader alone on the road
    sc = TwinScene({k: v[keep].copy() for k, v in sc.arrays.items()}, 3)
    sc.arrays["speed"][0] = 11.0  # sin(slip) = 0.74 at the first step: beyond pi/3 of steering, below the old 0.85 cut
    veh = env.cavs[0]
    veh.speed = 11.0
    _, _, traj, _ = sc.predict(np.array([[LEFT]]), 10, record=True, shield=DEFAULT_SHIELD)
    veh.act("LANE_LEFT")
    ys, steer = [], []
    for _ in range(10):
        veh.act()
        steer.append(abs(veh.action["steering"]))
        veh.step(1 / 15)
        ys.append(veh.position[1])
    assert max(steer) >= np.pi / 3 - 1e-9  # the case saturates in highway-env
    assert np.allclose(traj[0, :, 0, 1], ys, atol=1e-6), traj[0, :, 0, 1] - np.array(ys)


def test_second_pass_finds_the_safe_action_an_early_cav_missed():
    # human_interference seed 4, step 418 of the shipped TriCoD policy: CAV 1 (assessed first) had
    # no safe action against CAV 2's proposal (a lane change behind it); CAV 2's replacement
    # then made CAV 1's DECELERATE safe, which a single pass never looked at again.  (The strict shield
    # finds the scene past saving by its stopping-distance margin and brakes every CAV: still no
    # collision, and CAV 1 no longer accelerates.)
    d = np.load(Path(__file__).parent / "data" / "priority_second_pass.npz")
    scene = TwinScene.from_arrays({k: d[k] for k in d.files}, int(d["n_lanes"]), float(d["speed_limit"]),
                                  float(d["dt"]))
    res = project_priority(scene, d["probs"], 15, shield=DEFAULT_SHIELD)
    assert res.order[0] == 1 and d["probs"][1].argmax() == ACCELERATE
    assert res.actions[1] in (DECELERATE, BRAKE)
    _, collided, _, _ = scene.predict(res.actions[None, :], 15, shield=DEFAULT_SHIELD)
    assert not collided.any()
    assert {r.cav for r in res.replaced} >= {1, 2}


def test_lazy_priority_projection_chooses_as_if_every_option_were_simulated():
    """Over scenes with lane changes under way and proposals that are often unsafe (random probabilities),
    the lazy projection returns the full one's joint action, margins and replacements, simulating less."""
    rng = np.random.default_rng(3)
    counts = {True: 0, False: 0}
    for scenario, n_cavs in (("traffic_accident", 3), ("flow_oscillation", 5)):
        env = PlatoonEnv(scenario=scenario, density="hard", n_cavs=n_cavs)
        env.reset(seed=11)
        for step in range(60):
            scene = TwinScene.from_env(env)
            alpha = ([1.0] * 5, [3, 3, 0.3, 0.3, 0.3], [0.1, 0.1, 0.1, 0.1, 3])[step % 3]  # any / lateral / cruise
            probs = rng.dirichlet(alpha, size=n_cavs)
            out = {}
            for lazy in (True, False):
                out[lazy] = project_priority(scene, probs, rng=np.random.default_rng(step), lazy=lazy,
                                             shield=DEFAULT_SHIELD)
                counts[lazy] += out[lazy].candidates
            a, b = out[True], out[False]
            assert a.actions.tolist() == b.actions.tolist() and a.order == b.order
            assert np.array_equal(a.margins, b.margins) and np.array_equal(a.safe, b.safe)
            assert [vars(r) for r in a.replaced] == [vars(r) for r in b.replaced]
            # each joint simulated once, but right
            margin, collided, _, _ = scene.predict(a.actions[None, :], shield=DEFAULT_SHIELD)
            assert np.array_equal(a.margins, np.where(collided[0], -1.0, margin[0]))
            env.step_commands(commands_for(a.actions))  # the shield's choices: lane changes get under way
    assert counts[True] < counts[False]


def test_ahead_row_is_the_nearest_entity_ahead_in_the_lane_first_row_of_level_ones():
    rng = np.random.default_rng(0)
    env = PlatoonEnv(scenario="traffic_accident", density="hard")
    env.reset(seed=3)
    base = TwinScene.from_env(env)
    for t in range(60):
        a = {k: v.copy() for k, v in base.arrays.items()}
        m = len(a["x"])
        a["x"] = rng.integers(0, 6, m).astype(float) if t % 2 else rng.uniform(0, 100, m)  # many level rows
        a["lane"] = rng.integers(0, 3, m)
        sc = TwinScene(a, n_lanes=3)
        for r in range(m):
            ahead = np.flatnonzero((a["lane"] == a["lane"][r]) & (a["x"] > a["x"][r]))
            want = int(ahead[np.argmin(a["x"][ahead])]) if len(ahead) else -1
            assert sc.ahead_row(r) == want


def _scrambled_scenes(n: int, seed: int = 0):
    """Scenes of the hard traffic_accident world with positions and lanes redrawn: many level rows, CAVs
    inside and outside any window, some gone (cav_index -1) or broken."""
    rng = np.random.default_rng(seed)
    env = PlatoonEnv(scenario="traffic_accident", density="hard", n_cavs=6)
    env.reset(seed=3)
    base = TwinScene.from_env(env)
    for t in range(n):
        a = {k: v.copy() for k, v in base.arrays.items()}
        m = len(a["x"])
        a["x"] = rng.integers(0, 8, m) * 10.0 if t % 2 else rng.uniform(-50, 300, m)
        a["lane"] = rng.integers(0, 3, m)
        a["target_lane"] = np.clip(a["lane"] + rng.integers(-1, 2, m), 0, 2)
        a["speed"] = rng.uniform(0, 32, m)
        a["target_speed"] = rng.uniform(0, 30, m)
        cav = np.flatnonzero(a["cav_index"] >= 0)
        if t % 3 == 0:  # a CAV gone, another broken
            a["cav_index"][cav[1]] = -1
            a["kind"][cav[2]] = KIND_BROKEN
        yield TwinScene(a, n_lanes=3)


def test_window_is_every_row_from_behind_the_tail_to_ahead_of_the_leader():
    from agents.tricod.twin import WINDOW_AHEAD, WINDOW_BEHIND, WINDOW_SPEED

    for t, sc in enumerate(_scrambled_scenes(40, seed=3)):
        h = (0.5, 1.0, 2.0)[t % 3]
        x = sc["x"]
        cav = [r for r in range(sc.size) if sc["cav_index"][r] >= 0]
        lo, hi = min(x[cav]) - (WINDOW_BEHIND + WINDOW_SPEED * h), max(x[cav]) + (WINDOW_AHEAD + WINDOW_SPEED * h)
        got = sc.window(h)
        assert got.dtype == np.int64 and got.tolist() == [r for r in range(sc.size) if lo <= x[r] <= hi]
        edge = {k: v.copy() for k, v in sc.arrays.items()}  # rows exactly on either bound are inside
        edge["x"][[r for r in range(sc.size) if r not in cav][:2]] = lo, hi
        assert set(TwinScene(edge, n_lanes=3).window(h).tolist()) >= set(np.flatnonzero(np.isin(edge["x"], (lo, hi))))
    gone = {k: v.copy() for k, v in sc.arrays.items()}
    gone["cav_index"][:] = -1
    with pytest.raises(ValueError, match="CAV"):
        TwinScene(gone, n_lanes=3).window(1.0)


def test_ghosts_are_each_lanes_nearest_entity_beyond_the_window():
    rng = np.random.default_rng(1)
    for sc in _scrambled_scenes(40):
        rows = np.flatnonzero(rng.random(sc.size) < 0.5)
        x, lane = sc["x"], sc["lane"]
        hi = x[rows].max() if len(rows) else -np.inf
        want = []
        for ln in range(3):  # the definition, lane by lane: of equally near ones the first row
            beyond = [r for r in range(sc.size) if lane[r] == ln and r not in set(rows) and x[r] > hi]
            if beyond:
                want.append(min(beyond, key=lambda r: (x[r], r)))
        got = sc.ghosts(rows)
        assert got.dtype == np.int64 and got.tolist() == sorted(want)


def test_cav_targets_retarget_lane_or_speed_per_action_for_the_steerable_cavs_in_the_rows():
    from agents.tricod.twin import CAV_SPEEDS

    rng = np.random.default_rng(2)
    for sc in _scrambled_scenes(40, seed=5):
        rows = np.flatnonzero(rng.random(sc.size) < 0.6)
        ks, cols, lanes, speeds = sc._cav_targets(rows)
        want_k = [k for k, r in enumerate(sc.cav_rows()) if r >= 0 and sc["kind"][r] == KIND_CAV and r in set(rows)]
        assert ks.tolist() == want_k and lanes.shape == speeds.shape == (len(want_k), 6)
        for i, k in enumerate(want_k):
            r = sc.cav_rows()[k]
            assert rows[cols[i]] == r
            lane, v_idx = sc["target_lane"][r], int(np.clip(np.round(sc["speed"][r] / 30.0 * 6), 0, 6))
            assert lanes[i, LEFT] == max(lane - 1, 0) and lanes[i, RIGHT] == min(lane + 1, 2)
            assert lanes[i, CRUISE] == lanes[i, ACCELERATE] == lanes[i, DECELERATE] == lanes[i, BRAKE] == lane
            assert speeds[i, ACCELERATE] == CAV_SPEEDS[min(v_idx + 1, 6)]
            assert speeds[i, DECELERATE] == CAV_SPEEDS[max(v_idx - 1, 0)]
            assert speeds[i, CRUISE] == speeds[i, LEFT] == speeds[i, BRAKE] == sc["target_speed"][r]


def test_priority_order_with_a_seed_is_the_order_drawn_with_its_noise_ties_included():
    """The noise is drawn only where it can change the order; the order is the one it would give."""
    seen_tie, tie_orders = 0, set()
    for t, sc in enumerate(_scrambled_scenes(60, seed=9)):
        if t % 2:  # two CAVs exactly level in headway and speed: only the noise orders them
            a = {k: v.copy() for k, v in sc.arrays.items()}
            r0, r1 = TwinScene(a, 3).cav_rows()[[0, 3]]
            a["x"][r1], a["lane"][r1], a["speed"][r1] = a["x"][r0] + 500.0, 2, a["speed"][r0]
            a["x"][r0], a["lane"][r0] = a["x"][r0] + 500.0 - 1e-9, 0  # ahead of every other row: headway capped
            a["x"][r1] = a["x"][r0]
            sc = TwinScene(a, 3)
            seen_tie += 1
        active = np.ones(sc.n_cavs, bool)
        for s in range(4):
            drawn = np.argsort(-safety_priority(sc, np.random.default_rng([s, 0, t])), kind="stable")
            got = priority_order(sc, active, seed=[s, 0, t])
            assert got == [int(k) for k in drawn]
            if t % 2:
                tie_orders.add(got.index(0) < got.index(3))
    assert seen_tie == 30 and tie_orders == {True, False}  # the level pair is ordered by the noise, both ways


def test_prepare_priority_leaves_the_projection_nothing_of_the_scene_to_compute(monkeypatch):
    """After ``prepare_priority`` (the coordinator's, before the proposals come) the projection neither selects
    rows, nor finds lane changes, nor computes or draws priorities: it chooses what it chooses without it."""
    rng = np.random.default_rng(5)
    scenes = list(_scrambled_scenes(24, seed=11))
    probs = [rng.dirichlet(np.ones(5), sc.n_cavs) for sc in scenes]
    want = [project_priority(TwinScene({k: v.copy() for k, v in sc.arrays.items()}, n_lanes=3), p, seed=[2, 0, t],
                             shield=DEFAULT_SHIELD)
            for t, (sc, p) in enumerate(zip(scenes, probs))]
    for t, sc in enumerate(scenes):
        prepare_priority(sc, 15, seed=[2, 0, t], shield=DEFAULT_SHIELD)

    def computed_again(*_a, **_k):
        raise AssertionError("computed after prepare_priority")

    for name in ("_lane_changes", "_seeded_priorities", "safety_priority"):
        monkeypatch.setattr(projection, name, computed_again)
    monkeypatch.setattr(TwinScene, "window", computed_again)
    monkeypatch.setattr(np.random, "default_rng", computed_again)
    for t, (sc, p, w) in enumerate(zip(scenes, probs, want)):
        got = project_priority(sc, p, seed=[2, 0, t], shield=DEFAULT_SHIELD)
        assert got.actions.tolist() == w.actions.tolist() and got.order == w.order
        assert [(r.cav, r.new, r.new_margin) for r in got.replaced] == [(r.cav, r.new, r.new_margin) for r in w.replaced]


def test_the_compiled_modules_copies_of_the_action_and_kind_numbers_are_the_originals():
    """numba's cache is keyed on a kernel's own file, so its modules keep their own copies of these numbers."""
    from agents.tricod import scene_kernel, twin_kernel
    from world import actions

    assert (scene_kernel.LEFT, scene_kernel.RIGHT, scene_kernel.ACCELERATE, scene_kernel.DECELERATE,
            scene_kernel.SHIELD_ACTIONS) == (actions.LEFT, actions.RIGHT, actions.ACCELERATE, actions.DECELERATE,
                                             actions.SHIELD_ACTIONS)
    assert (twin_kernel.LEFT_A, twin_kernel.RIGHT_A, twin_kernel.BRAKE_A, twin_kernel.N_OPTS) == \
        (actions.LEFT, actions.RIGHT, actions.BRAKE, actions.SHIELD_ACTIONS)
    assert scene_kernel.KIND_CAV == twin_kernel.KIND_CAV
