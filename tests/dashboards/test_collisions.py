"""bench analyze --collisions explains a recorded collision: the partner, the attribution and why, and how the
world executed the commands in the seconds before."""

import subprocess
import sys

from bench.orchestration.launcher import RunOptions, run
from dashboards.collisions import collision_reports, format_reports
from dashboards.rrd_read import load_run


def test_a_recorded_collision_is_explained(tmp_path, new_endpoint):
    path = tmp_path / "crash.rrd"  # the unshielded actor on this seed changes lanes into an HDV at 4.3 s
    s = run(RunOptions(scenario="traffic_accident", seed=100003, policy="tricod", projection="identity",
                       max_steps=70, record=str(path), endpoint=new_endpoint()))
    assert s["per_episode"][0]["collision"]
    (r,) = [x for x in collision_reports(load_run(path)) if x["member"] == 1]
    assert (r["episode"], r["seed"], r["partner"], r["at_fault"]) == (0, 100003, "an HDV", True)
    assert r["reason"] == "changed lanes into a vehicle" and abs(r["dy"]) < 4.0
    assert r["executed"] == {"fresh": 30} and r["max_plan_offset"] == 0  # lockstep: every tick its own command
    out = subprocess.run([sys.executable, "-m", "bench.cli", "analyze", str(path), "--collisions"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "member 1" in out.stdout and "changed lanes into a vehicle" in out.stdout
    assert format_reports([]) == "no collision"
