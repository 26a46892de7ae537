"""``bench faults campaign``: network and process faults, each paired with the fault-free run of the same seeds.

One case = one distributed run of every seed as consecutive episodes (``seed``, ``seed + 1``, ...; the
processes start once).  Cases: ``baseline`` (no fault); drop 10 / 30 / 50 % on each of world state, local
observations, proposals and commands; ``drop all 10%`` / ``30%`` (every topic at once); delay, duplicate, reorder
and corrupt on every topic; an agent, the coordinator and the router restarted at step 30 of every
episode; a network partition of an agent's host every few seconds (needs root: network namespaces);
the world killed mid-episode (the run must stop at once, naming it).

Each episode is paired with the baseline's episode of the same seed: "caused by the fault" = its
collision minus the baseline's.  Faults are counted per episode, key and kind by the publishers and
by the receivers; where a fault plan injects them, injected == detected is a criterion per episode.
``campaign.json`` keeps one row per (scenario, seed, case).  Each finished case is appended to
``cases.jsonl`` in the output directory as it ends; a restarted campaign skips the cases it finds there
(same scenario, case, seeds and policy) and removes the file once ``runs.json`` is written.
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import threading
import time
from pathlib import Path

from bench.experiments.progress import append_row, read_rows
from bench.orchestration.deploy import deploy
from bench.orchestration.executors import run_tasks
from bench.orchestration.launcher import LaunchError, RunOptions, run
from bench.runtime import protocol as P
from bench.runtime.bus import Bus
from world.config_files import config_file
from world.scenario_config import PAPER_SCENARIOS

TOPICS = {"state": "world/state", "obs": "world/obs/*", "proposal": "agent/*/proposal", "command": "coord/command"}
RATES = (0.1, 0.3, 0.5)
NETWORK = {"duplicate": {"duplicate": 0.1}, "reorder": {"reorder": 0.1}, "corrupt": {"corrupt": 0.05}}
RETRANSMIT_S = 0.03
RESTART_AT = 30  # step of every episode at which a process is restarted
PARTITION = {"host": "h-agent1", "every_s": 6.0, "duration_s": 1.0}
SCENARIOS = PAPER_SCENARIOS


def cases() -> list[dict]:
    """The grid of one scenario (the same for each)."""
    out = [{"case": "baseline", "kind": "baseline", "rules": []}]
    for name, pattern in TOPICS.items():
        for rate in RATES:
            out.append({"case": f"drop {name} {int(rate * 100)}%", "kind": "drop",
                        "rules": [{"key": pattern, "drop": rate}]})
    for rate in (0.1, 0.3):
        out.append({"case": f"drop all {int(rate * 100)}%", "kind": "drop",
                    "rules": [{"key": p, "drop": rate} for p in TOPICS.values()]})
    out.append({"case": "delay 5 ms", "kind": "delay",
                "rules": [{"key": TOPICS[t], "delay_ms": 5.0} for t in ("proposal", "command")]})
    for name, rule in NETWORK.items():
        out.append({"case": f"{name} {int(100 * next(iter(rule.values())))}%", "kind": name,
                    "rules": [{"key": p, **rule} for p in TOPICS.values()]})
    for target in ("agent1", "coordinator", "router"):
        out.append({"case": f"{target} restart", "kind": "restart", "target": target})
    out.append({"case": "partition", "kind": "partition"})
    out.append({"case": "world kill", "kind": "world_kill"})
    return out


def _restarter(endpoint, target, at_step):
    """on_started hook: restart ``target`` at ``at_step`` of every episode (in a thread: the world goes on)."""
    def hook(group, run_id):

        done: set = set()
        bus = Bus(endpoint, run_id, "campaign", "0")

        def on_state(msg, _k):
            if msg.step == at_step and msg.episode not in done:
                done.add(msg.episode)
                threading.Thread(target=group.restart, args=(target,), kwargs={"down_s": 0.5 * (target == "router")},
                                 daemon=True).start()
        bus.subscribe(bus.key("world", "state"), P.WorldState, on_state)
        hook.bus = bus
    return hook


def _world_killer(endpoint, at_step, out):
    """on_started hook: SIGKILL the world (not a planned fault: the run must stop and say so)."""
    def hook(group, run_id):

        bus = Bus(endpoint, run_id, "campaign", "0")

        def on_state(msg, _k):
            if msg.step == at_step and "t" not in out:
                out["t"] = time.monotonic()
                os.kill(group.procs["world"].pid, signal.SIGKILL)
        bus.subscribe(bus.key("world", "state"), P.WorldState, on_state)
        hook.bus = bus
    return hook


def _partition_run(scenario, seeds, policy):
    import yaml

    topo = yaml.safe_load(config_file("deploy", "six_hosts.yaml").read_text())
    topo["run"].update(scenario=scenario, seed=seeds[0], episodes=len(seeds), policy=policy, max_steps=None,
                       retransmit=RETRANSMIT_S)
    horizon = 30.0 * len(seeds)  # [s] more than the run lasts; cuts after its end are not made
    topo["partitions"] = [{"host": PARTITION["host"], "at_s": t, "duration_s": PARTITION["duration_s"]}
                          for t in _arange(3.0, horizon, PARTITION["every_s"])]
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        yaml.safe_dump(topo, f)
    try:
        return deploy(f.name)
    finally:
        os.unlink(f.name)


def _arange(a, b, step):
    out, t = [], a
    while t < b:
        out.append(round(t, 3))
        t += step
    return out


def run_case(scenario: str, case: dict, seeds: list[int], port: int, policy: str = "rule") -> dict:
    """One case over all seeds: its run summary (``summary``) or the reason it failed (``error``)."""

    endpoint = f"tcp/127.0.0.1:{port}"
    # lockstep: a lost message costs a retransmission, not a wrong result; re-sending after 30 ms (not 250)
    # keeps a 50 % loss case from idling for hours
    opts = RunOptions(scenario=scenario, seed=seeds[0], episodes=len(seeds), policy=policy, endpoint=endpoint,
                      retransmit=RETRANSMIT_S)
    t0 = time.time()
    out = {"scenario": scenario, **case, "seeds": list(seeds), "policy": policy}
    hook = None
    try:
        if case["kind"] == "partition":
            if os.geteuid() != 0:
                return {**out, "status": "skipped", "reason": "needs root"}
            out["summary"] = _partition_run(scenario, seeds, policy)
        elif case["kind"] == "world_kill":
            opts.episodes, killed = 1, {}
            hook = _world_killer(endpoint, RESTART_AT, killed)
            try:
                run(opts, on_started=hook)
                out["error"] = "the run went on after the world was killed"
            except LaunchError as exc:
                out["error"] = str(exc)
                t_kill = killed.get("t", exc.at)
                out["detected_after_s"] = round(exc.at - t_kill, 2)  # the unplanned exit noticed and named
                out["stopped_after_s"] = round(time.monotonic() - t_kill, 2)  # every process stopped, logs kept
        elif case["kind"] == "restart":
            hook = _restarter(endpoint, case["target"], RESTART_AT)
            out["summary"] = run(opts, on_started=hook)
        else:
            with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
                f.write(json.dumps({"seed": seeds[0], "rules": case["rules"]}))
            opts.faults = f.name
            try:
                out["summary"] = run(opts)
            finally:
                os.unlink(f.name)
    except Exception as exc:  # noqa: BLE001 - a failed case is a result
        out["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        if hook is not None and hasattr(hook, "bus"):
            hook.bus.close()  # an open Zenoh session would keep the worker from exiting
    out["seconds"] = round(time.time() - t0, 1)
    if "summary" in out:
        # the per-tick latencies are not kept; the per-process split of the detected faults is (a few keys per
        # process: it names the receiver of a loss that no rule injected)
        out["summary"] = {k: v for k, v in out["summary"].items() if k != "latency_ms"}
    return out


def rows(results: list[dict]) -> list[dict]:
    """One row per (scenario, seed, case), each episode paired with the baseline's of the same seed."""
    base = {}
    for r in results:
        if r["kind"] == "baseline" and "summary" in r:
            for e in r["summary"]["per_episode"]:
                base[(r["scenario"], e["seed"])] = (int(e["collision"]), e["reward"])
    out = []
    for r in results:
        s = r.get("summary") or {}
        eps = {e["seed"]: (i, e) for i, e in enumerate(s.get("per_episode", []))}
        compare = r["kind"] in ("drop", "duplicate", "reorder", "corrupt", "delay")
        for seed in (r["seeds"][:1] if r["kind"] == "world_kill" else r["seeds"]):
            row = {"scenario": r["scenario"], "seed": seed, "case": r["case"], "kind": r["kind"],
                   "policy": r["policy"], "baseline_collisions": base.get((r["scenario"], seed), (None,))[0]}
            if r["kind"] == "world_kill":
                found = r.get("detected_after_s")
                ok = "world server exited with code" in r.get("error", "") and found is not None and found <= 2.0
                out.append({**row, "collisions": None, "injected": {}, "detected": {}, "caused": None,
                            "detected_after_s": found, "stopped_after_s": r.get("stopped_after_s"),
                            "error": r.get("error", ""),
                            "status": "pass" if ok else "fail"})
                continue
            if seed not in eps:
                out.append({**row, "collisions": None, "injected": {}, "detected": {}, "caused": None,
                            "status": r.get("status", "fail"), "error": r.get("error", r.get("reason", "no episode"))})
                continue
            i, e = eps[seed]
            faults = s.get("faults_by_episode", {}).get(str(i), {"injected": {}, "detected": {}})
            c = int(e["collision"])
            caused = None if row["baseline_collisions"] is None else c - row["baseline_collisions"]
            equal = faults["injected"] == faults["detected"]
            ok = (caused is None or caused <= 0) and (equal or not compare)
            same = (r["scenario"], seed) in base and e["reward"] == base[(r["scenario"], seed)][1]
            out.append({**row, "collisions": c, "caused": caused, "injected": faults["injected"],
                        "detected": faults["detected"], "injected_equals_detected": equal if compare else None,
                        "steps": e["steps"], "identical_to_baseline": same, "status": "pass" if ok else "fail"})
    return out


def _total(d: dict) -> int:
    return sum(n for kinds in d.values() for n in kinds.values())


def to_markdown(results: list[dict], table: list[dict], command: str) -> str:
    lines = [f"# Fault campaign\n\nMade with `{command}`.\n",
             "Each case is one distributed run of all seeds (consecutive episodes); each episode is paired with the "
             "baseline's episode of the same seed. *caused* = collisions with the fault minus collisions without it, "
             "summed over seeds where positive. *injected = detected* is compared per episode, key and kind. "
             "*same* = episodes whose reward equals the baseline's to the last bit (the same trajectory).\n",
             "| scenario | case | seeds | collisions | baseline | caused | same | injected | detected | equal per key | "
             "fallback steps | stand-ins | deadline misses | status |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    by = {}
    for row in table:
        by.setdefault((row["scenario"], row["case"]), []).append(row)
    for r in results:
        rs = by.get((r["scenario"], r["case"]), [])
        s = r.get("summary") or {}
        coll = [x["collisions"] for x in rs if x["collisions"] is not None]
        basec = [x["baseline_collisions"] for x in rs if x["collisions"] is not None and x["baseline_collisions"] is not None]
        caused = sum(max(0, x["caused"]) for x in rs if x["caused"] is not None)
        eq = [x.get("injected_equals_detected") for x in rs if x.get("injected_equals_detected") is not None]
        same = [x["identical_to_baseline"] for x in rs if "identical_to_baseline" in x]
        status = "pass" if rs and all(x["status"] == "pass" for x in rs) else (rs[0]["status"] if rs else "fail")
        note = ""
        if r["kind"] == "world_kill":
            note = (f" (detected {rs[0].get('detected_after_s')} s, all stopped {rs[0].get('stopped_after_s')} s "
                    "after the kill)") if rs else ""
        elif r.get("error"):
            note = f" ({r['error'].splitlines()[0][:120]})"
        lines.append(
            f"| {r['scenario']} | {r['case']} | {len(rs)} | {sum(coll) if coll else '-'} | {sum(basec) if basec else 0} "
            f"| {caused if coll else '-'} | {f'{sum(same)}/{len(same)}' if same else '-'} | "
            f"{_total(s.get('faults_injected_by_key', {}))} | "
            f"{_total(s.get('faults_detected_by_key', {}))} | {f'{sum(eq)}/{len(eq)}' if eq else '-'} | "
            f"{s.get('fallback_steps', '-')} | {s.get('stand_ins', '-')} | {s.get('deadline_misses', '-')} | "
            f"{status}{note} |")
    n = len(table)
    passed = sum(x["status"] == "pass" for x in table)
    lines.append(f"\n{passed} of {n} rows (scenario, seed, case) pass, "
                 f"{sum(x['status'] == 'skipped' for x in table)} skipped.")
    return "\n".join(lines)


PROGRESS = "cases.jsonl"  # a campaign's finished cases, while it runs (resumed from; removed at its end)


def _case_key(r: dict) -> tuple:
    return (r["scenario"], r["case"], tuple(r["seeds"]), r["policy"])


def finished_cases(out: Path | None) -> list[dict]:
    """The cases a campaign writing to ``out`` finished before it stopped (``out/cases.jsonl``)."""
    return read_rows(out / PROGRESS) if out is not None else []


def campaign(scenarios=SCENARIOS, seeds=tuple(range(20)), policy: str = "rule", workers: int | None = None,
             base_port: int = 18100, executor: str = "process", address: str | None = None,
             only: tuple[str, ...] = (), out: Path | None = None) -> list[dict]:
    """Every case's result in grid order.  Pooled cases have their own router port; partitions create
    network namespaces of fixed addresses, so they run one at a time after the pool.  With ``out``, each
    finished case is appended to ``out/cases.jsonl`` and the cases found there are not run again."""
    from tqdm import tqdm

    todo = [(sc, c) for sc in scenarios for c in cases() if not only or c["case"] in only or c["kind"] == "baseline"]
    done = {_case_key(r): r for r in finished_cases(out)}
    results = [done[k] for sc, c in todo if (k := (sc, c["case"], tuple(seeds), policy)) in done]
    left = [(sc, c) for sc, c in todo if (sc, c["case"], tuple(seeds), policy) not in done]
    pooled = [t for t in left if t[1]["kind"] != "partition"]
    serial = [t for t in left if t[1]["kind"] == "partition"]
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)

    def finished(r: dict) -> None:
        results.append(r)
        bar.update(1)
        if out is not None:
            append_row(out / PROGRESS, r)

    with tqdm(total=len(todo), initial=len(results), desc="fault campaign", unit="case") as bar:
        tasks = [(sc, c, list(seeds), base_port + 3 * i, policy) for i, (sc, c) in enumerate(pooled)]
        for r in run_tasks(_pooled_case, tasks, workers, executor, address):
            finished(r)
        for sc, c in serial:
            finished(run_case(sc, c, list(seeds), base_port - 10, policy))
    order = {(sc, c["case"]): i for i, (sc, c) in enumerate(todo)}
    return sorted(results, key=lambda r: order[(r["scenario"], r["case"])])


def _pooled_case(args):
    return run_case(*args)


def parse_seeds(text: str) -> list[int]:
    """``0-19`` or ``0,1,5``."""
    out = []
    for part in text.split(","):
        if "-" in part.strip("-"):
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def report(out: Path, command: str) -> list[dict]:
    """Rows and markdown again from a campaign's ``runs.json`` (after a change of the report, no rerun)."""
    res = json.loads((out / "runs.json").read_text())
    table = rows(res)
    (out / "campaign.json").write_text(json.dumps(table, indent=1, default=float))
    md = to_markdown(res, table, command)
    (out / "campaign.md").write_text(md + "\n")
    print(md)
    return table


def main(args) -> int:
    if args.report_only:
        out = Path(args.report_only)
        cmd = json.loads((out / "runs.json").read_text())[0].get("command", "bench faults campaign")
        table = report(out, cmd)
        return 0 if all(x["status"] != "fail" for x in table) else 1
    scen = tuple(s for s in args.scenarios.split(",") if s)
    seeds = parse_seeds(args.seeds)
    only = tuple(c for c in (args.cases or "").split(",") if c)
    known = {c["case"] for c in cases()}
    if set(only) - known:
        raise SystemExit(f"bench faults campaign: unknown case(s) {sorted(set(only) - known)}; known: {sorted(known)}")
    out = Path(args.out)
    res = campaign(scen, seeds, args.policy, args.workers, base_port=args.base_port, executor=args.executor,
                   address=args.address, only=only, out=out)
    cmd = (f"bench faults campaign --scenarios {args.scenarios} --seeds {args.seeds} --policy {args.policy}"
           + (f" --cases '{args.cases}'" if args.cases else "") + f" --out {args.out}")
    (out / "runs.json").write_text(json.dumps([{**r, "command": cmd} for r in res], default=float))
    (out / PROGRESS).unlink(missing_ok=True)  # runs.json holds them all now
    table = report(out, cmd)
    return 0 if all(x["status"] != "fail" for x in table) else 1
