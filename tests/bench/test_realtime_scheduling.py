"""``--rt-priority``: every thread of every process of a run under the SCHED_RR real-time scheduler."""

import os
import threading
import time

import pytest

from bench.orchestration.launcher import RunOptions, run, validate
from bench.runtime.node_common import realtime_problem
from world.typed_config import ConfigError


def threads_policy(pid: int) -> set[tuple[int, int]]:
    """(policy, priority) of each thread of ``pid``, but Zenoh's shared-memory watchdogs (they put themselves
    under SCHED_FIFO at priority 1, with or without the bench's option)."""
    out = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            if open(f"/proc/{pid}/task/{tid}/comm").read().startswith("Watchdog"):
                continue
            out.add((os.sched_getscheduler(int(tid)), os.sched_getparam(int(tid)).sched_priority))
        except (ProcessLookupError, FileNotFoundError):  # a thread that has ended since
            pass
    return out


@pytest.mark.skipif(realtime_problem(10) is not None, reason="this host does not allow SCHED_RR (needs root)")
def test_every_thread_of_router_world_agents_and_coordinator_runs_under_sched_rr(endpoint, tmp_path):
    seen: dict[str, set] = {}

    def watch(group, _run_id):
        def sample():  # the last sample taken while the world ticked and every process was alive
            while group.procs["world"].poll() is None:
                if any(p.poll() is not None for p in group.procs.values()):
                    return
                try:
                    now = {name: threads_policy(p.pid) for name, p in group.procs.items()}
                except FileNotFoundError:  # a process exited between the check and the listing
                    return
                if (tmp_path / "work" / "world0.json").exists():
                    return
                seen.clear()
                seen.update(now)
                time.sleep(0.1)

        threading.Thread(target=sample, daemon=True).start()

    s = run(RunOptions(scenario="traffic_accident", policy="rule", max_steps=60, endpoint=endpoint, rt_priority=10,
                       workdir=str(tmp_path / "work")), on_started=watch)
    assert s["steps"] == 60 and s["collision_rate"] == 0.0
    assert set(seen) == {"router", "world", "coordinator", "agent0", "agent1", "agent2"}
    for name, policies in seen.items():
        assert policies == {(os.SCHED_RR, 10)}, (name, policies)


def test_rt_priority_outside_the_schedulers_range_is_refused_before_anything_starts():
    for bad in (-1, 100):
        with pytest.raises(ConfigError, match=f"--rt-priority {bad}: not in \\[1, 99\\]"):
            validate(RunOptions(scenario="traffic_accident", policy="rule", rt_priority=bad))
