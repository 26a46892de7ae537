"""An agent's every-tick computations in plain Python equal their numpy definitions, observation by observation."""

import numpy as np

from agents.lqr import FormationController, LQRConfig, predecessor, reference_gap
from agents.policies import CruisePolicy, RandomPolicy, RuleBasedPolicy
from bench.runtime.agent_node import AgentLogic, normalized
from world.actions import ACCELERATE, CRUISE, DECELERATE, commands_for
from world.env import PlatoonEnv
from world.observation import V_RANGE, X_RANGE, Y_RANGE_DEFAULT


def _predecessor_numpy(obs, cfg=LQRConfig()):
    """The definition: the nearest present vehicle ahead within the lane tolerance (first row of equally near)."""
    rel = np.asarray(obs[1:], dtype=float)
    dx, dy = rel[:, 1] * X_RANGE, rel[:, 2] * Y_RANGE_DEFAULT
    ahead = (rel[:, 0] > 0.5) & (dx > 0) & (np.abs(dy) < cfg.lane_tolerance)
    if not ahead.any():
        return None
    j = np.flatnonzero(ahead)[np.argmin(dx[ahead])]
    gap = dx[j] - 5.0
    return None if gap > cfg.sense_range else (gap, float(rel[j, 3] * V_RANGE), bool(rel[j, 5] > 0.5))


def _follower_lag_numpy(obs, v, cfg=LQRConfig()):
    """The definition: the nearest present platoon mate behind within the lane tolerance (first row of equally
    near), how far beyond its reference gap."""
    rel = np.asarray(obs[1:], dtype=float)
    dx, dy = rel[:, 1] * X_RANGE, rel[:, 2] * Y_RANGE_DEFAULT
    behind = (rel[:, 0] > 0.5) & (rel[:, 5] > 0.5) & (dx < 0) & (np.abs(dy) < cfg.lane_tolerance)
    if not behind.any():
        return None
    j = np.flatnonzero(behind)[np.argmax(dx[behind])]
    gap = float(-dx[j] - 5.0)
    return None if gap > cfg.sense_range else gap - reference_gap(v + float(rel[j, 3]) * V_RANGE, cfg, True)


def _driven_observations(n_steps=150):
    out = []
    for scenario, n in (("human_interference", 3), ("traffic_accident", 6), ("flow_oscillation", 3)):
        env = PlatoonEnv(scenario=scenario, n_cavs=n, density="hard")
        obs, _ = env.reset(seed=500)
        rng = np.random.default_rng(0)
        for _ in range(n_steps):
            out += [np.asarray(o, dtype=np.float32) for o in obs]
            obs, _, term, trunc, _ = env.step_commands(commands_for(rng.integers(0, 5, env.n_cavs)))
            if term or trunc:
                break
    return out


def _edge_observations(rng, n):
    """Random rows, with the vehicle ahead's gap, closing speed and the ego speed swept across the rule's
    thresholds one float32 step at a time (where float32 rounding decides)."""
    out = []
    for i in range(n):
        o = rng.uniform(-1, 1, (6, 6)).astype(np.float32)
        o[:, 0] = rng.random(6) < 0.7
        o[:, 2] = rng.choice([0.0, 0.1, -0.1, 2.0 / 12, -2.0 / 12, 0.5], 6).astype(np.float32)
        v = np.float32(rng.choice([-0.51, -0.5, -0.49, 0.0, 0.05, 0.3, 0.78125, 0.8]))
        o[0, 3] = v
        ego = (v + 1) / 2 * np.float32(160) - np.float32(80)
        thr = np.float32(6.0) + np.float32(1.2) * max(ego, np.float32(0))
        target = (thr + np.float32(5.0)) / np.float32(200.0)  # the gap at the short-gap threshold
        o[1, :4] = (1.0, np.float32(target), 0.0, np.float32(rng.choice([-0.5, 0.0, 1e-3 / 80, 1e-5, 0.01])))
        for _ in range(int(rng.integers(-3, 4))):
            o[1, 1] = np.nextafter(o[1, 1], np.float32(1 if i % 2 else -1), dtype=np.float32)
        out.append(o)
    return out


def test_rule_policy_in_python_floats_is_the_numpy_float32_definition():
    pol = RuleBasedPolicy()
    rng = np.random.default_rng(1)
    cases = _driven_observations() + _edge_observations(rng, 20000)
    actions = set()
    for o in cases:
        want = pol._probs_numpy(o)
        got = pol.probs(o)
        assert np.array_equal(got, want), o
        assert pol.probs_rows(o.tolist()) == want.tolist(), o
        actions.add(int(np.argmax(want)))
    assert {DECELERATE, CRUISE, ACCELERATE} <= actions


def test_lqr_predecessor_in_python_floats_is_the_numpy_definition():
    rng = np.random.default_rng(2)
    cases = _driven_observations() + _edge_observations(rng, 5000)
    found = 0
    for o in cases:
        want, got = _predecessor_numpy(o), predecessor(o)
        assert (got is None) == (want is None)
        if want is not None:
            found += 1
            assert got[0] == want[0] and got[1] == want[1] and got[2] == want[2], o
    assert found > 1000


class _NumpyLQR:
    """The definition of ``FormationController.accel``: u = -K x in numpy, the closing speed's root in numpy."""

    def __init__(self, ctrl: FormationController):
        self.c, self.prev_v, self.a, self.lags = ctrl, None, 0.0, 0

    def accel(self, obs):
        c, cfg = self.c, self.c.cfg
        v = (float(obs[0, 3]) + 1) / 2 * (2 * V_RANGE) - V_RANGE
        if self.prev_v is not None:
            self.a = (v - self.prev_v) / cfg.dt
        self.prev_v = v
        pred = _predecessor_numpy(obs, cfg)
        cruise = cfg.leader_gain * (cfg.v_ref - v)
        lag = _follower_lag_numpy(obs, v, cfg) if pred is None or not pred[2] else None
        if lag is not None and lag > cfg.lag_tolerance:
            self.lags += 1
            cruise = min(cruise, cfg.lead_accel_spread)
        if pred is None:
            u = cruise
        else:
            gap, dv, mate = pred
            x = np.array([gap - reference_gap(v, cfg, mate), dv, self.a])
            u = float(-((c.k if mate else c.k_traffic) @ x)[0])
            far = np.sqrt(2.0 * cfg.close_decel * max(x[0], 0.0))
            close = float(max(cfg.close_max, min(far, cfg.close_max_far)))
            u = min(u, cruise) if not mate else min(u, cfg.leader_gain * (min(v + dv + close, cfg.v_max) - v))
        return float(min(max(u, cfg.accel_limit[0]), cfg.accel_limit[1]))


def test_lqr_accel_in_python_floats_is_the_numpy_definition():
    """Observation after observation (the controller keeps its own acceleration), mates and other vehicles ahead at
    every gap: the same command to the last bit, from the array and from its rows."""
    rng = np.random.default_rng(3)
    cases = _driven_observations() + _edge_observations(rng, 5000)
    for o in cases[::7]:  # mates ahead, the gap near the reference and wide; and mates behind
        o = o.copy()
        o[1, :] = (1.0, rng.uniform(0.02, 0.4), 0.0, rng.uniform(-0.1, 0.1), 0.0, float(rng.random() < 0.6))
        cases.append(o)
        o = o.copy()
        o[1, :] = (1.0, -rng.uniform(0.02, 0.4), 0.0, rng.uniform(-0.1, 0.1), 0.0, 1.0)
        cases.append(o)
    ctrl, rows_ctrl = FormationController(1), FormationController(1)
    ref = _NumpyLQR(FormationController(1))
    kinds = set()
    for o in cases:
        want = ref.accel(o)
        assert ctrl.accel(o) == want, o
        assert rows_ctrl.accel(o.tolist()) == want, o
        pred = predecessor(o)
        kinds.add(None if pred is None else pred[2])
    assert kinds == {None, True, False} and ref.lags > 100  # a leader holding back for a mate lagging behind


def test_agent_proposal_from_rows_is_the_proposal_from_the_float32_array():
    """What an agent node proposes from a LocalObs's rows (rounded to float32 there) is what the in-process runner
    proposes from the float32 array, for every policy; the probabilities normalized as numpy does."""
    obs = _driven_observations(60)
    for policy in ("rule", "cruise", "random", "lqr", "tricod"):
        a, b = AgentLogic(1, policy, 7), AgentLogic(1, policy, 7)
        for step, o in enumerate(obs):
            rows = o.astype(float)
            if step % 3 == 0:  # a sender's float64 values, within half a float32 step: the agent sees them as float32
                rows *= 1 + 1e-8 * (-1) ** step
                assert (rows != o).any()
            rows = rows.tolist()
            pa, pb = a.propose(0, step, o), b.propose(0, step, rows)
            assert (pa.kind, pa.probs, pa.accel) == (pb.kind, pb.probs, pb.accel), (policy, step)
    for p in [RuleBasedPolicy().probs_rows([[0.0] * 6]), CruisePolicy().probs_rows(None)] + \
            [RandomPolicy(s).probs(None).tolist() for s in range(2000)]:
        arr = np.array(p)
        assert normalized(p) == (arr / arr.sum()).tolist()
