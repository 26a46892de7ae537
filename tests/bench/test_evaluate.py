import csv
import subprocess
import sys

import pytest

from bench.experiments.evaluate import evaluate, run_episodes, to_markdown, write_csv
from world.scenario_config import DENSITY_LEVELS
from world.typed_config import ConfigError


def test_fixed_policy_fixed_seeds_reproducible_to_the_last_digit():
    a = run_episodes("suplc", "traffic_accident", [3, 4])
    b = run_episodes("suplc", "traffic_accident", [3, 4])
    assert a == b
    assert run_episodes("siplc", "traffic_accident", [3]) == run_episodes("siplc", "traffic_accident", [3])


def test_eval_table_in_parallel_equals_serial(tmp_path):
    t = evaluate(("suplc", "rule"), ("traffic_accident",), episodes=2, seed=10, workers=2, progress=False)
    serial = run_episodes("rule", "traffic_accident", [10, 11])
    assert t["traffic_accident"]["rule"]["per_episode"] == serial
    write_csv(t, tmp_path / "eval.csv")
    with open(tmp_path / "eval.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["policy"], r["seed"]) for r in rows] == [("suplc", "10"), ("suplc", "11"), ("rule", "10"), ("rule", "11")]
    md = to_markdown(t, "bench eval ...")
    assert "| traffic_accident | suplc |" in md and "[" in md  # the paper's value beside ours
    # the FSM's S1 share exists only where an FSM decides: a number for rule, a dash for suplc
    rule, suplc = t["traffic_accident"]["rule"], t["traffic_accident"]["suplc"]
    assert all(0.0 <= e["s1_share"] <= 1.0 for e in rule["per_episode"]) and rule["s1_share"] is not None
    assert suplc["s1_share"] is None and all(r["s1_share"] == "" for r in rows if r["policy"] == "suplc")
    assert all(0.0 <= e["cohesion"] <= 1.0 and e["avg_headway"] > 0 for e in rule["per_episode"])


def test_seeds_option_parses_ranges_and_lists():
    from bench.experiments.evaluate import parse_seeds

    assert parse_seeds("0-4") == [0, 1, 2, 3, 4] and parse_seeds("3,5,8") == [3, 5, 8]
    with pytest.raises(SystemExit, match="--seeds"):
        parse_seeds("a-b")


def test_bad_eval_arguments_named_before_any_episode():
    for args, words in ((["--policies", "tricod,ppx"], "ppx"), (["--scenarios", "nowhere"], "nowhere"),
                        (["--cross-density", "--scenarios", "traffic_accident,flow_oscillation"], "one scenario"),
                        (["--policies", "ppo", "--distributed", "1"], "add tricod"),
                        (["--training-seeds", "x"], "--training-seeds"),
                        (["--training-seeds", "0-1", "--distributed", "1"], "leave out --training-seeds"),
                        (["--policies", "ppo", "--training-seeds", "0,7", "--episodes", "1"],
                         "ppo policy of training seed 7")):
        out = subprocess.run([sys.executable, "-m", "bench.cli", "eval", *args], capture_output=True, text=True,
                             timeout=120)
        assert out.returncode != 0 and words in out.stderr + out.stdout, (args, out.stderr)


def test_missing_density_level_policy_is_named_with_the_command_to_train_it():
    from bench.experiments.cross_density import level_checkpoint

    with pytest.raises(ConfigError, match=r"dqn_traffic_accident_hard\.zip.*bench train --algo dqn"):
        level_checkpoint("dqn", "traffic_accident", "hard")
    assert level_checkpoint("dqn", "traffic_accident", "medium").name == "dqn_traffic_accident.zip"


def test_cross_density_cells_use_the_level_policy_at_the_applied_density():
    from bench.experiments.cross_density import (
        LEVELS,
        cross_density,
        level_checkpoint,
        to_markdown,
    )

    t = cross_density(("ppo",), "traffic_accident", [0, 1], workers=2, progress=False)
    assert set(t) == {("ppo", tr, ap) for tr in LEVELS for ap in LEVELS}
    for (p, tr, ap), s in t.items():
        assert s["checkpoint"] == str(level_checkpoint(p, "traffic_accident", tr))
        assert [e["density"] for e in s["per_episode"]] == pytest.approx([DENSITY_LEVELS[ap]] * 2, abs=0.5)
        assert [e["seed"] for e in s["per_episode"]] == [0, 1]  # the CSV names each episode's seed
    # a cell is the serial evaluation of that policy at that density, to the last digit
    ck = str(level_checkpoint("ppo", "traffic_accident", "hard"))
    assert t["ppo", "hard", "simple"]["per_episode"] == run_episodes("ppo", "traffic_accident", [0, 1], "simple", ck)
    md = to_markdown(t, ("tricod", "ppo"), "traffic_accident", "bench eval --cross-density")
    assert md.count("\n| ") == 10 and "[54.73]" in md  # header + 9 cells; the paper's value beside ours


def test_distributed_subset_equals_inprocess(endpoint):
    from bench.experiments.eval_distributed import compare_subset

    t = evaluate(("tricod",), ("traffic_accident",), seeds=[3], workers=1, progress=False)
    rows = compare_subset(t, ("traffic_accident",), [3], endpoint=endpoint)
    assert rows[0]["differs"] == [], rows
    assert "s1_share" in rows[0]["distributed"]  # the world server counts the coordinator's S1 commands
    assert rows[0]["distributed"]["reward"] == t["traffic_accident"]["tricod"]["per_episode"][0]["reward"]


def test_eval_across_training_seeds_uses_each_seeds_checkpoint():
    """``--training-seeds``: one row per shipped checkpoint (seed 0's is the default one: the same episodes to
    the last digit), planners once, and the seeds' mean and standard deviation of their episode means."""
    from bench.experiments.evaluate import across_training_seeds, seeds_markdown

    t = evaluate(["tricod", "suplc"], ["human_interference"], seeds=[3], workers=2, progress=False,
                 training_seeds=[0, 1])["human_interference"]
    assert list(t) == ["tricod s0", "tricod s1", "suplc"]
    plain = evaluate(["tricod"], ["human_interference"], seeds=[3], workers=1, progress=False)["human_interference"]
    assert t["tricod s0"]["per_episode"] == plain["tricod"]["per_episode"]
    r0, r1 = t["tricod s0"]["reward"], t["tricod s1"]["reward"]
    assert r0 != r1  # another policy drove
    mean, sd, k = across_training_seeds({"human_interference": t})["human_interference"]["tricod"]["reward"]
    assert k == 2 and abs(mean - (r0 + r1) / 2) < 1e-9 and abs(sd - abs(r0 - r1) / 2 ** 0.5) < 1e-9
    assert "| human_interference | tricod | 2 |" in seeds_markdown({"human_interference": t}, [0, 1])
