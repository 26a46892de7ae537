import numpy as np
import pytest

from agents.fsm import PlatoonFSM
from agents.lqr import FormationController, LQRConfig, design, reference_gap
from world.env import CavCommand, PlatoonEnv
from world.twin import TwinScene
from world.twin_kernel import KIND_HDV


def test_lqr_gain_is_stabilizing():
    import control

    cfg = LQRConfig()
    k = design(cfg)
    a = np.array([[0.0, 1.0, -cfg.h], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0 / cfg.tau]])
    b = np.array([[0.0], [0.0], [1.0 / cfg.tau]])
    sysd = control.c2d(control.ss(a, b, np.eye(3), np.zeros((3, 1))), cfg.dt)
    eig = np.linalg.eigvals(sysd.A - sysd.B @ k)
    assert np.all(np.abs(eig) < 1.0)


@pytest.mark.parametrize("n,start_gap", [(3, 7.0), (6, 7.0), (3, 11.0)])
def test_string_stability_and_steady_state_gap(n, start_gap):
    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", n_cavs=n,
                     overrides={"density": 0.5, "platoon_gap": start_gap, "duration": 60.0})
    obs, _ = env.reset(seed=0)
    ctl = [FormationController(i) for i in range(n)]
    errs = []
    for t in range(600):
        a0 = -2.0 if 150 <= t < 165 else (2.0 if 165 <= t < 180 else 0.0)  # leader speed perturbation
        cmds = [CavCommand("accel", 4, a0)] + [CavCommand("accel", 4, ctl[i].accel(obs[i])) for i in range(1, n)]
        obs, _, term, _, _ = env.step_commands(cmds)
        assert not term
        xs = [c.position[0] for c in env.cavs]
        vs = [c.speed for c in env.cavs]
        errs.append([xs[i - 1] - xs[i] - 5.0 - reference_gap(vs[i]) for i in range(1, n)])
    e = np.abs(np.array(errs)[150:])  # the response to the perturbation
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


def test_fsm_transitions_with_dwell():
    fsm = PlatoonFSM(l_safe=50.0, enter_dwell=5, exit_dwell=1)
    clear = _scene()
    lead = clear["x"][clear.cav_rows()[0]]
    busy = _scene((lead + 30.0, 1, 1))  # an HDV 30 m ahead in the platoon's lane
    assert fsm.update(busy) == ("S2", False)
    modes = [fsm.update(clear) for _ in range(6)]
    assert [m for m, _ in modes] == ["S2"] * 4 + ["S1", "S1"]  # S1 only after 5 routine steps
    assert modes[4][1] is True and modes[5][1] is False
    assert fsm.update(busy) == ("S2", True)  # leaving S1 is immediate
    # a car in another lane far away is routine; one changing into the platoon lane nearby is not
    fsm2 = PlatoonFSM(enter_dwell=1)
    assert fsm2.routine(_scene((lead + 30.0, 0, 0)))
    assert not fsm2.routine(_scene((lead + 30.0, 0, 1)))
    assert fsm2.routine(_scene((lead + 80.0, 1, 1)))
    # platoon split over two lanes is not routine
    split = _scene()
    r = split.cav_rows()[2]
    split["lane"][r] = 0
    assert not fsm2.routine(split)


def test_fsm_run_switches_and_events():
    from bench.inprocess import run_inprocess

    r = run_inprocess("hil_static_obstruction", seed=0, policy="rule", max_steps=200)
    assert r["mode_switches"] >= 1 and r["s1_steps"] > 0


def test_leader_breakdown_dissolves_then_reforms():
    from bench.formation_report import breakdown_case

    c = breakdown_case("tricod", seed=0)
    assert not c["collision"]
    assert c["breakdown_step"] is not None and c["repositioned_step"] is not None
    # the followers may have left the leader's lane before it broke down (repositioned at the breakdown)
    assert c["restored_step"] is not None and c["restored_step"] > c["repositioned_step"] >= c["breakdown_step"]
