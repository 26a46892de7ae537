from pathlib import Path

import numpy as np
import pytest

from agents.tricod.fsm import PlatoonFSM
from agents.lqr import FormationController, LQRConfig, design, reference_gap
from world.env import CavCommand, PlatoonEnv
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_CAV, KIND_HDV
from world.shield import DEFAULT_SHIELD


def test_lqr_gain_is_stabilizing():
    import control

    from agents.lqr import spacing_model

    cfg = LQRConfig()
    for h in (cfg.h, cfg.h_traffic):
        a, b, _ = spacing_model(cfg, h)
        sysd = control.c2d(control.ss(a, b, np.eye(3), np.zeros((3, 1))), cfg.dt)
        assert np.all(np.abs(np.linalg.eigvals(sysd.A - sysd.B @ design(cfg, h))) < 1.0)


def test_string_stable_in_the_frequency_domain_behind_traffic():
    from agents.lqr import string_gain

    cfg = LQRConfig()
    peak, _ = string_gain(cfg, cfg.h_traffic)
    assert peak <= 1.0 + 1e-6


@pytest.mark.xfail(strict=True, reason="known: behind a mate (h = 0.2 s) the predecessor-only LQR amplifies "
                   "|Gamma| to 1.154 at 0.68 rad/s; it needs h >= 0.8 s or the mate's command fed forward")
def test_string_stable_in_the_frequency_domain_behind_a_mate():
    from agents.lqr import string_gain

    cfg = LQRConfig()
    peak, _ = string_gain(cfg, cfg.h)
    assert peak <= 1.0 + 1e-6


def formation_errors(env, obs, ctl, seconds: float = 40.0) -> np.ndarray:
    """(T, n-1) each follower's gap error [m] under its LQR while the leader brakes at 2 m/s^2 from 10 to 11 s and
    speeds up again from 11 to 12 s (no collision allowed)."""
    n, hz = env.n_cavs, env.cfg.frequency
    errs = []
    for t in range(int(round(seconds * hz))):
        s = t / hz
        a0 = -2.0 if 10 <= s < 11 else (2.0 if 11 <= s < 12 else 0.0)
        cmds = [CavCommand("accel", 4, a0)] + [CavCommand("accel", 4, ctl[i].accel(obs[i])) for i in range(1, n)]
        obs, _, term, _, _ = env.step_commands(cmds)
        assert not term
        xs = [c.position[0] for c in env.cavs]
        vs = [c.speed for c in env.cavs]
        errs.append([xs[i - 1] - xs[i] - 5.0 - reference_gap(vs[i]) for i in range(1, n)])
    return np.array(errs)


@pytest.mark.parametrize("n,start_gap", [(3, 7.0), (6, 7.0), (3, 11.0)])
def test_string_stability_and_steady_state_gap(n, start_gap):
    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", n_cavs=n,
                     overrides={"density": 0.5, "platoon_gap": start_gap, "duration": 60.0})
    obs, _ = env.reset(seed=0)
    errs = formation_errors(env, obs, [FormationController(i) for i in range(n)])  # 600 steps at 15 Hz
    e = np.abs(errs[150:])  # the response to the perturbation
    amp = e.max(axis=0)
    assert amp[0] > 0.1  # the perturbation reached the first follower
    if start_gap == 7.0:  # starting at the reference gap: only the perturbation is in the errors
        assert np.all(np.diff(amp) <= 1e-6), amp  # ... and it does not grow along the platoon
    final = np.array(errs[-1])
    assert np.all(np.abs(final) < 0.5)
    assert np.all(np.abs(np.array(errs[140])) < 0.5)  # converged from the start gap before the perturbation


def _scene(extra=None):
    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", density=1.0)
    env.reset(seed=0)
    sc = TwinScene.from_env(env)
    keep = sc["cav_index"] >= 0
    a = {k: v[keep].copy() for k, v in sc.arrays.items()}
    if extra is not None:
        x, lane, tl = extra
        for k in a:
            a[k] = np.append(a[k], a[k][-1])
        a["x"][-1], a["y"][-1], a["lane"][-1], a["target_lane"][-1] = x, lane * 4.0, lane, tl
        a["kind"][-1], a["cav_index"][-1] = KIND_HDV, -1
    return TwinScene(a, 3)


def test_fsm_synthetic_transitions():
    fsm = PlatoonFSM(enter_dwell=5, exit_dwell=1)
    clear = _scene()
    lead = clear["x"][clear.cav_rows()[0]]
    v = clear["speed"][clear.cav_rows()[0]]
    near = _scene((lead + 0.3 * v + 5.0, 1, 1))  # an HDV 0.3 s ahead in the platoon's lane, same speed
    assert fsm.threat(near) == "ahead"
    assert fsm.update(near) == ("S2", False)  # the first step: not routine, stays S2
    modes = [fsm.update(clear) for _ in range(6)]
    assert [m for m, _ in modes] == ["S2"] * 4 + ["S1", "S1"]  # S1 only after 5 routine steps
    assert fsm.update(near) == ("S2", True)  # leaving S1 is immediate
    # a car at the same speed 1.5 s ahead is ordinary traffic, not a threat (the old L_safe of 50 m said it was)
    assert PlatoonFSM().routine(_scene((lead + 1.5 * v + 5.0, 1, 1)))
    assert PlatoonFSM().threat(_scene((lead - 20.0, 0, 1))) == "cut_in"  # changing into the lane beside it
    assert PlatoonFSM().threat(_scene((lead + 10.0, 0, 1))) == "ahead"  # ... or just ahead of the leader
    assert PlatoonFSM().routine(_scene((lead + 30.0, 0, 0)))  # one in another lane
    split = _scene()
    split["lane"][split.cav_rows()[2]] = 0
    assert PlatoonFSM().threat(split) == "split"
    # hysteresis: 0.5 s ahead keeps S1 (hold 0.4 s) but does not enter it (enter 0.6 s)
    mid = _scene((lead + 0.5 * v + 5.0, 1, 1))
    assert PlatoonFSM().threat(mid) == "ahead" and PlatoonFSM().threat(mid, hold=True) == ""
    # the first step of an episode takes S1 at once when the scene is routine; a veto leaves it
    f = PlatoonFSM()
    assert f.update(clear) == ("S1", True)
    f.veto()
    assert f.mode == "S2" and [f.update(clear)[0] for _ in range(f.enter_dwell)][-2:] == ["S2", "S1"]


def _recorded():
    from agents.tricod.twin import FIELDS_B, FIELDS_F, FIELDS_I

    d = np.load(Path(__file__).parent / "data" / "fsm_scenes.npz")
    off = np.concatenate([[0], np.cumsum(d["sizes"])])
    return [TwinScene({k: d[k][off[t]:off[t + 1]].copy() for k in FIELDS_F + FIELDS_I + FIELDS_B}, int(d["n_cavs"]))
            for t in range(len(d["sizes"]))]


def _lane_empty_50m(sc):  # the first FSM's routine test: nobody within 50 m in the platoon's lane
    rows = [r for r in sc.cav_rows() if r >= 0 and sc["kind"][r] == KIND_CAV]
    x, lane = sc["x"], sc["lane"]
    o = np.ones(sc.size, bool)
    o[rows] = False
    return not (o & (x >= x[rows].min() - 50) & (x <= x[rows].max() + 50) & (lane == lane[rows[0]])).any()


def test_fsm_on_recorded_flow_oscillation_scenes():
    """flow_oscillation seed 505 (tests/agents/data/make_fsm_scenes.py): 100 steps of TriCoD in traffic."""
    scenes = _recorded()
    fsm = PlatoonFSM()
    trace = [fsm.update(sc, t) + (fsm.last_threat,) for t, sc in enumerate(scenes)]
    switches = [(t, m, why) for t, (m, sw, why) in enumerate(trace) if sw]
    # enters S1 in ordinary traffic: a vehicle within 50 m in the platoon's lane, which the old test refused
    entries = [t for t, m, _ in switches if m == "S1"]
    assert entries and all(not _lane_empty_50m(scenes[t]) for t in entries)
    # leaves it on a threat, at the step the threat appears (a car changing into the platoon's lane)
    exits = [(t, why) for t, m, why in switches if m == "S2"]
    assert exits and all(why in ("cut_in", "ahead", "behind", "intruder", "split") for _, why in exits)
    assert all(trace[t - 1][0] == "S1" and trace[t - 1][2] == "" for t, _ in exits)
    # never flaps: after leaving S1, re-entry only after enter_dwell routine steps in a row
    for t_out, _ in exits:
        back = [t for t in entries if t > t_out]
        if back:
            assert back[0] - t_out >= fsm.enter_dwell
            assert all(trace[k][2] == "" for k in range(back[0] - fsm.enter_dwell + 1, back[0] + 1))
    # S1 holds through ordinary traffic: at least half the recorded steps
    assert sum(m == "S1" for m, _, _ in trace) >= len(scenes) // 2


def test_fsm_run_switches_and_events():
    from bench.runtime.inprocess import run_inprocess

    # the obstruction is in view from the start, in the platoon's lane (S2: the members make their way round
    # it, into the free lane, which takes a lane change: ~1 s); in the free lane, or past it, formation mode
    # takes over (since commit da9754f at step 19, all members having changed lanes together; 60+ before)
    first = run_inprocess("hil_static_obstruction", seed=0, policy="rule", max_steps=10)
    assert first["mode_switches"] == 0 and first["s1_steps"] == 0
    r = run_inprocess("hil_static_obstruction", seed=0, policy="rule", max_steps=400)
    assert r["mode_switches"] >= 1 and r["s1_steps"] > 0 and r["collision_rate"] == 0.0


def test_leader_breakdown_dissolves_then_reforms():
    from bench.experiments.formation_report import breakdown_case

    c = breakdown_case("tricod", seed=0)
    assert not c["collision"]
    assert c["breakdown_step"] is not None and c["repositioned_step"] is not None
    # the followers may have left the leader's lane before it broke down (repositioned at the breakdown)
    assert c["reformed_step"] is not None and c["reformed_step"] > c["repositioned_step"] >= c["breakdown_step"]


def test_lqr_keeps_a_time_headway_behind_traffic_and_a_short_gap_behind_a_mate():
    from world.observation import V_RANGE, X_RANGE

    def obs(gap, mate):  # own speed 25 m/s; one vehicle ahead at ``gap`` (bumper), same speed
        o = np.zeros((10, 6))
        o[0] = [1, 0, 0, 2 * (25.0 + V_RANGE) / (2 * V_RANGE) - 1, 0, 1]
        o[1] = [1, (gap + 5.0) / X_RANGE, 0, 0, 0, 1.0 if mate else 0.0]
        return o

    cfg = LQRConfig()
    at_ref = reference_gap(25.0, cfg)  # 7 m: the platoon's reference gap
    assert reference_gap(25.0, cfg, mate=False) == pytest.approx(2.0 + 1.2 * 25.0)
    behind_mate = FormationController(1).accel(obs(at_ref, True))
    behind_hdv = FormationController(1).accel(obs(at_ref, False))
    assert abs(behind_mate) < 0.1 and behind_hdv < -2.0  # 7 m behind an HDV is far too close: it drops back
    # far behind an HDV it closes no faster than its cruise command allows
    far = FormationController(1).accel(obs(59.0, False))
    assert far == pytest.approx(min(cfg.leader_gain * (cfg.v_ref - 25.0), 3.0), abs=1e-9)


def test_reformation_proposes_the_way_back_and_only_when_the_lane_ahead_is_clear():
    from agents.tricod.reform import rejoin_probs
    from agents.tricod.decision import AgentProposal, Decider
    from world.actions import ACCELERATE, CRUISE, RIGHT

    split = _scene()
    rows = split.cav_rows()
    split["lane"][rows[2]] = split["target_lane"][rows[2]] = 0
    split["y"][rows[2]] = 0.0
    fsm = PlatoonFSM()
    fsm.update(split)
    assert fsm.last_threat == "split"
    p = rejoin_probs(split, fsm)
    assert p.argmax(axis=1).tolist() == [CRUISE, CRUISE, RIGHT]  # lane 0 -> the leader's lane 1
    # through the decider: the shield lets the change happen, and the tick says it reformed
    d = Decider(3, fsm=PlatoonFSM(), shield=DEFAULT_SHIELD).decide(split, {i: AgentProposal() for i in range(3)}, 0, 0)
    assert any(e[0] == "reform" for e in d.events) and d.commands[2].action == RIGHT
    # spread in one lane: the member beyond the join gap closes up
    spread = _scene()
    spread["x"][rows[2]] -= 80.0
    fsm.update(spread)
    assert fsm.last_threat == "spread" and rejoin_probs(spread, fsm).argmax(axis=1)[2] == ACCELERATE
    # the leader's lane blocked ahead (a stopped car 20 m ahead): the DRL decides, no reformation
    lead = split["x"][rows[0]]
    blocked = _scene((lead + 20.0, 1, 1))
    blocked["speed"][-1] = 0.0
    blocked["lane"][rows[2]] = blocked["target_lane"][rows[2]] = 0
    fsm.update(blocked)
    assert rejoin_probs(blocked, fsm) is None


def test_gain_cached_on_disk_bit_for_bit_and_agents_skip_python_control(tmp_path):
    import subprocess
    import sys

    from agents.lqr import _design

    cfg = LQRConfig(h=0.3)
    env = dict(__import__("os").environ, TRICOD_CACHE=str(tmp_path))
    code = ("import sys; from agents.lqr import design, LQRConfig; k = design(LQRConfig(h=0.3)); "
            "print(repr(k.tolist()), 'control' in sys.modules)")
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    again = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert first.returncode == 0 and again.returncode == 0, first.stderr + again.stderr
    k1, used1 = first.stdout.rsplit(" ", 1)
    k2, used2 = again.stdout.rsplit(" ", 1)
    assert (used1.strip(), used2.strip()) == ("True", "False")  # designed once, then read from the cache
    assert k1 == k2 == repr(_design(cfg, 0.3).tolist())  # the same gain to the last bit
    assert len(list(tmp_path.glob("lqr-*.npy"))) == 1


@pytest.mark.parametrize("hz", [10, 20])
def test_formation_keeping_holds_its_gap_at_other_rates(hz):
    """The LQR designed for the scenario's rate (LQRConfig.at_rate): from a wide start the followers reach the
    reference gap and hold it through a speed perturbation of the leader, at 10 and 20 Hz as at 15."""
    n = 3
    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", n_cavs=n,
                     overrides={"density": 0.5, "platoon_gap": 12.0, "duration": 60.0, "frequency": hz})
    obs, _ = env.reset(seed=0)
    assert env.cfg.dt == 1.0 / hz
    ctl = [FormationController(i, LQRConfig().at_rate(env.cfg.dt)) for i in range(n)]
    assert ctl[1].cfg.dt == ctl[1].cfg.tau == 1.0 / hz
    errs = np.abs(formation_errors(env, obs, ctl))
    assert np.all(errs[int(9.5 * hz)] < 0.5)  # converged from the 12 m start before the perturbation
    assert np.all(errs[int(10 * hz):].max(axis=0) < 1.5)  # held through it
    assert np.all(errs[-1] < 0.5)


@pytest.mark.parametrize("hz", [10, 20])
def test_the_platoon_does_not_collide_at_other_rates(hz):
    """TriCoD's pipeline at 10 and 20 Hz (the LQR and the shield's response times follow the rate): no collision,
    formation mode in use with its gap kept."""
    from bench.runtime.inprocess import run_inprocess

    r = run_inprocess("human_interference", seed=900, episodes=2, policy="rule", overrides={"frequency": hz})
    assert r["collision_rate"] == 0.0 and r["s1_steps"] > 0
    assert all(e["avg_headway"] < 15.0 for e in r["per_episode"]), r["per_episode"]


def test_the_shield_follows_the_rate():
    from world.shield import DEFAULT_SHIELD as s

    assert s.at_rate(1 / 15) is s and s.at_rate(1 / 20) is s  # 15 Hz as configured; faster: already conservative
    slow = s.at_rate(0.1)
    assert (slow.response_mate, slow.response_hdv) == (0.1, 0.2) and slow is s.at_rate(0.1)
    assert s.at_rate(0.25).response_hdv == 0.5 and slow.kernel_params[2] == 0.1
