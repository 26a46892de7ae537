"""A user's policy, in a file outside the repository, in real runs: bench run in lockstep and real time, bench eval;
a plug-in that raises at every call leaves the run complete, named and counted."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

POLICY = '''
from agents.interface import ACTIONS, Policy, Projection, denormalise


class KeepRight(Policy):
    name = "keep-right"

    def probs(self, obs):
        me = denormalise(obs[0])
        p = [0.05] * len(ACTIONS)
        p[ACTIONS.index("RIGHT" if me["y"] < 7.0 else "CRUISE")] = 0.8
        return p


class Raises(Policy):
    def probs(self, obs):
        raise RuntimeError("boom")


class Greedy(Projection):
    def project(self, scene, probs):
        return probs.argmax(axis=1)


class Broken(Projection):
    def project(self, scene, probs):
        raise RuntimeError("no projection today")
'''


@pytest.fixture
def user_dir(tmp_path):
    d = tmp_path / "user"
    d.mkdir()
    (d / "mypolicies.py").write_text(POLICY)
    return d


def bench(*args, cwd, pythonpath):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(pythonpath), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600, env=env)


@pytest.mark.parametrize("mode,port", [("lockstep", 18930), ("realtime", 18931)])
def test_a_user_policy_drives_the_platoon(user_dir, tmp_path, mode, port):
    r = bench("run", "--scenario", "traffic_accident", "--policy", "mypolicies:KeepRight", "--max-steps", "40",
              "--mode", mode, "--endpoint", f"tcp/127.0.0.1:{port}", "--json", cwd=tmp_path, pythonpath=user_dir)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["steps"] == 40 and s["policy_errors"] == 0 and s["stand_ins"] == 0


@pytest.mark.parametrize("mode,port", [("lockstep", 18932), ("realtime", 18933)])
def test_a_plugin_that_raises_leaves_the_run_complete_named_and_counted(user_dir, tmp_path, mode, port):
    rec = tmp_path / "r.rrd"
    r = bench("run", "--scenario", "traffic_accident", "--policy", "mypolicies:Raises", "--max-steps", "30",
              "--mode", mode, "--endpoint", f"tcp/127.0.0.1:{port}", "--json", "--record", str(rec), cwd=tmp_path,
              pythonpath=user_dir)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["steps"] == 30 and s["collision_rate"] == 0.0
    assert s["policy_errors"] >= 30 * 3 * 0.9  # (nearly) every call of every CAV; real time may lose a tick's call
    assert "mypolicies:Raises" in s["policy_error"] and "RuntimeError: boom" in s["policy_error"]
    from dashboards.rrd_read import load_run

    assert {f"/agent/{v}/policy_error" for v in range(3)} <= load_run(rec).entities  # and in the recording


def test_bench_eval_runs_a_plugin_in_the_framework(user_dir, tmp_path):
    out = tmp_path / "ev"
    r = bench("eval", "--scenarios", "traffic_accident", "--policies", "mypolicies:KeepRight", "--seeds", "5",
              "--out", str(out), cwd=tmp_path, pythonpath=user_dir)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = json.loads((out / "eval.json").read_text())
    assert "mypolicies:KeepRight" in json.dumps(rows)
    bad = bench("eval", "--scenarios", "traffic_accident", "--policies", "mypolicies:Nope", "--seeds", "5",
                cwd=tmp_path, pythonpath=user_dir)
    assert bad.returncode != 0 and "mypolicies:Nope" in bad.stderr


@pytest.mark.parametrize("mode,port", [("lockstep", 18934), ("realtime", 18938)])
def test_a_user_projection_runs_labelled_unshielded_and_judged(user_dir, tmp_path, mode, port):
    rec = tmp_path / "p.rrd"
    r = bench("run", "--scenario", "traffic_accident", "--policy", "rule", "--projection", "mypolicies:Greedy",
              "--max-steps", "40", "--no-fsm", "--mode", mode, "--endpoint", f"tcp/127.0.0.1:{port}", "--json",
              "--record", str(rec), cwd=tmp_path, pythonpath=user_dir)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["projection"] == "user projection (unshielded): mypolicies:Greedy"
    assert s["projection_errors"] == 0 and 0 <= s["projection_unsafe"] <= 40 and s["replaced_actions"] == 0
    from dashboards.rrd_read import load_run

    assert "/__properties/projection" in load_run(rec).entities
    bad = bench("run", "--scenario", "traffic_accident", "--policy", "rule", "--projection", "mypolicies:Broken",
                "--max-steps", "30", "--no-fsm", "--mode", mode, "--endpoint", f"tcp/127.0.0.1:{port + 10}", "--json",
                cwd=tmp_path, pythonpath=user_dir)
    assert bad.returncode == 0, bad.stderr[-2000:]
    b = json.loads(bad.stdout)
    assert b["steps"] == 30 and b["collision_rate"] == 0.0
    assert b["projection_errors"] >= 30 * 0.9  # every decided tick (real time may skip a late state's decision)


def test_the_example_package_is_found_by_its_entry_points(tmp_path):
    """examples/plugin_package as pip would install it: its code and a dist-info with its entry points on the
    path (.ci/installed pip-installs it for real)."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    root = Path(__file__).resolve().parents[2] / "examples" / "plugin_package"
    site = tmp_path / "site"
    info = site / "tricod_plugin_example-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: tricod-plugin-example\nVersion: 0.1.0\n")
    eps = tomllib.loads((root / "pyproject.toml").read_text())["project"]["entry-points"]
    (info / "entry_points.txt").write_text("".join(f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in names.items())
                                                   for group, names in eps.items()))
    r = bench("run", "--scenario", "traffic_accident", "--policy", "keep-right", "--projection", "cautious",
              "--max-steps", "30", "--endpoint", "tcp/127.0.0.1:18936", "--json", cwd=tmp_path,
              pythonpath=os.pathsep.join([str(site), str(root)]))
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["policy_errors"] == 0 and s["projection"] == "user projection (unshielded): cautious"
    assert s["projection_errors"] == 0 and s["steps"] == 30


def test_a_plugin_that_hangs_ends_the_run_with_an_error_naming_it(tmp_path):
    d = tmp_path / "hang"
    d.mkdir()
    (d / "hangs.py").write_text("import time\nfrom agents.interface import Policy\n\n\nclass Hangs(Policy):\n"
                                "    n = 0\n\n    def probs(self, obs):\n        self.n += 1\n"
                                "        if self.n > 5:\n            time.sleep(3600)\n        return [1, 1, 1, 1, 1]\n")
    t0 = time.time()
    r = bench("run", "--scenario", "traffic_accident", "--policy", "hangs:Hangs", "--max-steps", "40",
              "--plugin-timeout", "2", "--endpoint", "tcp/127.0.0.1:18937", "--json", cwd=tmp_path, pythonpath=d)
    assert r.returncode == 1 and time.time() - t0 < 60  # ended, not stuck behind the hung call
    assert re.search(r"policy hangs:Hangs \(CAV \d\): probs has not returned after 2 s", r.stderr), r.stderr[-2000:]
