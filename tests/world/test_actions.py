import numpy as np
import pytest

from world.actions import (
    ACTION_NAMES,
    FROM_HIGHWAY_INDEX,
    HIGHWAY_ACTION,
    TO_HIGHWAY_INDEX,
    all_joint_actions,
    decode_joint,
    encode_joint,
)


def test_paper_order_maps_to_highway_env():
    from highway_env.envs.common.action import DiscreteMetaAction
    hw = DiscreteMetaAction.ACTIONS_ALL
    assert ACTION_NAMES == ("LEFT", "RIGHT", "ACCELERATE", "DECELERATE", "CRUISE")
    for paper, name in enumerate(HIGHWAY_ACTION):
        assert hw[TO_HIGHWAY_INDEX[paper]] == name
        assert FROM_HIGHWAY_INDEX[TO_HIGHWAY_INDEX[paper]] == paper


def test_quinary_encoding():
    assert encode_joint([1, 2, 3]) == 25 * 1 + 5 * 2 + 3
    assert decode_joint(38, 3) == (1, 2, 3)
    table = all_joint_actions(3)
    assert table.shape == (125, 3)
    for code in range(125):
        assert encode_joint(table[code]) == code
        assert tuple(table[code]) == decode_joint(code, 3)
    assert all_joint_actions(5).shape == (3125, 5)
    with pytest.raises(ValueError):
        decode_joint(125, 3)
    with pytest.raises(ValueError):
        encode_joint([5, 0, 0])
    assert np.unique(table, axis=0).shape[0] == 125
