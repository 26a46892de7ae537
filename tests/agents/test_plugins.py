"""User policies (agents.interface / agents.plugins): found by name, built, and contained."""

import sys
from importlib import metadata

import numpy as np
import pytest

from agents import plugins
from agents.interface import ACTIONS, CRUISE_PROBS, Policy, denormalise
from agents.plugins import Guarded, PluginError, load_policy
from bench.runtime.agent_node import AgentLogic

MODULE = '''
import time

from agents.interface import ACTIONS, Policy, denormalise


class KeepRight(Policy):
    name = "keep-right"

    def reset(self, seed):
        self.seed = seed

    def probs(self, obs):
        me = denormalise(obs[0])
        p = [0.05] * len(ACTIONS)
        p[ACTIONS.index("RIGHT" if me["y"] < 7.0 else "CRUISE")] = 0.8
        return p

    def accel(self, obs):
        return -1.5


class Raises(Policy):
    def probs(self, obs):
        raise RuntimeError("boom")


class Slow(KeepRight):
    def probs(self, obs):
        time.sleep(0.08)
        return super().probs(obs)


def factory():
    return KeepRight()


NOT_A_POLICY = object()
'''


@pytest.fixture
def usermod(tmp_path, monkeypatch):
    (tmp_path / "usermod.py").write_text(MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "usermod"
    sys.modules.pop("usermod", None)


def obs(y_lane: float = 0.0) -> np.ndarray:
    o = np.zeros((10, 6), dtype=np.float32)
    o[0] = (1.0, 1.0, y_lane / 12.0, 25.0 / 80.0, 0.0, 1.0)
    return o


def test_a_plugin_is_found_by_module_and_name_or_factory(usermod):
    p = load_policy("usermod:KeepRight")
    assert p.name == "keep-right" and isinstance(p, Policy)
    assert np.argmax(p.probs(obs(0.0))) == ACTIONS.index("RIGHT")
    assert np.argmax(load_policy("usermod:factory").probs(obs(8.0))) == ACTIONS.index("CRUISE")
    assert denormalise(obs(4.0)[0])["y"] == pytest.approx(4.0)


def test_a_plugin_that_cannot_load_is_named_in_the_error(usermod):
    for spec, words in (("usermod:Nope", ["usermod:Nope", "has no 'Nope'"]),
                        ("nomodule_xyz:P", ["nomodule_xyz", "cannot import", "PYTHONPATH"]),
                        ("usermod:NOT_A_POLICY", ["usermod:NOT_A_POLICY", "probs"]),
                        ("usermod:", ["PKG.MODULE:NAME"]),
                        ("nothing_registered", ["unknown policy", "PKG.MODULE:NAME"])):
        with pytest.raises(PluginError) as exc:
            load_policy(spec)
        assert all(w in str(exc.value) for w in words), str(exc.value)


def test_an_installed_policy_may_not_take_a_builtins_name(monkeypatch, usermod):
    eps = {"rule": metadata.EntryPoint("rule", "usermod:KeepRight", plugins.GROUP),
           "mine": metadata.EntryPoint("mine", "usermod:KeepRight", plugins.GROUP)}
    monkeypatch.setattr(plugins, "registered", lambda kind="policy": eps)
    with pytest.raises(PluginError, match="rule = usermod:KeepRight"):
        load_policy("mine")
    del eps["rule"]
    assert load_policy("mine").name == "keep-right"  # by its registered name
    assert plugins.names_plugin("mine") and not plugins.names_plugin("tricod")


@pytest.mark.parametrize("out,what", [(RuntimeError("boom"), "raised RuntimeError: boom"),
                                      ([0.5, 0.5], "shape (2,)"), ([np.nan, 1, 1, 1, 1], "not finite"),
                                      ([-1, 1, 1, 1, 1], "non-negative"), ([0, 0, 0, 0, 0], "positive sum")])
def test_a_bad_answer_is_the_ticks_stand_in_counted_and_named(out, what):
    class Bad(Policy):
        def probs(self, o):
            if isinstance(out, Exception):
                raise out
            return out

    g = Guarded(Bad(), "usermod:Bad", 1)
    probs, err = g.probs(obs())
    assert probs == list(CRUISE_PROBS) and what in err and "usermod:Bad" in err and "CAV 1" in err
    g.probs(obs())
    assert g.errors == 2 and g.first_error == err


def test_good_weights_are_normalised_and_a_bad_accel_keeps_the_lqr():
    class Weights(Policy):
        def probs(self, o):
            return [1, 1, 1, 1, 4]

        def accel(self, o):
            return 42.0

    g = Guarded(Weights(), "w", 0)
    assert g.probs(obs()) == ([0.125, 0.125, 0.125, 0.125, 0.5], "")
    a, err = g.accel(obs())
    assert a is None and "42.0" in err and g.errors == 1


def test_the_agent_proposes_the_plugins_answer_and_counts_failures(usermod):
    good = AgentLogic(0, "usermod:KeepRight", seed=3)
    p = good.propose(0, 0, obs(0.0))
    assert p.error == "" and np.argmax(p.probs) == ACTIONS.index("RIGHT") and p.accel == -1.5  # its lower layer
    assert good.guard.policy.seed is not None  # reset per episode
    bad = AgentLogic(1, "usermod:Raises")
    q = bad.propose(0, 0, obs(0.0))
    assert q.probs == list(CRUISE_PROBS) and "boom" in q.error
    assert q.accel == AgentLogic(1, "cruise").propose(0, 0, obs(0.0)).accel  # the LQR's acceleration
    bad.propose(0, 1, obs(0.0))
    assert bad.stats() == {"policy_errors": 2, "policy_error": q.error, "policy_over_budget": 0}
    slow = AgentLogic(2, "usermod:Slow")
    slow.propose(0, 0, obs(0.0), dt=0.05)  # 80 ms against a 50 ms tick: counted, not cut
    assert slow.stats()["policy_over_budget"] == 1 and AgentLogic(0, "rule").stats() == {}


PROJECTIONS = '''
import numpy as np

from agents.interface import ACTIONS, BRAKE, Projection


class Greedy(Projection):
    """The most probable action of every CAV, as the unshielded identity projection."""

    def project(self, scene, probs):
        assert not scene.columns["x"].flags.writeable  # a read-only view
        return np.argmax(probs, axis=1)


class AllBrake(Projection):
    def project(self, scene, probs):
        return [BRAKE] * len(probs)


class Raises(Projection):
    def project(self, scene, probs):
        raise ValueError("no")


class Short(Projection):
    def project(self, scene, probs):
        return [0]
'''


@pytest.fixture
def projmod(tmp_path, monkeypatch):
    (tmp_path / "userproj.py").write_text(PROJECTIONS)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "userproj"
    sys.modules.pop("userproj", None)


def _decide(projection, scene, probs):
    from agents.tricod.decision import AgentProposal
    from bench.runtime.coordinator_node import make_decider
    from world.shield import DEFAULT_SHIELD

    d = make_decider(len(probs), projection, 15, 0, False, shield=DEFAULT_SHIELD)
    d.prepare(scene, 0, 0)
    props = {i: AgentProposal(kind="probs", probs=tuple(p)) for i, p in enumerate(probs)}
    return d, d.decide(scene, props, 0, 0)


def test_a_user_projection_is_driven_judged_by_the_shield_and_contained(projmod):
    from agents.tricod.twin import TwinScene
    from world.env import PlatoonEnv

    env = PlatoonEnv(scenario="traffic_accident")
    env.reset(seed=1)
    scene = TwinScene.from_env(env)
    probs = np.array([[0.1, 0.1, 0.6, 0.1, 0.1]] * env.n_cavs)  # every CAV: accelerate
    d, dec = _decide("userproj:Greedy", scene, probs)
    assert [c.action for c in dec.commands] == [2] * env.n_cavs and d.user.errors == 0
    assert d.user.label == "user projection (unshielded): userproj:Greedy"
    _, builtin = _decide("priority", scene, probs)
    d, dec = _decide("userproj:AllBrake", scene, probs)
    assert all(c.kind == "brake" for c in dec.commands)
    for bad, what in (("userproj:Raises", "raised ValueError: no"), ("userproj:Short", "not 3 action indices")):
        d, dec = _decide(bad, scene, probs)
        assert d.user.errors == 1 and [c.action for c in dec.commands] == [c.action for c in builtin.commands]
        assert any(e[0] == "projection_error" and what in e[2]["error"] for e in dec.events), dec.events
    with pytest.raises(PluginError, match="--projection userproj:Nope"):
        _decide("userproj:Nope", scene, probs)


def test_the_shield_judges_a_user_projections_joint_action_and_leaves_it_driven(projmod):
    from agents.tricod.twin import TwinScene
    from agents.tricod.twin_kernel import KIND_CAV, KIND_STATIC
    from world.actions import BRAKE, CRUISE

    # one CAV at 25 m/s, a stopped car 45 m ahead in its lane: cruising on is unsafe, the shield would brake
    a = {k: np.zeros(2) for k in ("x", "y", "heading", "speed", "length", "width", "a", "b", "t_wanted", "s0",
                                   "delta", "politeness", "lc_gain", "lc_max_brake", "acc_max", "target_speed",
                                   "timer", "brake_decel", "accel0")}
    a.update({k: np.zeros(2, dtype=np.int64) for k in ("vid", "kind", "lane", "target_lane", "cav_index")})
    a.update({k: np.zeros(2, dtype=bool) for k in ("crashed", "lc_enabled")})
    a["x"][:], a["speed"][:], a["target_speed"][:] = (0.0, 45.0), (25.0, 0.0), (25.0, 0.0)
    a["kind"][:], a["cav_index"][:], a["vid"][:] = (KIND_CAV, KIND_STATIC), (0, -1), (0, 1)
    a["lane"][:] = a["target_lane"][:] = 1
    a["y"][:], a["length"][:], a["width"][:] = 4.0, 5.0, 2.0
    a["a"][:], a["b"][:], a["t_wanted"][:], a["s0"][:], a["delta"][:], a["acc_max"][:] = 3, -5, 1.5, 10, 4, 6
    scene = TwinScene(a, 3)
    probs = np.full((1, 5), 0.02)
    probs[0, CRUISE] = 0.92
    d, dec = _decide("userproj:Greedy", scene, probs)
    assert dec.commands[0].action == CRUISE and d.user.unsafe == 1  # driven as chosen, counted unsafe
    assert any(e[0] == "projection_unsafe" for e in dec.events)
    assert _decide("priority", scene, probs)[1].commands[0].action == BRAKE  # what the shield would have done


def test_a_reset_that_raises_is_the_first_proposals_error(usermod):
    class BadReset(Policy):
        def reset(self, seed):
            raise KeyError("seed")

        def probs(self, o):
            return [1, 1, 1, 1, 1]

    logic = AgentLogic(0, "usermod:KeepRight")
    logic.guard = Guarded(BadReset(), "usermod:BadReset", 0)
    first, second = logic.propose(0, 0, obs()), logic.propose(0, 1, obs())
    assert "reset raised KeyError" in first.error and second.error == "" and first.probs == [0.2] * 5


def test_the_scenes_kinds_are_the_twin_worlds():
    from agents.interface import KINDS
    from agents.tricod import twin_kernel as K

    assert [KINDS.index(k) for k in ("hdv", "cav", "static", "broken")] == [K.KIND_HDV, K.KIND_CAV, K.KIND_STATIC,
                                                                           K.KIND_BROKEN]
