import pytest

from bench.faults import FaultInjector, FaultPlan, FaultRule, SequenceTracker, load_faults
from bench.launcher import RunOptions, run
from world.typed_config import ConfigError


def deliver(inj, key, n):
    out = []
    for seq in range(1, n + 1):
        inj.apply(key, f"m{seq}".encode(), out.append, lambda d, p: out.append(p))
    inj.flush(lambda k, p: out.append(p))
    return out


def test_injector_is_seeded_and_counts_every_kind():
    plan = FaultPlan(seed=3, rules=(FaultRule(key="world/obs/*", drop=0.2, duplicate=0.2, reorder=0.2, corrupt=0.1),))
    a = FaultInjector(plan, "r/world/0")
    b = FaultInjector(plan, "r/world/0")
    key = "tricod/r/world/obs/1"
    out_a, out_b = deliver(a, key, 500), deliver(b, key, 500)
    assert out_a == out_b and a.injected() == b.injected()
    c = a.injected()
    assert all(c[k] > 20 for k in ("drop", "duplicate", "reorder", "corrupt"))
    assert len(out_a) == 500 - c["drop"] + c["duplicate"]
    # keys that match no rule are untouched
    assert deliver(FaultInjector(plan, "x"), "tricod/r/coord/command", 50) == [f"m{i}".encode() for i in range(1, 51)]


def test_tracker_counts_exactly():
    t = SequenceTracker()
    for s in (1, 2, 4, 4, 3, 6, 7):  # 5 lost, 4 duplicated, 3 reordered
        t.observe("k", s)
    t.corrupt("k")  # 8 arrived corrupted: its gap is not a drop
    t.observe("k", 9)
    t.end_of_stream("k", 11)  # 10 and 11 lost at the end
    assert t.detected() == {"drop": 3, "duplicate": 1, "reorder": 1, "corrupt": 1}


def test_bad_fault_plans(tmp_path):
    p = tmp_path / "f.yaml"
    p.write_text("rules:\n  - {key: 'world/obs/*', drop: 1.5}\n")
    with pytest.raises(ConfigError, match="drop"):
        load_faults(p)
    p.write_text("rules:\n  - {key: 'world/obs/*', lose: 0.1}\n")
    with pytest.raises(ConfigError, match="lose"):
        load_faults(p)


@pytest.mark.parametrize("plan", ["configs/faults/drop_obs_10.yaml", "configs/faults/mixed.yaml"])
def test_injected_faults_are_detected_exactly(endpoint, plan):
    s = run(RunOptions(scenario="human_interference", policy="rule", max_steps=80, faults=plan, endpoint=endpoint))
    assert s["steps"] == 80
    assert s["faults_injected"] and s["faults_injected"] == s["faults_detected"]
    assert s["collision_rate"] == 0.0
