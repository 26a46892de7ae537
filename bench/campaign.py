"""``bench faults campaign``: a grid of network and process faults, as pass/fail criteria.

Cases: drop 0 / 10 / 30 / 50 % on each of world state, local observations, proposals and
commands; an agent killed mid-episode; the coordinator killed mid-episode; a network
partition of an agent's host (needs root; skipped otherwise) - over the given scenarios
and seeds, in parallel over the cores.  Each case yields criteria (name, expected,
actual, units, status) written to JSON and markdown, like scenario_runner's.
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
from pathlib import Path

DROP_KEYS = {"state": "world/state", "obs": "world/obs/*", "proposal": "agent/*/proposal",
             "command": "coord/command"}
RATES = (0.0, 0.1, 0.3, 0.5)


def cases(scenarios, seeds) -> list[dict]:
    out = []
    for sc in scenarios:
        for seed in seeds:
            for name, pattern in DROP_KEYS.items():
                for rate in RATES:
                    out.append({"scenario": sc, "seed": seed, "case": f"drop {name} {int(rate * 100)}%",
                                "kind": "drop", "pattern": pattern, "rate": rate})
            for kind in ("agent_kill", "coordinator_kill", "partition"):
                out.append({"scenario": sc, "seed": seed, "case": kind.replace("_", " "), "kind": kind})
    return out


def _criterion(name, expected, actual, units, ok):
    return {"name": name, "expected": expected, "actual": actual, "units": units,
            "status": "pass" if ok else "fail"}


def run_case(case: dict, port: int, max_steps: int) -> dict:
    from bench.launcher import RunOptions, run

    endpoint = f"tcp/127.0.0.1:{port}"
    opts = RunOptions(scenario=case["scenario"], seed=case["seed"], policy="rule", max_steps=max_steps,
                      endpoint=endpoint)
    t0 = time.time()
    try:
        if case["kind"] == "drop":
            with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
                f.write(json.dumps({"seed": case["seed"], "rules": [{"key": case["pattern"], "drop": case["rate"]}]}))
            opts.faults = f.name
            s = run(opts)
            os.unlink(f.name)
        elif case["kind"] in ("agent_kill", "coordinator_kill"):
            target = "agent1" if case["kind"] == "agent_kill" else "coordinator"
            hook = _killer(endpoint, target, 30)
            try:
                s = run(opts, on_started=hook)
            finally:
                if hasattr(hook, "bus"):
                    hook.bus.close()  # an open Zenoh session would keep the worker from exiting
        else:
            if os.geteuid() != 0:
                return {**case, "status": "skipped", "reason": "needs root", "criteria": []}
            s = _partition(case, max_steps)
    except Exception as exc:  # noqa: BLE001 - a failed case is a result
        return {**case, "status": "fail", "reason": f"{type(exc).__name__}: {exc}", "criteria": []}
    inj, det = s.get("faults_injected", {}), s.get("faults_detected", {})
    crit = [
        _criterion("collisions", 0, s["collision_rate"], "episodes with a platoon collision", s["collision_rate"] == 0),
        _criterion("episode completed", max_steps, s["steps"], "steps", s["steps"] == max_steps),
        _criterion("faults detected = injected", inj, det, "messages per kind", inj == det)
        if case["kind"] != "partition" else
        {"name": "faults detected = injected", "expected": inj, "actual": det, "units": "messages per kind "
         "(a partition loses messages that nobody injected: detected, not compared)", "status": "info"},
        {"name": "fallbacks", "expected": "-", "actual": s["fallbacks"], "units": "CAV-steps", "status": "info"},
        {"name": "deadline misses", "expected": "-", "actual": s["deadline_misses"], "units": "ticks",
         "status": "info"},
        {"name": "stand-ins", "expected": "-", "actual": s["stand_ins"], "units": "proposals", "status": "info"},
    ]
    status = "pass" if all(c["status"] != "fail" for c in crit) else "fail"
    return {**case, "status": status, "criteria": crit, "seconds": round(time.time() - t0, 1)}


def _killer(endpoint, target, at_step):
    def hook(group, run_id):
        from bench import protocol as P
        from bench.bus import Bus

        bus = Bus(endpoint, run_id, "campaign", "0")

        def on_state(msg, _k):
            if msg.step == at_step and not getattr(hook, "done", False):
                hook.done = True
                group.kill(target, signal.SIGKILL)
        bus.subscribe(bus.key("world", "state"), P.WorldState, on_state)
        hook.bus = bus
    return hook


def _partition(case, max_steps):
    import yaml

    from bench.deploy import deploy

    topo = yaml.safe_load(Path("configs/deploy/five_hosts.yaml").read_text())
    topo["run"].update(scenario=case["scenario"], seed=case["seed"], max_steps=max_steps)
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        yaml.safe_dump(topo, f)
    try:
        return deploy(f.name)
    finally:
        os.unlink(f.name)


def _pooled_case(args):
    return run_case(*args)


def campaign(scenarios=("traffic_accident", "human_interference"), seeds=(0,), max_steps: int = 150,
             workers: int | None = None, base_port: int = 18100, executor: str = "process",
             address: str | None = None) -> list[dict]:
    """Every case's result, in case order.  Each pooled case has its own router port and run id; on a Ray
    cluster the case runs where Ray places it (its port on that node)."""
    from tqdm import tqdm

    from bench.executors import run_tasks

    todo = cases(scenarios, seeds)
    results = []
    # partitions create network namespaces: run them one at a time, outside the pool
    pooled = [c for c in todo if c["kind"] != "partition"]
    serial = [c for c in todo if c["kind"] == "partition"]
    with tqdm(total=len(todo), desc="fault campaign", unit="case") as bar:
        for r in run_tasks(_pooled_case, [(c, base_port + 3 * i, max_steps) for i, c in enumerate(pooled)],
                           workers, executor, address):
            results.append(r)
            bar.update(1)
        for c in serial:
            results.append(run_case(c, base_port - 10, max_steps))
            bar.update(1)
    order = {id(c): i for i, c in enumerate(todo)}
    key = {(c["scenario"], c["seed"], c["case"]): i for i, c in enumerate(todo)}
    del order
    return sorted(results, key=lambda r: key[(r["scenario"], r["seed"], r["case"])])


def to_markdown(results, command: str) -> str:
    lines = [f"# Fault campaign\n\nMade with `{command}`.\n",
             "| scenario | seed | case | status | collisions | steps | injected | detected | fallbacks | "
             "deadline misses | stand-ins |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        c = {x["name"]: x["actual"] for x in r.get("criteria", [])}
        inj = c.get("faults detected = injected")
        lines.append(f"| {r['scenario']} | {r['seed']} | {r['case']} | {r['status']}"
                     f"{' (' + r['reason'] + ')' if r.get('reason') else ''} | {c.get('collisions', '-')} | "
                     f"{c.get('episode completed', '-')} | "
                     f"{_inj(r)} | {json.dumps(inj) if inj is not None else '-'} | {c.get('fallbacks', '-')} | "
                     f"{c.get('deadline misses', '-')} | {c.get('stand-ins', '-')} |")
    n = len(results)
    passed = sum(r["status"] == "pass" for r in results)
    skipped = sum(r["status"] == "skipped" for r in results)
    lines.append(f"\n{passed} of {n} cases pass, {skipped} skipped, {n - passed - skipped} fail.")
    return "\n".join(lines)


def _inj(r):
    for x in r.get("criteria", []):
        if x["name"] == "faults detected = injected":
            return json.dumps(x["expected"])
    return "-"


def main(args) -> int:
    scen = tuple(s for s in args.scenarios.split(",") if s)
    seeds = tuple(int(s) for s in args.seeds.split(",") if s)
    res = campaign(scen, seeds, args.max_steps, args.workers, executor=args.executor, address=args.address)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "campaign.json").write_text(json.dumps(res, indent=1, default=float))
    cmd = (f"bench faults campaign --scenarios {args.scenarios} --seeds {args.seeds} --max-steps {args.max_steps} "
           f"--out {args.out}")
    (out / "campaign.md").write_text(to_markdown(res, cmd) + "\n")
    print(to_markdown(res, cmd))
    return 0 if all(r["status"] != "fail" for r in res) else 1
