"""The processes of one run and their command lines, in start order.

One definition for every way a run is started: ``bench run`` (local processes),
``bench deploy`` (network namespaces) and ``bench deploy --emit compose`` (one container
per process).  Work-directory paths (stats, summary, Rerun parts) are under ``work``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from bench.runtime.node_common import DEFAULT_ENDPOINT, zenoh_file  # noqa: F401 - re-exported to the launcher
from bench.runtime.node_common import DEFAULT_PLUGIN_TIMEOUT
from bench.runtime.run_options import COORDINATOR_OPTIONS, WORLD_OPTIONS, node_args

PY = sys.executable
# a node imports the bench its launcher imported: -P keeps the working directory off its sys.path, so a run
# started in a source checkout with the package installed (the README's main job) does not run the checkout's
# copy (numba's cache, warmed for the installed files, would miss and compile for a minute)
SAFE_PATH = ["-P"] if sys.version_info >= (3, 11) else []


def module(python: str, name: str) -> list[str]:
    """The command line start of ``python -m name`` for a node."""
    return [python, *SAFE_PATH, "-m", name]


def agent_command(v: int, opts, run_id: str, python: str = PY) -> list[str]:
    """The agent of vehicle ``v`` without the options every node takes (see ``common_args``)."""
    cmd = [*module(python, "bench.runtime.agent_node"), "--vehicle", str(v), "--policy", opts.policy, "--seed", str(opts.seed)]
    if opts.plugin_timeout != DEFAULT_PLUGIN_TIMEOUT:
        cmd += ["--plugin-timeout", str(opts.plugin_timeout)]
    if opts.checkpoint:
        cmd += ["--checkpoint", opts.checkpoint]
    elif opts.policy == "tricod":
        from agents.checkpoints import (
            resolve_checkpoint,  # agents (torch-free here) only for tricod
        )

        cmd += ["--checkpoint", str(resolve_checkpoint(None, opts.scenario))]
    return cmd


def common_args(opts, run_id: str, role: str, ident, work: Path, viewer_url: str | None = None) -> list[str]:
    """What every node takes: the router, the run, its stats file, logging, recording, faults, Zenoh config."""
    c = ["--connect", opts.endpoint, "--run-id", run_id, "--stats", str(work / f"{role}{ident}.json"),
         "--log-level", opts.log_level, "--links", opts.links]
    if opts.record:
        c += ["--record", str(work / "rrd" / f"{role}{ident}.rrd"), "--recording-id", run_id]
    if viewer_url:
        c += ["--viewer-url", viewer_url, "--recording-id", run_id]
    faults = opts.role_faults.get(f"{role}{ident}" if role == "agent" else role, opts.faults)
    if faults:
        c += ["--faults", faults]
    if opts.zenoh_config:
        c += ["--zenoh-config", zenoh_file(opts.zenoh_config, f"{role}{ident}" if role == "agent" else role)]
    if opts.rt_priority:
        c += ["--rt-priority", str(opts.rt_priority)]
    return c


def process_commands(opts, run_id: str, n: int, work: Path, python: str = PY,
                     viewer_url: str | None = None) -> dict[str, list[str]]:
    """{process name: command line} of a run of ``n`` CAVs: router (unless external), coordinator, each agent
    not started by hand, world."""
    out: dict[str, list[str]] = {}
    if opts.router == "internal":
        out["router"] = [*module(python, "bench.runtime.router"), "--listen", opts.endpoint] + \
            (["--zenoh-config", zenoh_file(opts.zenoh_config, "router")] if opts.zenoh_config else []) + \
            (["--rt-priority", str(opts.rt_priority)] if opts.rt_priority else [])
    coord = [*module(python, "bench.runtime.coordinator_node"), "--n-cavs", str(n), *node_args(opts, COORDINATOR_OPTIONS)]
    out["coordinator"] = coord + common_args(opts, run_id, "coordinator", 0, work, viewer_url)
    for v in range(n):
        if v not in opts.external_agents:
            out[f"agent{v}"] = agent_command(v, opts, run_id, python) + common_args(opts, run_id, "agent", v, work,
                                                                                    viewer_url)
    world = [*module(python, "bench.runtime.world_server"), *node_args(opts, WORLD_OPTIONS),
             "--summary", str(work / "summary.json")]
    out["world"] = world + common_args(opts, run_id, "world", 0, work, viewer_url)
    return out
