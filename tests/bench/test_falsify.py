"""bench falsify: the search finds the unshielded actor's collisions, each kept as a scenario file that replays to
the collision in a real run; the study resumes (a crash's running trial queued again) and is deterministic."""

import json
import subprocess
import sys
from types import SimpleNamespace

import pytest
import yaml

optuna = pytest.importorskip("optuna")

from bench.experiments import falsify  # noqa: E402
from world.search_space import load_search  # noqa: E402
from world.typed_config import ConfigError  # noqa: E402


def args(out, **kw):
    return SimpleNamespace(**({"scenario": "traffic_accident", "policy": "rule", "projection": "priority",
                               "budget": 4, "seed": 1, "sampler": "tpe", "workers": 2, "executor": "process",
                               "address": None, "out": str(out), "json": True, "shrink": 0} | kw))


def test_the_unshielded_actor_is_falsified_and_the_counterexample_replays(tmp_path, endpoint):
    assert falsify.main(args(tmp_path, policy="tricod", projection="identity", shrink=2)) == 0
    s = json.loads((tmp_path / "falsify.json").read_text())
    assert s["shrink_evaluations"] > 0
    assert s["evaluations"] == 4 and s["collisions"] >= 1 and s["first_failure"] is not None
    assert s["replays"] == len(s["counterexamples"]) == s["collisions"] and (tmp_path / "robustness.png").exists()
    cex = s["counterexamples"][0]
    pinned = yaml.safe_load(open(cex))["falsified"]
    nominal = load_search("traffic_accident")[1]
    second = yaml.safe_load(open(s["counterexamples"][1]))["falsified"]  # (the first: the nominal scene itself)
    moved = [k for k in nominal if second["found"][k] != second["params"][k]]
    assert moved and all(abs(second["params"][k] - nominal[k]) < abs(second["found"][k] - nominal[k]) for k in moved)
    assert pinned["checkpoint_sha256"] and pinned["shield_sha256"] and pinned["projection"] == "identity"
    assert pinned["checkpoint"] == "agents/trained/tricod_traffic_accident.zip"  # the same on every machine
    r = subprocess.run([sys.executable, "-m", "bench.cli", "run", "--scenario", cex, "--seed", str(pinned["seed"]),
                        "--policy", "tricod", "--projection", "identity", "--endpoint", endpoint, "--json"],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout)["collision_rate"] == 1.0  # the distributed run collides as the search's did


def test_the_study_resumes_and_a_crashed_trial_runs_again(tmp_path):
    a = args(tmp_path / "s")
    falsify.main(a)
    study = optuna.load_study(study_name="traffic_accident/rule/priority/tpe/1",
                              storage=f"sqlite:///{tmp_path / 's' / 'study.db'}")
    lost = study.ask()  # as a crash leaves it: running, never told
    lost_params = {k: lost.suggest_float(k, lo, hi) for k, (lo, hi) in load_search("traffic_accident")[0]
                   .parameters.items()}
    falsify.main(args(tmp_path / "s", budget=6))
    trials = study.get_trials(deepcopy=False)
    states = [t.state.name for t in trials]
    assert states.count("COMPLETE") == 6 and "RUNNING" not in states  # 4 + 2 more, the lost one failed...
    assert any(t.params == lost_params and t.state.name == "COMPLETE" for t in trials)  # ...and run again
    same = args(tmp_path / "again", budget=6)  # a fresh study of the same seed: the same trials, in order
    falsify.main(same)
    again = optuna.load_study(study_name="traffic_accident/rule/priority/tpe/1",
                              storage=f"sqlite:///{tmp_path / 'again' / 'study.db'}")
    first4 = [(t.params, t.value) for t in trials if t.state.name == "COMPLETE"][:4]
    assert [(t.params, t.value) for t in again.get_trials(deepcopy=False)][:4] == first4


def test_a_search_space_outside_the_contract_or_the_config_is_refused(tmp_path, monkeypatch):
    from world import scenario_config

    base = (scenario_config.SCENARIO_DIR / "human_interference.yaml").read_text().split("search:")[0]
    for block, words in (("  variant: nope\n  parameters: {}\n", ["search.variant", "nope"]),
                         ("  variant: emergency_brake\n  parameters:\n    disturbances.emergency_brake.decel: "
                          "[2.0, 7.5]\n", ["search.parameters.disturbances.emergency_brake.decel", "7.5",
                                          "hdv_brake_max"]),
                         ("  variant: emergency_brake\n  parameters:\n    disturbances.cut_in.at_s: [1, 5]\n",
                          ["disturbances.cut_in.at_s", "not a number"]),
                         ("  variant: emergency_brake\n  parameters:\n    duration: [40, 50]\n",
                          ["duration", "nominal value 30"])):
        f = tmp_path / "hi.yaml"
        f.write_text(base + "search:\n" + block)
        with pytest.raises(ConfigError) as exc:
            load_search(str(f))
        assert all(w in str(exc.value) for w in words), str(exc.value)


def test_bench_validate_checks_the_search_space(tmp_path):
    from bench.orchestration.validate import validate_file
    from world import scenario_config

    good = scenario_config.SCENARIO_DIR / "traffic_accident.yaml"
    assert "search space: 5 parameters around 'block_left_two'" in validate_file(good)
    bad = tmp_path / "ta.yaml"
    bad.write_text(good.read_text().replace("platoon_speed: [18.0, 30.0]", "platoon_speed: [26.0, 30.0]"))
    with pytest.raises(ConfigError, match="search.parameters.platoon_speed"):
        validate_file(bad)


def test_outside_contract_ranges_are_searched_only_when_asked_and_reported_apart(tmp_path):
    from world.search_space import beyond_contract

    space, point = load_search("human_interference")
    key = "disturbances.emergency_brake.decel"
    assert space.ranges(outside=False)[key] == (2.0, 6.0) and space.ranges(outside=True)[key] == (2.0, 9.0)
    assert beyond_contract("human_interference", {"disturbances.emergency_brake.decel": 8.0})
    assert not beyond_contract("human_interference", {"disturbances.emergency_brake.decel": 5.5})
    a = args(tmp_path, scenario="human_interference", outside_contract=True, shrink=1)
    assert falsify.main(a) == 0
    s = json.loads((tmp_path / "falsify.json").read_text())
    study = optuna.load_study(study_name="human_interference/rule/priority/tpe/1/outside_contract",
                              storage=f"sqlite:///{tmp_path / 'study.db'}")
    trials = study.get_trials(deepcopy=False)
    beyond = [t for t in trials if t.params["disturbances.emergency_brake.decel"] > 6.0]
    assert beyond and s["outside_contract"]["evaluations"] == len(beyond) and s["evaluations"] == len(trials) == 4
    assert s["collisions"] == sum(t.user_attrs["collision"] for t in trials if t not in beyond)
    assert s["outside_contract"]["collisions"] == sum(t.user_attrs["collision"] for t in beyond)
    for cex in s["counterexamples"]:  # a scene beyond the contract says so, and loads (replays) only so
        doc = yaml.safe_load(open(cex))
        assert doc["base"]["outside_contract"] == (doc["falsified"]["params"]["disturbances.emergency_brake.decel"]
                                                   > 6.0)


def test_an_outside_contract_range_must_leave_the_contract(tmp_path):
    from world import scenario_config

    text = (scenario_config.SCENARIO_DIR / "human_interference.yaml").read_text()
    for old, new, words in (("decel: [2.0, 9.0]", "decel: [4.0, 5.5]", ["stays inside", "search.parameters"]),
                            ("decel: [2.0, 9.0]", "decel: [5.0, 11.0]", ["outside_contract", "11.0"]),
                            ("decel: [2.0, 9.0]", "decel: [5.5, 9.0]", ["outside_contract", "nominal value 5.0"])):
        f = tmp_path / "hi.yaml"
        f.write_text(text.replace(old, new))
        with pytest.raises(ConfigError) as exc:
            load_search(str(f))
        assert all(w in str(exc.value) for w in words), str(exc.value)
    with pytest.raises(ConfigError, match="outside_contract: true"):
        scenario_config.load_scenario_file("human_interference", overrides={"disturbances": {
            "emergency_brake": {"decel": 8.0}}})
    cfg = scenario_config.load_scenario_file("human_interference", overrides={"outside_contract": True, "disturbances": {
        "emergency_brake": {"decel": 8.0}}}).variant("emergency_brake")
    assert cfg.disturbances.emergency_brake.decel == 8.0


def test_a_centralised_baseline_is_falsified_and_its_counterexample_replays_in_bench_eval(tmp_path):
    import csv

    assert falsify.main(args(tmp_path, policy="ppo", budget=4, workers=2)) == 0
    s = json.loads((tmp_path / "falsify.json").read_text())
    assert s["evaluations"] == 4 and s["projection"] == "none" and s["collisions"] >= 1
    assert s["replays"] == len(s["counterexamples"]) == s["collisions"]
    doc = yaml.safe_load(open(s["counterexamples"][0]))["falsified"]
    assert doc["replay"].startswith("bench eval") and doc["checkpoint_sha256"]
    r = subprocess.run([sys.executable, "-m", "bench.cli", "eval", "--scenarios", s["counterexamples"][0],
                        "--policies", "ppo", "--seeds", str(doc["seed"]), "--workers", "1", "--out",
                        str(tmp_path / "replay")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (row,) = csv.DictReader(open(tmp_path / "replay" / "eval.csv"))
    assert row["collision"] == "True"  # bench eval replays the baseline's counterexample to its collision
    planner = falsify.main(args(tmp_path / "suplc", policy="suplc", budget=4, workers=2))  # the planners too
    assert planner == 0 and json.loads((tmp_path / "suplc" / "falsify.json").read_text())["evaluations"] == 4


def test_plain_random_sampling_is_the_searchs_yardstick(tmp_path):
    assert falsify.main(args(tmp_path, sampler="random", budget=4)) == 0
    study = optuna.load_study(study_name="traffic_accident/rule/priority/random/1",  # a study apart from TPE's
                              storage=f"sqlite:///{tmp_path / 'study.db'}")
    assert len(study.trials) == 4
    assert json.loads((tmp_path / "falsify.json").read_text())["evaluations"] == 4


def test_the_summary_has_a_row_per_study(tmp_path):
    for name, coll, o in (("ta-tricod", 0, {"evaluations": 0}), ("hi-out", 1, {"evaluations": 3, "collisions": 2,
                                                                              "at_fault": 0})):
        (tmp_path / name).mkdir()
        (tmp_path / name / "falsify.json").write_text(json.dumps({
            "scenario": "s", "policy": "tricod", "projection": "priority", "sampler": "tpe", "seed": 7,
            "evaluations": 10, "collisions": coll, "at_fault": 0, "violations": 2, "min_robustness": -0.5,
            "first_failure": 4 if coll else None, "outside_contract": o}))
    r = subprocess.run([sys.executable, "-m", "bench.cli", "falsify", "--summary", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "falsification.md").read_text()
    assert "| hi-out | s | tricod | priority | tpe | 7 | 10 | 1 | 0 | 2 | -0.500 | 4 | 3 / 2 / 0 |" in md
    assert "| ta-tricod | s | tricod | priority | tpe | 7 | 10 | 0 | 0 | 2 | -0.500 | - | - |" in md
    assert len(json.loads((tmp_path / "falsification.json").read_text())) == 2


def test_a_study_on_ray_is_the_study_of_the_process_pool(tmp_path):
    """Two batches: the pool's workers, kept for the whole study, evaluate as Ray's fresh ones do."""
    pytest.importorskip("ray")
    studies = {}
    for ex in ("process", "ray"):
        assert falsify.main(args(tmp_path / ex, budget=8, executor=ex)) == 0
        study = optuna.load_study(study_name="traffic_accident/rule/priority/tpe/1",
                                  storage=f"sqlite:///{tmp_path / ex / 'study.db'}")
        studies[ex] = [(t.number, t.params, t.value, t.user_attrs) for t in study.get_trials(deepcopy=False)]
    assert len(studies["process"]) == 8 and studies["process"] == studies["ray"]
    assert len({v for _, _, v, _ in studies["process"]}) > 1  # the trials differ: a real search, not one scene
