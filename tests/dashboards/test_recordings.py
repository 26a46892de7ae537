"""A real distributed run is recorded, then analysed and replayed from the .rrd alone."""

import numpy as np
import pytest

from bench.orchestration.launcher import RunOptions, run
from dashboards.analyze import analyze_run, picture
from dashboards.replay import replay
from dashboards.rrd_read import load_run


@pytest.fixture(scope="module")
def recording(tmp_path_factory, new_endpoint):
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    s = run(RunOptions(scenario="hil_leader_breakdown", variant="breakdown_early", policy="rule", episodes=2,
                       max_steps=120, record=str(path), endpoint=new_endpoint(), seed=2))
    return path, s


def test_blueprint_is_in_the_recording(recording):
    r = load_run(recording[0])
    assert r.blueprints == 1


def test_analysis_equals_live_metrics(recording):
    path, summary = recording
    rows = analyze_run(path)
    assert len(rows) == 2
    for row, live in zip(rows, summary["per_episode"]):
        assert row["matches_live"]
        for k in ("avg_speed", "avg_headway", "cohesion", "min_ttc", "max_drac"):
            assert row[k] == live[k]
        assert bool(row["collision"]) == live["collision"] and bool(row["passed"]) == live["passed"]


def test_replay_of_lockstep_recording_matches(recording):
    r = replay(recording[0])
    assert r["match"] and r["checked_steps"] == 2 * 121


def test_replay_names_first_divergence(recording, monkeypatch):
    import dashboards.replay as rp

    real = rp.load_run

    def tampered(path):
        run_ = real(path)
        t = sorted(run_.commands)[30]
        run_.commands[t] = {k: np.array(v, copy=True) for k, v in run_.commands[t].items()}
        run_.commands[t]["accel"] = run_.commands[t]["accel"] - 3.0
        run_.commands[t]["kind"] = np.ones_like(run_.commands[t]["kind"])
        return run_

    monkeypatch.setattr(rp, "load_run", tampered)
    r = rp.replay(recording[0])
    assert not r["match"] and r["episode"] == 0 and r["step"] == 31


def test_picture_png(recording, tmp_path):
    out = picture(recording[0], tmp_path / "pic.png")
    assert open(out, "rb").read()[:4] == b"\x89PNG"


def test_every_process_logs_on_the_world_timeline(recording):
    """The coordinator's events sit at the world's global ticks (not per-episode steps: with those, the
    second episode's events would land on the first episode's ticks)."""
    run = load_run(recording[0])
    starts = sorted(run.episodes)
    assert len(starts) == 2 and starts[1] > 100
    switches = [t for t, text in run.events if text.startswith("mode_switch")]
    # the first step of each episode takes S1 at once (a routine scene): one switch at each episode's first tick
    assert all(s in switches for s in starts), (starts, switches)
    assert {t for t, _ in run.events} <= set(run.steps.tolist())


def test_logging_never_blocks_its_caller_and_counts_what_it_drops(tmp_path):
    """The logging thread stalled: log calls still return at once, the full queue drops (and counts) what does not
    fit, and the recording written at close has the states queued before the stall and the drop count."""
    import threading

    from dashboards.rr_log import RunLogger
    from world.env import PlatoonEnv

    env = PlatoonEnv(scenario="traffic_accident")
    env.reset(seed=0)
    path = tmp_path / "part.rrd"
    log = RunLogger("rid", "world", "0", str(path), None, queue_size=4)
    started, release = threading.Event(), threading.Event()
    log._put(lambda: (started.set(), release.wait()))  # the logging thread busy until released
    assert started.wait(10)
    for tick in range(20):  # would hang (and time out) if a full queue blocked the caller
        log.log_world(env, tick, 0, tick)
    assert log.dropped == 20 - 4 + 1  # the first call also queued the static lanes and blueprint
    release.set()
    log.close()
    r = load_run(path)
    assert list(r.steps) == [0, 1, 2] and r.log_dropped == log.dropped


def test_the_threads_that_encode_and_write_a_recording_run_below_the_tick(tmp_path):
    """Rerun's own threads (chunk batcher, stream, file writer) are started on the logging thread, so they inherit
    its nice value: encoding and writing the recording wait for the tick's threads (a recorded run's first ticks,
    when every process's recording starts at once, are on time)."""
    import os
    import threading
    import time

    import rerun as rr

    from dashboards.rr_log import LOG_NICE, RunLogger

    log = RunLogger("rid", "world", "0", str(tmp_path / "n.rrd"), None)
    done = threading.Event()
    log._put(lambda: (log.rec.log("x", rr.Points2D(np.zeros((2, 2)))), log.rec.flush(), done.set()))
    assert done.wait(30)
    time.sleep(0.2)
    nice = {}
    for t in os.listdir("/proc/self/task"):
        stat = open(f"/proc/self/task/{t}/stat").read()
        nice[open(f"/proc/self/task/{t}/comm").read().strip()] = int(stat[stat.rindex(")") + 2:].split()[16])
    log.close()
    ours = {name: n for name, n in nice.items() if name.startswith(("ChunkBatcher", "RecordingStream", "file_writer"))}
    assert len(ours) >= 3 and set(ours.values()) == {LOG_NICE}, nice


def test_settle_waits_for_the_queued_logging_and_gives_up_at_its_timeout(tmp_path):
    """The world settles its logger before a run's first tick: what was queued is done when settle returns True."""
    import threading
    import time

    from dashboards.rr_log import RunLogger

    log = RunLogger("rid", "world", "0", str(tmp_path / "s.rrd"), None)
    done = []
    log._put(lambda: (time.sleep(0.3), done.append(1)))
    assert log.settle(5.0) and done == [1]
    release = threading.Event()
    log._put(release.wait)
    t0 = time.monotonic()
    assert not log.settle(0.2) and time.monotonic() - t0 < 2.0  # a stalled thread: no wait past the timeout
    release.set()
    assert log.settle(5.0)
    log.close()
