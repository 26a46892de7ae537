"""The coordinator's ProposalBox: gather waits for a tick's proposals and is woken once, when they are all in."""

import threading
import time

from bench.runtime import protocol as P
from bench.runtime.coordinator_node import ProposalBox


class CountingCondition(threading.Condition):
    def __init__(self):
        super().__init__()
        self.wakes = 0

    def notify_all(self):
        self.wakes += 1
        super().notify_all()


def _prop(vid: int, step: int = 5) -> P.Proposal:
    return P.Proposal(episode=0, step=step, vid=vid, probs=[0.2] * 5)


def _gather_in_thread(box, expected: set, until_s: float = 10.0):
    out = {}
    t = threading.Thread(target=lambda: out.update(got=box.gather((0, 5), lambda: set(expected),
                                                                   time.perf_counter() + until_s)))
    t.start()
    t0 = time.time()
    while box.waiting is None and time.time() - t0 < 5:  # the gatherer is waiting
        time.sleep(0.001)
    return t, out


def test_gather_is_woken_once_when_the_ticks_proposals_are_complete():
    box = ProposalBox()
    box.cond = CountingCondition()
    t, out = _gather_in_thread(box, {0, 1, 2})
    box.put(_prop(0))
    box.put(_prop(1))
    box.put(_prop(2, step=6))  # the next tick's: does not complete this one
    box.put(_prop(1))  # a duplicate
    assert box.cond.wakes == 0 and t.is_alive()
    box.put(_prop(2))
    t.join(5)
    assert not t.is_alive() and box.cond.wakes == 1
    assert sorted(out["got"]) == [0, 1, 2] and all(p.step == 5 for p in out["got"].values())
    assert box.duplicates == 1 and (0, 6) in box.props  # the next tick's proposal kept for it


def test_gather_returns_what_came_when_an_expected_agent_is_gone():
    box = ProposalBox()
    expected = {0, 1, 2}
    t, out = _gather_in_thread(box, expected)
    box.put(_prop(0))
    box.put(_prop(2))
    time.sleep(0.05)
    assert t.is_alive()  # agent 1 still expected
    expected.discard(1)  # its liveliness token went away: the coordinator wakes the box
    box.wake()
    t.join(5)
    assert not t.is_alive() and sorted(out["got"]) == [0, 2]
