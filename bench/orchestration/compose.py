"""``bench deploy TOPOLOGY --emit compose``: the topology as a compose file, one service per process.

The services run the same command lines as the namespace deployment (``bench.orchestration.process_plan``
with ``bench.orchestration.deploy.deploy_options``): the router at its host's address, every node
connecting to it.  Each topology host is a container on one bridge network with the host's
address; a second process placed on the same host shares that container's network
(``network_mode: service:...``).  The work directory (stats, the world's summary) is the
volume ``./runs/<topology>``.  Link partitions are not emulated (listed under
``x-tricod``).  Not run here (no container engine); tested against the compose
specification's JSON schema and against the namespace topology
(``tests/bench/test_compose.py``).  Usage::

    bench deploy configs/deploy/six_hosts.yaml --emit compose > compose.yaml
    docker compose -f compose.yaml up --build --abort-on-container-exit --exit-code-from world
"""

from __future__ import annotations

from pathlib import Path

import yaml

from bench.orchestration.deploy import deploy_options, load_topology
from bench.orchestration.launcher import n_cavs_of
from bench.orchestration.process_plan import process_commands

ROOT = Path(__file__).resolve().parents[2]  # the repository (bench/orchestration/compose.py)
IMAGE = "tricod-bench:latest"
WORK = Path("/work/run")  # the work directory inside every container
NETWORK = "tricod"


def compose_services(path: str | Path, run_id: str = "compose") -> dict:
    """The compose document (a dict) of the topology at ``path``."""
    topo = load_topology(path)
    opts = deploy_options(topo)
    cmds = process_commands(opts, run_id, n_cavs_of(opts), WORK, python="python")
    services: dict = {}
    first_on_host: dict[str, str] = {}
    for name, cmd in cmds.items():
        cmd = [_in_image(a) for a in cmd]
        host = topo.host_of(name)
        svc = {"image": IMAGE, "command": cmd, "volumes": [f"./runs/{topo.name}:{WORK}"],
               "labels": {"tricod.host": host.name, "tricod.role": name}}
        if name == "router":
            svc["build"] = {"context": ".", "dockerfile": "Dockerfile"}
        else:
            svc["depends_on"] = ["router"]
        if host.name in first_on_host:
            svc["network_mode"] = f"service:{first_on_host[host.name]}"
            svc["depends_on"] = sorted({*svc.get("depends_on", []), first_on_host[host.name]})
        else:
            first_on_host[host.name] = name
            svc["networks"] = {NETWORK: {"ipv4_address": host.address}}
        services[name] = svc
    return {
        "name": f"tricod-{topo.name}".replace("_", "-"),
        "services": services,
        "networks": {NETWORK: {"driver": "bridge", "ipam": {"config": [{"subnet": topo.subnet}]}}},
        "x-tricod": {"topology": str(path), "run_id": run_id,
                     "partitions_not_emulated": [{"host": p.host, "at_s": p.at_s, "duration_s": p.duration_s}
                                                 for p in topo.partitions]},
    }


def _in_image(arg: str) -> str:
    """A path inside this checkout as the image sees it: relative to the image's working directory, the
    checkout's copy (the Dockerfile's WORKDIR)."""
    p = Path(arg)
    if p.is_absolute() and p.is_relative_to(ROOT):
        return str(p.relative_to(ROOT))
    return arg


def compose_file(path: str | Path, run_id: str = "compose") -> str:
    return yaml.safe_dump(compose_services(path, run_id), sort_keys=False, default_flow_style=None, width=120)
