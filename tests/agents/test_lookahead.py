"""The scene where a late command applies (agents.tricod.lookahead): pure, checked against the world itself."""

import numpy as np
import pytest

from agents.tricod.lookahead import advance, in_flight, step_scene
from agents.tricod.twin import TwinScene
from world.actions import ACCELERATE, BRAKE, CRUISE, DECELERATE, CavCommand
from world.env import PlatoonEnv
from world.shield import DEFAULT_SHIELD


@pytest.fixture(scope="module")
def env():
    e = PlatoonEnv(scenario="human_interference")
    e.reset(seed=11)
    for _ in range(20):  # traffic under way (IDM accelerations, not the spawn's)
        e.step_commands([CavCommand("meta", CRUISE)] * e.n_cavs)
    return e


def _rows_by_vid(sc: TwinScene) -> dict[int, int]:
    return {int(v): r for r, v in enumerate(sc["vid"])}


def test_one_tick_ahead_is_where_the_world_goes(env):
    import copy
    world = copy.deepcopy(env)
    scene = TwinScene.from_env(world)
    cmds = [CavCommand("meta", ACCELERATE), CavCommand("meta", DECELERATE), CavCommand("accel", CRUISE, 1.0)]
    ahead = step_scene(scene, cmds, DEFAULT_SHIELD)
    world.step_commands(cmds)
    truth = TwinScene.from_env(world)
    near = ahead.window(1.0)  # the twin's window: what the projection simulates
    at, tr = _rows_by_vid(ahead), _rows_by_vid(truth)
    vids = [int(ahead["vid"][r]) for r in near if int(ahead["vid"][r]) in tr]
    assert len(vids) >= 5
    for v in vids:
        a, t = at[v], tr[v]
        moved = abs(truth["x"][t] - scene["x"][a])
        assert abs(ahead["x"][a] - truth["x"][t]) < 0.05 + 0.02 * moved, v  # the twin's model of one tick
        assert abs(ahead["speed"][a] - truth["speed"][t]) < 0.1, v
        assert ahead["lane"][a] == truth["lane"][t], v
    rows, truth_rows = ahead.cav_rows(), truth.cav_rows()
    # the platoon's own in-flight commands are in the scene: the new targets, as the world set them
    assert ahead["target_speed"][rows[0]] == truth["target_speed"][truth_rows[0]] > scene["target_speed"][rows[0]]
    assert ahead["target_speed"][rows[1]] == truth["target_speed"][truth_rows[1]] < scene["target_speed"][rows[1]]
    assert ahead["speed"][rows[2]] == pytest.approx(scene["speed"][rows[2]] + 1.0 * scene.dt, abs=1e-6)


def test_each_in_flight_command_is_applied_once_in_its_own_tick(env):
    scene = TwinScene.from_env(env)
    lead = scene.cav_rows()[0]
    first = advance(scene, [[CavCommand("meta", DECELERATE)] * 3, [CavCommand("meta", CRUISE)] * 3], DEFAULT_SHIELD)
    last = advance(scene, [[CavCommand("meta", CRUISE)] * 3, [CavCommand("meta", DECELERATE)] * 3], DEFAULT_SHIELD)
    assert first["target_speed"][lead] == last["target_speed"][lead] < scene["target_speed"][lead]
    assert first["speed"][lead] < last["speed"][lead]  # decelerating from the first tick: slower two ticks on
    missing = advance(scene, [None, None], DEFAULT_SHIELD)  # a command never sent: held (targets kept)
    assert missing["target_speed"][lead] == scene["target_speed"][lead]
    braked = advance(scene, [[CavCommand("brake", BRAKE)] * 3] * 3, DEFAULT_SHIELD)
    v0 = scene["speed"][lead]
    assert braked["speed"][lead] == pytest.approx(max(v0 - 3 * scene.dt * DEFAULT_SHIELD.cav_brake_max, 0.0), abs=0.05)


def test_the_scene_is_advanced_by_as_many_ticks_as_commands_and_left_alone(env):
    scene = TwinScene.from_env(env)
    x0 = scene["x"].copy()
    three = advance(scene, [None] * 3, DEFAULT_SHIELD)
    np.testing.assert_array_equal(scene["x"], x0)  # a snapshot: not changed
    moving = scene["speed"] > 1.0
    dx = three["x"][moving] - x0[moving]
    np.testing.assert_allclose(dx, 3 * scene.dt * scene["speed"][moving], rtol=0.1, atol=0.05)
    assert advance(scene, [], DEFAULT_SHIELD) is scene


def test_the_commands_in_flight_are_those_sent_for_the_steps_before_the_state():
    a, b = [CavCommand("meta", ACCELERATE)], [CavCommand("meta", DECELERATE)]
    sent = {2: [CavCommand("meta", CRUISE)], 3: a, 4: b}
    assert in_flight(sent, 5, 2) == [a, b]
    assert in_flight(sent, 6, 3) == [a, b, None]  # step 5's was never sent (a state skipped): held
    assert in_flight(sent, 5, 0) == []
