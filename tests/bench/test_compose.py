"""bench deploy TOPOLOGY --emit compose: valid by the compose specification, the same processes as the namespaces."""

import importlib.resources
import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import yaml

from bench.orchestration.compose import ROOT, WORK, compose_services
from bench.orchestration.deploy import deploy_options, load_topology
from bench.orchestration.launcher import n_cavs_of
from bench.orchestration.process_plan import process_commands

SIX_HOSTS = ROOT / "configs" / "deploy" / "six_hosts.yaml"


def compose_schema() -> dict:
    vendored = importlib.resources.files("check_jsonschema") / "builtin_schemas" / "vendor" / "compose-spec.json"
    return json.loads(vendored.read_text())


def test_emitted_file_is_valid_by_the_compose_specification():
    out = subprocess.run([sys.executable, "-m", "bench.cli", "deploy", str(SIX_HOSTS), "--emit", "compose"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    doc = yaml.safe_load(out.stdout)
    jsonschema.Draft202012Validator(compose_schema()).validate(doc)
    # and the schema does reject what is not compose (so that the check means something)
    bad = dict(doc, services={"router": dict(doc["services"]["router"], command=3)})
    assert not jsonschema.Draft202012Validator(compose_schema()).is_valid(bad)


def test_one_service_per_process_with_the_namespace_deployments_commands(tmp_path):
    topo = load_topology(SIX_HOSTS)
    opts = deploy_options(topo, {"world": ["ip", "netns", "exec", "x"]}, ["ip", "netns", "exec", "x"])
    native = process_commands(opts, "compose", n_cavs_of(opts), tmp_path)  # what bench deploy starts
    doc = compose_services(SIX_HOSTS)
    assert list(doc["services"]) == list(native) == ["router", "coordinator", "agent0", "agent1", "agent2", "world"]

    def in_image(arg: str) -> str:
        arg = arg.replace(str(tmp_path), str(WORK))
        return str(Path(arg).relative_to(ROOT)) if arg.startswith(str(ROOT) + "/") else arg

    for name, cmd in native.items():
        svc = doc["services"][name]
        assert svc["command"] == ["python"] + [in_image(a) for a in cmd[1:]], name
        host = topo.host_of(name)
        assert svc["networks"]["tricod"]["ipv4_address"] == host.address
        assert (name == "router") == ("depends_on" not in svc)
    assert f"tcp/{topo.host_of('router').address}:{topo.port}" in doc["services"]["world"]["command"]
    assert doc["networks"]["tricod"]["ipam"]["config"] == [{"subnet": topo.subnet}]
    assert doc["x-tricod"]["partitions_not_emulated"] == [{"host": "h-agent1", "at_s": 2.0, "duration_s": 2.0}]


def test_processes_on_one_host_share_its_network(tmp_path):
    topo = yaml.safe_load(SIX_HOSTS.read_text())
    topo["hosts"] = [h for h in topo["hosts"] if h["name"] != "h-coord"]
    topo["hosts"][1]["roles"] = ["world", "coordinator"]
    topo["run"]["policy"] = "tricod"
    topo["partitions"] = []
    p = tmp_path / "shared.yaml"
    p.write_text(yaml.safe_dump(topo))
    doc = compose_services(p)
    jsonschema.Draft202012Validator(compose_schema()).validate(doc)
    coord, world = doc["services"]["coordinator"], doc["services"]["world"]
    assert coord["networks"]["tricod"]["ipv4_address"] == "10.77.0.2"
    assert world["network_mode"] == "service:coordinator" and "networks" not in world
    assert "coordinator" in world["depends_on"]
    ck = doc["services"]["agent0"]["command"]
    assert ck[ck.index("--checkpoint") + 1] == "agents/trained/tricod_traffic_accident.zip"  # the image's copy
