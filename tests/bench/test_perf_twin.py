"""``bench perf twin --json``: the rows the issue asks for, ours against the highway-env look-ahead."""

import json
import subprocess
import sys


def bench(*args):
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], capture_output=True, text=True, timeout=600)


def test_perf_twin_json_rows():
    out = bench("perf", "twin", "--json", "--vehicles", "20", "--horizons", "15", "--reps", "2", "--no-scaling")
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    assert [(r["vehicles"], r["horizon"], r["mode"]) for r in rows] == [(20, 15, "priority"), (20, 15, "exhaustive")]
    for r in rows:
        assert {"vehicles", "horizon", "mode", "ms", "baseline_ms", "ratio"} <= set(r)
        assert r["ms"] > 0 and r["baseline_ms"] > 0
        assert abs(r["ratio"] - r["baseline_ms"] / r["ms"]) <= 0.01 * r["ratio"] + 0.1
    # 3 CAVs, distinct joint actions simulated: priority at least the proposal and at most six options (five
    # meta-actions and the brake) per CAV and pass (each joint once), exhaustive all 6^3
    assert rows[1]["candidates"] == 216 and 1 <= rows[0]["candidates"] <= 2 * 6 * 3 + 2


def test_perf_twin_rejects_bad_lists():
    out = bench("perf", "twin", "--vehicles", "20,forty")
    assert out.returncode != 0 and "--vehicles" in out.stderr and "forty" in out.stderr


def test_perf_decide_json_times_the_decision_and_both_searches_on_the_same_ticks():
    out = bench("perf", "decide", "--json", "--n-cavs", "4", "--steps", "12")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert (r["n_cavs"], r["ticks"], r["scenario"]) == (4, 12, "traffic_accident")
    for k in ("decide", "compiled", "readable"):
        assert 0 < r[f"{k}_p50_ms"] <= r[f"{k}_p99_ms"]
    assert r["ratio_mean"] > 0
