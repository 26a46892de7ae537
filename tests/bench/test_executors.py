"""--executor ray gives what the process pool gives: bench eval byte for byte, training sweeps parameter for parameter."""

import subprocess
import sys

import numpy as np
import pytest

from bench.experiments.evaluate import parse_seeds
from bench.orchestration.executors import run_tasks

ray = pytest.importorskip("ray")


def _run(argv, cwd):
    out = subprocess.run([sys.executable, "-m", "bench.cli", *argv], capture_output=True, text=True, cwd=cwd,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return out


def test_run_tasks_on_both_executors():
    tasks = ["0-2", "5", "7,9"]  # parse_seeds: a function the workers import from the bench
    want = [[0, 1, 2], [5], [7, 9]]
    assert sorted(run_tasks(parse_seeds, tasks, 2, "process")) == want
    assert sorted(run_tasks(parse_seeds, tasks, 2, "ray")) == want  # a local Ray of 2 CPUs, shut down after
    assert not ray.is_initialized()
    with pytest.raises(ValueError, match="--executor 'dask'"):
        list(run_tasks(parse_seeds, tasks, 1, "dask"))


def test_bench_eval_writes_the_same_eval_json_with_ray(tmp_path):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    argv = ["eval", "--scenarios", "human_interference", "--policies", "suplc,ppo",
            "--episodes", "3", "--seed", "7", "--workers", "2"]
    _run(argv + ["--out", str(tmp_path / "pool")], root)
    _run(argv + ["--out", str(tmp_path / "ray"), "--executor", "ray"], root)
    for name in ("eval.json", "eval.csv", "eval.md"):
        assert (tmp_path / "pool" / name).read_bytes() == (tmp_path / "ray" / name).read_bytes(), name


def test_a_plugin_policy_is_evaluated_on_ray_workers_as_in_the_pool(tmp_path):
    import os

    (tmp_path / "raymod.py").write_text("from agents.interface import Policy\n\n\nclass Slow(Policy):\n"
                                        "    def probs(self, obs):\n        return [1, 1, 1, 5, 2]\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    argv = [sys.executable, "-m", "bench.cli", "eval", "--scenarios", "traffic_accident", "--policies",
            "raymod:Slow", "--seeds", "3", "--workers", "1"]
    for ex in ("process", "ray"):
        r = subprocess.run(argv + ["--executor", ex, "--out", str(tmp_path / ex)], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "process" / "eval.json").read_bytes() == (tmp_path / "ray" / "eval.json").read_bytes()


def test_training_sweep_is_the_same_on_ray(tmp_path):
    from pathlib import Path

    from stable_baselines3 import PPO

    root = Path(__file__).resolve().parents[2]
    argv = ["train", "--algo", "ppo", "--scenario", "human_interference", "--steps", "256", "--seeds", "0,1"]
    _run(argv + ["--out", str(tmp_path / "pool")], root)
    _run(argv + ["--out", str(tmp_path / "ray"), "--executor", "ray"], root)
    params = {}
    for ex in ("pool", "ray"):
        for s in (0, 1):
            m = PPO.load(tmp_path / ex / f"s{s}" / "final.zip", device="cpu")
            params[ex, s] = np.concatenate([p.detach().numpy().ravel() for p in m.policy.parameters()])
    for s in (0, 1):
        assert np.array_equal(params["pool", s], params["ray", s])
    assert not np.array_equal(params["pool", 0], params["pool", 1])  # the seeds differ


@pytest.fixture
def two_node_cluster(tmp_path):
    """A real Ray cluster of two nodes on this machine, one CPU each, started with --node-ip-address 127.0.0.1
    (Ray 2.61 resolves a loopback address to the machine's interface, for the nodes and the driver alike)."""
    import os
    import shutil
    import socket
    import tempfile
    from pathlib import Path

    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's unix sockets live under it (108 bytes)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ray_cli = str(Path(sys.executable).with_name("ray"))
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    common = ["--num-cpus", "1", "--node-ip-address", "127.0.0.1", "--disable-usage-stats"]
    try:
        subprocess.run([ray_cli, "start", "--head", "--port", str(port), "--include-dashboard", "false",
                        "--temp-dir", temp, *common], check=True, env=env, capture_output=True,
                       timeout=180)
        subprocess.run([ray_cli, "start", "--address", f"127.0.0.1:{port}", *common], check=True, env=env,
                       capture_output=True, timeout=180)
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray_cli, "stop", "--force"], env=env, capture_output=True, timeout=180)
        shutil.rmtree(temp, ignore_errors=True)


def test_a_two_node_cluster_runs_the_tasks_on_both_nodes_and_bench_eval_equals_the_pool(two_node_cluster, tmp_path):
    import os
    import time
    from pathlib import Path

    raylets = sorted(set(run_tasks(lambda t: (time.sleep(2), os.getppid())[1], list(range(4)), 1, "ray",
                                   two_node_cluster)))
    assert len(raylets) == 2  # a worker's parent is its node's raylet: both nodes ran tasks
    assert not ray.is_initialized()
    # no --address: a Ray of its own, not this running cluster (as CI found one left behind) nor RAY_ADDRESS's
    os.environ["RAY_ADDRESS"] = two_node_cluster
    try:
        own = set(run_tasks(lambda t: os.getppid(), list(range(2)), 2, "ray"))
    finally:
        del os.environ["RAY_ADDRESS"]
    assert own and not own & set(raylets)
    root = Path(__file__).resolve().parents[2]
    argv = ["eval", "--scenarios", "human_interference", "--policies", "suplc", "--episodes", "2", "--seed", "5",
            "--workers", "2"]
    _run(argv + ["--out", str(tmp_path / "pool")], root)
    _run(argv + ["--out", str(tmp_path / "ray"), "--executor", "ray", "--address", two_node_cluster], root)
    for name in ("eval.json", "eval.csv", "eval.md"):
        assert (tmp_path / "pool" / name).read_bytes() == (tmp_path / "ray" / name).read_bytes(), name
