"""Nothing lost: interrupted runs keep their recordings, failures surface at once, work directories are cleaned."""

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
import zipfile
from pathlib import Path

import pytest

from bench.orchestration.launcher import LaunchError, RunOptions, run
from world.typed_config import ConfigError

ROOT = Path(__file__).resolve().parents[2]
RERUN = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")


def _tmp_dirs(run_id: str) -> list[str]:
    return [d for d in os.listdir(tempfile.gettempdir()) if d.startswith(f"tricod-{run_id}")]


def _group_alive(pgid: int) -> list[str]:
    out = subprocess.run(["pgrep", "-g", str(pgid)], capture_output=True, text=True).stdout.split()
    return out


@pytest.mark.parametrize("sig, to_group, code", [(signal.SIGINT, True, 130), (signal.SIGTERM, False, 143)])
def test_interrupted_run_keeps_its_recording_and_leaves_nothing(tmp_path, endpoint, sig, to_group, code):
    """Ctrl-C (SIGINT to the foreground group, as a terminal sends it) or SIGTERM to bench run alone."""
    run_id = uuid.uuid4().hex[:8]
    rec = tmp_path / "int.rrd"
    proc = subprocess.Popen([sys.executable, "-m", "bench.cli", "run", "--scenario", "hil_leader_breakdown",
                             "--policy", "rule", "--episodes", "50", "--record", str(rec), "--endpoint", endpoint,
                             "--run-id", run_id], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    time.sleep(14.0)  # well into the second or third episode
    assert proc.poll() is None, proc.communicate()[1][-2000:]
    if to_group:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err[-2000:]
    assert f"interrupted by {signal.Signals(sig).name}" in out
    assert "episodes completed" in out and "cut short" in out
    assert rec.is_file()
    verify = subprocess.run([RERUN, "rrd", "verify", str(rec)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr[-2000:]
    assert _tmp_dirs(run_id) == []
    time.sleep(0.5)
    assert _group_alive(proc.pid) == []


def test_corrupt_checkpoint_fails_fast_naming_the_file(tmp_path, endpoint):
    bad = tmp_path / "corrupt.zip"
    bad.write_bytes(os.urandom(4096))
    t0 = time.time()
    out = subprocess.run([sys.executable, "-m", "bench.cli", "run", "--scenario", "traffic_accident",
                          "--checkpoint", str(bad), "--endpoint", endpoint], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode != 0 and time.time() - t0 < 20
    assert str(bad) in out.stderr and "not a checkpoint" in out.stderr
    foreign = tmp_path / "foreign.zip"
    with zipfile.ZipFile(foreign, "w") as z:
        z.writestr("readme.txt", "not a policy")
    with pytest.raises(ConfigError, match=f"checkpoint {foreign}: not a stable-baselines3 checkpoint"):
        run(RunOptions(scenario="traffic_accident", checkpoint=str(foreign), endpoint=endpoint))


def test_an_unexpected_exit_stops_the_run_within_two_seconds(tmp_path, endpoint, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a failed run keeps its logs in ./runs/<run_id>/
    killed, run_id = {}, uuid.uuid4().hex[:8]

    def kill_agent(group, run_id):
        time.sleep(1.0)
        killed["t"] = time.time()
        os.kill(group.procs["agent1"].pid, signal.SIGKILL)  # not through group.kill: unplanned

    with pytest.raises(LaunchError) as err:
        run(RunOptions(scenario="hil_leader_breakdown", policy="rule", episodes=20, endpoint=endpoint,
                       run_id=run_id), on_started=kill_agent)
    assert time.time() - killed["t"] < 2.0 + 5.0  # noticed within 2 s; the rest is the ordered stop
    msg = str(err.value)
    assert "agent1 exited unexpectedly with code -9" in msg
    assert f"logs: runs/{run_id}" in msg and (tmp_path / "runs" / run_id / "world.log").is_file()
    assert _tmp_dirs(run_id) == []


def test_work_directory_removed_after_success_or_kept_where_asked(tmp_path, endpoint):
    run_id = uuid.uuid4().hex[:8]
    s = run(RunOptions(scenario="hil_leader_breakdown", policy="rule", max_steps=10, endpoint=endpoint,
                       run_id=run_id))
    assert s["steps"] == 10 and s["logs"] is None and _tmp_dirs(run_id) == []
    keep = tmp_path / "work"
    s = run(RunOptions(scenario="hil_leader_breakdown", policy="rule", max_steps=10, endpoint=endpoint,
                       workdir=str(keep)))
    assert s["logs"] == str(keep) and (keep / "world.log").is_file() and (keep / "summary.json").is_file()
