"""The real-time fault campaign and sweep: real runs, each faulted episode paired with its fault-free one; rows
resume; the tables carry what the issue asks of them."""

import json
import os
import subprocess
import sys

import pytest

from bench.experiments.realtime_faults import paired, sweep_rows
from bench.runtime.node_common import source_commit


def bench(*args, cwd):
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def test_realtime_campaign_pairs_each_case_with_the_fault_free_run_and_resumes(tmp_path):
    out = tmp_path / "rt"
    args = ("faults", "campaign", "--mode", "realtime", "--scenarios", "human_interference", "--seeds", "3",
            "--cases", "baseline,null,drop 30%", "--max-steps", "20", "--out", str(out), "--base-port", "18910")
    r = bench(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = [json.loads(x) for x in (out / "rows.jsonl").read_text().splitlines()]
    assert [x["case"] for x in rows] == ["baseline", "null", "drop 30%"]
    assert {x["commit"] for x in rows} == {source_commit()}  # what code made them (rows of two commits don't pair)
    assert f"run at commit {source_commit()[:12]}" in (out / "campaign.md").read_text()
    table = {t["case"]: t for t in json.loads((out / "campaign.json").read_text())}
    drop = table["drop 30%"]
    assert drop["seeds"] == [3] and drop["caused"] == 0 and drop["held_share"] > 0  # lost commands: plans held
    assert {"policy", "scenario", "collisions", "caused", "at_fault", "speed_ratio", "min_ttc", "held_share",
            "fallback_share", "stale_proposals", "stand_ins", "state_age_p50_ms", "state_age_p99_ms"} <= drop.keys()
    assert table["null"]["speed_ratio"] is not None and "drop 30%" in (out / "campaign.md").read_text()
    again = bench(*args, cwd=tmp_path)  # every row there: nothing runs again
    assert again.returncode == 0 and len((out / "rows.jsonl").read_text().splitlines()) == 3
    (out / "campaign.md").unlink()
    more = bench(*args[:9], "baseline,null,drop 30%,drop 10%", *args[10:], "--tables-only", cwd=tmp_path)
    assert more.returncode == 0 and len((out / "rows.jsonl").read_text().splitlines()) == 3  # the tables, no run
    assert "drop 30%" in (out / "campaign.md").read_text()


def test_realtime_sweep_writes_the_sensitivity_tables_and_curves(tmp_path):
    out = tmp_path / "sw"
    rt = 5 if os.geteuid() == 0 else 0  # as root, under SCHED_RR: the runs' processes ahead of other load
    r = bench("faults", "sweep", "--scenarios", "human_interference", "--seeds", "4", "--losses", "0,0.3",
              "--delays", "0,80", "--max-steps", "15", "--out", str(out), "--base-port", "18920", "--rt-priority",
              str(rt), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert {json.loads(x)["rt_priority"] for x in (out / "rows.jsonl").read_text().splitlines()} == {rt}
    table = json.loads((out / "sensitivity.json").read_text())
    cells = {(t["policy"], t["loss"], t["delay_ms"]) for t in table}
    assert cells == {("tricod", 0.0, 0), ("tricod", 0.3, 0), ("tricod", 0.0, 80), ("tricod", 0.3, 80),
                     ("rule", 0.0, 0), ("rule", 0.3, 0), ("rule", 0.0, 80)}  # TriCoD's grid, the rule's axes
    late = next(t for t in table if (t["policy"], t["loss"], t["delay_ms"]) == ("tricod", 0.0, 80))
    assert late["state_age_p50_ms"] >= 30  # half of the 80 ms on the state
    for t in table:
        assert {"policy", "scenario", "loss", "delay_ms", "seeds", "collisions", "caused", "speed_ratio"} <= t.keys()
    assert (out / "sensitivity.png").stat().st_size > 10_000 and "rule, human_interference" in \
        (out / "sensitivity.md").read_text()


def test_pairing_judges_against_the_same_seeds_of_the_fault_free_case():
    ep = lambda seed, speed, coll=False: {"seed": seed, "avg_speed": speed, "collision": coll,  # noqa: E731
                                          "collision_at_fault": coll, "min_ttc": 3.0, "passed": True, "steps": 10}
    counters = {"steps": 20, "held_ticks": 5, "fallback_steps": 1, "check_brakes": 0, "stale_proposals": 2,
                "stand_ins": 0, "state_age_ms": {"p50": 1.0, "p99": 2.0, "max": 3.0}}
    rows = [{"policy": "p", "scenario": "s", "case": "baseline", "episodes": [ep(1, 20.0), ep(2, 10.0)], **counters},
            {"policy": "p", "scenario": "s", "case": "f", "episodes": [ep(1, 18.0, True), ep(2, 10.0)], **counters}]
    rows[1]["episodes"][0]["outcome"] = "collision at 2.0 s (not at fault)"
    t = {x["case"]: x for x in paired(rows, lambda c: "baseline")}["f"]
    assert (t["collisions"], t["caused"], t["speed_ratio"], t["held_share"]) == (1, 1, round(28 / 30, 3), 0.25)
    assert t["caused_outcomes"] == ["seed 1: collision at 2.0 s (not at fault)"]  # where a bound breaks, and why


def test_the_sweep_table_names_each_cell_that_breaks_a_bound_and_why(tmp_path):
    from bench.experiments.realtime_report import write_sweep

    def row(loss, delay, speed, coll=False, outcome=None):
        e = {"seed": 1, "avg_speed": speed, "collision": coll, "collision_at_fault": False, "min_ttc": 3.0,
             "passed": not coll, "cleared": True, "steps": 10, "outcome": outcome}
        return {"policy": "tricod", "scenario": "s", "case": f"loss {loss} delay {delay}", "loss": loss,
                "delay_ms": delay, "episodes": [e], "steps": 10, "held_ticks": 5, "fallback_steps": 0,
                "check_brakes": 0, "stale_proposals": 0, "stand_ins": 0, "command_lag_max": 3,
                "state_age_ms": {"p50": 1.0, "p99": 2.0, "max": 3.0}}

    rows = [row(0.0, 0, 20.0), row(0.1, 40, 20.0, True, "collision at 9.0 s (not at fault)"), row(0.3, 0, 19.5),
            row(0.0, 150, 9.0)]
    for r in rows[1:]:
        r["case"] = f"loss {r['loss']:.0%} delay {r['delay_ms']} ms"
    rows[0]["case"] = "loss 0% delay 0 ms"
    write_sweep(tmp_path, rows, "bench faults sweep", 4, losses=(0.0, 0.1, 0.3), delays=(0, 40, 150))
    md = (tmp_path / "sensitivity.md").read_text()
    assert "- 10% loss, 40 ms: broken: 1 caused (seed 1: collision at 9.0 s (not at fault))" in md
    assert "- 0% loss, 150 ms (beyond 30 %, 100 ms): broken: speed 0.45x < 0.9x (commands up to 3 ticks late; " \
        "largest drop seed 1 20.0 -> 9.0 m/s)" in md
    assert "30% loss, 0 ms" not in md  # 0.975x: met


def test_a_sweep_without_its_fault_free_cell_is_refused():
    with pytest.raises(ValueError, match="loss 0 and delay 0"):
        sweep_rows(["s"], [0], {"tricod": "grid"}, losses=(0.1, 0.3), delays=(0,))


def test_a_sweep_cell_with_loss_and_delay_applies_both_on_each_key():
    """One rule per key: a second rule of the same key would never apply (the first matching rule does)."""
    from bench.runtime.faults import FaultInjector, FaultPlan
    from world.typed_config import load

    (cell,) = [r for r in sweep_rows(["human_interference"], [1], {"tricod": "grid"}, (0.0, 0.3), (0, 80))
               if r["loss"] == 0.3 and r["delay_ms"] == 80]
    inj = FaultInjector(load(FaultPlan, {"rules": cell["fault"]["rules"]}), seed_key="k")
    for key, delay in (("world/state", 40.0), ("world/obs/1", 40.0), ("coord/command", 40.0),
                       ("agent/2/proposal", 0.0)):
        r = inj.rule_for(f"tricod/r/{key}")
        assert r.drop == 0.3 and r.delay_ms == delay, key


def test_two_rules_of_one_key_are_refused():
    import pytest

    from bench.runtime.faults import FaultPlan
    from world.typed_config import ConfigError, load

    with pytest.raises(ConfigError, match="both for 'world/state'"):
        load(FaultPlan, {"rules": [{"key": "world/state", "drop": 0.1}, {"key": "world/state", "delay_ms": 20}]})
