"""The wire schema for every language: `bench schema` writes JSON Schema from the message definitions, every message
seen live on the bus validates against it, and an agent that imports nothing of the project (zenoh and json only)
drives its CAV for a whole episode."""

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import zenoh

from bench.orchestration.launcher import RunOptions, run
from bench.runtime import protocol as P
from world.scenario_config import load_scenario_file

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def schemas(tmp_path_factory):
    out = tmp_path_factory.mktemp("schema")
    r = subprocess.run([sys.executable, "-m", "bench.cli", "schema", "--out", str(out)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    topics = json.loads((out / "topics.json").read_text())
    assert {t["message"] for t in topics["topics"].values()} == set(P.MESSAGE_TYPES)
    found = {f.name.split(".")[0]: json.loads(f.read_text()) for f in out.glob("*.schema.json")}
    for s in found.values():
        jsonschema.Draft202012Validator.check_schema(s)
    return {name: jsonschema.Draft202012Validator(s) for name, s in found.items()}


def test_the_schema_says_what_decode_refuses(schemas):
    good = {"type": "Proposal", "v": 1, "episode": 0, "step": 3, "vid": 1, "probs": [0.2] * 5}
    assert not list(schemas["Proposal"].iter_errors(good))
    P.decode(json.dumps(good).encode())
    for bad in ({**good, "vid": 12}, {**good, "probs": [2, 0, 0, 0, 0]}, {**good, "colour": "red"},
                {k: v for k, v in good.items() if k != "step"}, {**good, "v": 2}):
        assert list(schemas["Proposal"].iter_errors(bad)), bad
        with pytest.raises(P.DecodeError):
            P.decode(json.dumps(bad).encode())


def _session(endpoint):
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    return zenoh.open(conf)


def test_every_live_message_validates_against_the_exported_schema(schemas, endpoint):
    seen: list[bytes] = []
    box = {}

    def watch(group, run_id):
        box["session"] = s = _session(endpoint)
        box["sub"] = s.declare_subscriber(f"tricod/{run_id}/**", lambda sample: seen.append(
            sample.payload.to_bytes()))

    try:
        s = run(RunOptions(scenario="human_interference", policy="rule", max_steps=40, endpoint=endpoint),
                on_started=watch)
    finally:
        if "session" in box:
            box["session"].close()
    assert s["steps"] == 40
    kinds = {}
    for payload in seen:
        msg = json.loads(payload)
        errors = list(schemas[msg["type"]].iter_errors(msg))
        assert not errors, (msg["type"], [e.message for e in errors[:3]])
        kinds[msg["type"]] = kinds.get(msg["type"], 0) + 1
    assert {"WorldState", "LocalObs", "Proposal", "Command", "EpisodeSummary"} <= kinds.keys(), kinds
    assert kinds["Command"] >= 40 and kinds["LocalObs"] >= 3 * 40


def test_an_agent_of_zenoh_and_json_alone_drives_its_cav_for_a_whole_episode(endpoint, tmp_path):
    procs, out = [], {}

    def start_external(group, run_id):
        procs.append(subprocess.Popen([sys.executable, "-P", str(ROOT / "examples" / "external_agent.py"),
                                       "--connect", endpoint, "--run-id", run_id, "--vehicle", "2"],
                                      cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))

    try:
        s = run(RunOptions(scenario="human_interference", policy="rule", external_agents=[2], endpoint=endpoint),
                on_started=start_external)
        out["stdout"], out["stderr"] = procs[0].communicate(timeout=60)
    finally:
        for p in procs:
            p.kill()
    report = json.loads(out["stdout"].strip().splitlines()[-1])
    assert report["project_modules"] == [], report  # nothing of the project: the schema was enough
    whole = load_scenario_file("human_interference").variant("cut_in_left").max_steps  # every variant: 30 s
    assert s["steps"] == whole and not s["per_episode"][0]["collision"]  # the whole episode, to its time limit
    assert s["stand_ins"] == 0 and s["fallbacks"] == 0 and s["rejected_messages"] == 0  # every tick answered, valid
    assert report["proposals"] >= s["steps"]
