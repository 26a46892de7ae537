"""bench export --mcap: a real recording as MCAP, read back with the mcap reader and compared with the .rrd."""

import json
import subprocess
import sys

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from bench.orchestration.launcher import RunOptions, run
from dashboards.mcap_export import SCHEMAS
from dashboards.rrd_read import load_run


@pytest.fixture(scope="module")
def exported(tmp_path_factory, new_endpoint):
    d = tmp_path_factory.mktemp("mcap")
    rec, out = d / "run.rrd", d / "run.mcap"
    s = run(RunOptions(scenario="human_interference", policy="rule", episodes=2, max_steps=25, record=str(rec),
                       endpoint=new_endpoint(), seed=4))
    r = subprocess.run([sys.executable, "-m", "bench.cli", "export", str(rec), "--mcap", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = [(ch.topic, sch, m.log_time, json.loads(m.data)) for sch, ch, m in reader.iter_messages()]
    return s, load_run(rec), summary, msgs


def test_one_channel_per_stream_each_with_its_schema(exported):
    _, _, summary, msgs = exported
    assert {c.topic for c in summary.channels.values()} == set(SCHEMAS)
    validators = {t: jsonschema.Draft202012Validator(s) for t, (_, s) in SCHEMAS.items()}
    for topic, sch, _, msg in msgs:
        assert sch.encoding == "jsonschema" and json.loads(sch.data) == SCHEMAS[topic][1]
        assert not list(validators[topic].iter_errors(msg)), (topic, msg)
    assert next(s for _, s, _, _ in msgs if s.name == "foxglove.Log")  # Foxglove's own schema for the events


def test_the_values_are_the_recordings_on_one_timeline(exported):
    s, rec, _, msgs = exported
    vehicles = [(t, m) for topic, _, t, m in msgs if topic == "/vehicles"]
    assert len(vehicles) == len(rec.rows) >= s["steps"]  # a message per recorded state (each episode's last too)
    for _, m in vehicles[::7]:
        row = rec.rows[m["tick"]]
        assert np.array_equal(m["x"], row["x"]) and np.array_equal(m["lane"], row["lane"])
    times = [t for t, _ in vehicles]
    assert times == sorted(times) and len(set(times)) == len(times)  # episodes follow one another
    assert times[1] - times[0] == round(1e9 / 15)  # tick x dt (15 Hz)
    cmds = {m["tick"]: m for topic, _, _, m in msgs if topic == "/commands"}
    assert len(cmds) == len(rec.commands) and all(cmds[t]["action"] == rec.commands[t]["action"].tolist()
                                                  for t in rec.commands)
    metrics = [m for topic, _, _, m in msgs if topic == "/metrics"]
    assert [m["metrics"]["avg_speed"] for m in metrics] == [e["avg_speed"] for e in s["per_episode"]]
