"""The sub-commands of ``bench``: one parser function per command group, each command importing its module
lazily (``bench --help`` starts in a fraction of a second)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from bench.cli.fault_commands import add_faults
from bench.cli.falsify_command import add_falsify
from bench.cli.report_command import add_report
from bench.cli.fault_commands import executor_args as _executor_args
from bench.runtime.node_common import add_agent_arguments, add_node_arguments
from bench.runtime.run_options import add_arguments as add_run_arguments


def _run(args) -> int:
    from bench.orchestration.launcher import (
        LaunchError,
        RunInterrupted,
        format_summary,
        run,
    )
    from bench.runtime.run_options import from_args

    opts = from_args(args)
    try:
        summary = run(opts)
    except LaunchError as exc:
        print(f"bench run: {exc}", file=sys.stderr)
        return 1
    except RunInterrupted as stop:
        print(json.dumps({k: v for k, v in stop.summary.items() if k != "latency_ms"}, default=float)
              if args.json else format_summary(stop.summary))
        return 128 + stop.signum
    if args.json:
        print(json.dumps({k: v for k, v in summary.items() if k != "latency_ms"}, default=float))
    else:
        print(format_summary(summary))
    return 0


def _agent(args) -> int:
    from bench.runtime import agent_node

    return agent_node.run(args)


def _train(args) -> int:
    from agents.train_config import load_train_config
    from agents.training import train, train_task
    from bench.experiments.evaluate import parse_seeds

    cfg = load_train_config(args.config, n_envs=args.n_envs, reward=args.reward)
    seeds = parse_seeds(args.seeds) if args.seeds else [args.seed]
    if len(seeds) == 1 and args.executor == "process":
        out = train(args.algo, args.scenario, seeds[0], args.steps, args.out, cfg, density=args.density)
        print(f"bench train: wrote {out}")
        return 0
    from pathlib import Path

    from bench.orchestration.executors import run_tasks

    tasks = [(args.algo, args.scenario, s, args.steps, Path(args.out) / f"s{s}" if args.out else None, cfg,
              args.density) for s in seeds]
    for out in run_tasks(train_task, tasks, args.workers or len(seeds), args.executor, args.address):
        print(f"bench train: wrote {out}")
    return 0


def _certs(args) -> int:
    from bench.runtime.security import make_profiles

    files = make_profiles(args.out, args.n_cavs, args.endpoint)
    print(f"bench certs: wrote {len(files)} Zenoh profiles with mutual TLS and access control in {args.out}; "
          f"run: bench run --endpoint {args.endpoint} --zenoh-config {args.out}")
    return 0


def _formation(args) -> int:
    from bench.experiments import formation_report

    return formation_report.main(args)


def _plot(args) -> int:
    from dashboards.plots import plot

    for p in plot(args.runs, args.out):
        print(f"bench plot: wrote {p}")
    return 0


def _compare(args) -> int:
    from bench.experiments import compare

    return compare.main(args)


def _analyze(args) -> int:
    if args.collisions:
        from dashboards import collisions  # lazy: as every command, its module only when run

        return collisions.main(args)
    from dashboards import analyze

    return analyze.main(args)


def _replay(args) -> int:
    from dashboards import replay

    return replay.main(args)


def _export(args) -> int:
    from dashboards.mcap_export import export_mcap

    counts = export_mcap(args.recording, args.mcap)
    print(f"bench export: {args.mcap}: " + ", ".join(f"{ch} {n}" for ch, n in counts.items()))
    return 0


def _deploy(args) -> int:
    if args.emit == "compose":
        from bench.orchestration.compose import compose_file

        print(compose_file(args.topology), end="")
        return 0
    from bench.orchestration import deploy

    return deploy.main(args)


def _validate(args) -> int:
    from bench.orchestration.validate import validate_file

    print(validate_file(args.file))
    return 0


def _export_actor(args) -> int:
    from agents.checkpoints import TRAINED_DIR, load_model
    from agents.numpy_actor import export

    for ck in args.checkpoints or sorted(TRAINED_DIR.glob("tricod_*.zip")):
        print(f"{ck} -> {export(ck, load_model(ck, 'tricod').policy)}")
    return 0


def _eval(args) -> int:
    from bench.experiments import eval_cli

    return eval_cli.main(args)


def add_commands(sub) -> None:
    for add in (_add_perf, _add_eval, add_faults, add_report, add_falsify, _add_deploy, _add_recordings, _add_reports, _add_run,
                _add_nodes, _add_train):
        add(sub)


def _perf(args) -> int:
    if args.what == "world":
        from bench.perf.world import format_world, perf_world

        hdvs = tuple(int(h) for h in args.hdvs.split(","))
        res = perf_world(hdvs=hdvs, steps=args.steps)
        print(json.dumps(res) if args.json else format_world(res))
        return 0
    if args.what == "levelk":
        from bench.perf.world import format_levelk, perf_levelk

        res = perf_levelk(steps=args.steps)
        print(json.dumps(res) if args.json else format_levelk(res))
        return 0
    if args.what == "protocol":
        from bench.perf.codec import format_protocol, perf_protocol

        rows = perf_protocol(tuple(int(v) for v in args.vehicles.split(",")))
        print(json.dumps(rows) if args.json else format_protocol(rows))
        return 0
    from bench.perf import suite as perf

    return perf.main(args)


def _add_perf(sub) -> None:
    """bench perf."""
    pp = sub.add_parser("perf", help="benchmarks: world | levelk | loop | decide | twin | train | protocol")
    pp.add_argument("what", choices=["world", "levelk", "loop", "decide", "twin", "train", "protocol"])
    pp.add_argument("--json", action="store_true", help="one JSON object on stdout")
    pp.add_argument("--hdvs", default="20,40,60", help="perf world: HDV counts")
    pp.add_argument("--steps", type=int, default=300, help="perf world / levelk / decide: steps per measurement")
    pp.add_argument("--ticks", type=int, default=1000, help="perf loop: ticks")
    pp.add_argument("--projection", choices=["identity", "priority", "exhaustive"], default="identity",
                    help="perf loop: the coordinator's projection")
    pp.add_argument("--n-cavs", type=int, default=None, help="perf loop / decide: platoon size (3 / 10)")
    pp.add_argument("--links", choices=["direct", "routed"], default="direct",
                    help="perf loop: processes connected to each other, or every message through the router")
    pp.add_argument("--seed", type=int, default=0, help="perf loop: the first episode's seed (three episodes)")
    pp.add_argument("--rt-priority", type=int, default=0,
                    help="perf loop: every process under the SCHED_RR real-time scheduler at this priority")
    pp.add_argument("--vehicles", default="20,40,60", help="perf twin / protocol: scene sizes (vehicles + obstacles)")
    pp.add_argument("--horizons", default="15,30", help="perf twin: look-ahead steps T_n")
    pp.add_argument("--reps", type=int, default=20, help="perf twin: projections timed per row")
    pp.add_argument("--no-scaling", action="store_true", help="perf twin: skip the N = 3..10 scaling rows")
    pp.add_argument("--train-steps", type=int, default=2048, help="perf train: environment steps")
    pp.set_defaults(func=_perf)


def _add_eval(sub) -> None:
    """bench eval."""
    ev = sub.add_parser("eval", help="the paper's performance table for tricod, a DRL baseline, suplc, siplc")
    ev.add_argument("--scenarios", default=None,
                    help="comma-separated or all (the default; with --cross-density: traffic_accident)")
    ev.add_argument("--policies", default=None,
                    help="default tricod,ppo,suplc,siplc (with --cross-density: tricod,ppo)")
    ev.add_argument("--episodes", type=int, default=100)
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--workers", type=int, default=None)
    ev.add_argument("--out", default=None, help="write eval.md, eval.csv, eval.json here")
    ev.add_argument("--seeds", default=None, help="A-B or a comma-separated list (instead of --episodes/--seed)")
    ev.add_argument("--distributed", type=int, default=0, metavar="K",
                    help="also run TriCoD's first K seeds through bench run; exit 1 unless equal to in-process")
    ev.add_argument("--projection", default="priority", choices=["identity", "priority", "exhaustive"],
                    help="TriCoD's projection (ablations)")
    ev.add_argument("--shield", default=None, help="shield YAML for TriCoD (default configs/shield.yaml)")
    ev.add_argument("--training-seeds", default=None,
                    help="evaluate tricod and the DRL baselines with the shipped checkpoint of each of these "
                         "training seeds (A-B or a list; default: seed 0's), one row each, and report their mean "
                         "+- sd across the seeds")
    ev.add_argument("--cross-density", action="store_true",
                    help="trained at simple/medium/hard x applied at each (tricod and a DRL baseline, one scenario)")
    _executor_args(ev)
    ev.set_defaults(func=_eval)


def _add_deploy(sub) -> None:
    """bench deploy, bench validate."""
    d = sub.add_parser("deploy", help="run the bench with every process on its own emulated host (needs root)")
    d.add_argument("topology")
    d.add_argument("--json", action="store_true")
    d.add_argument("--emit", choices=["compose"], default=None,
                   help="print a compose file (one container per process) instead of running")
    d.set_defaults(func=_deploy)
    v = sub.add_parser("validate", help="check a topology, scenario, fault or training file before anything starts")
    v.add_argument("file")
    v.set_defaults(func=_validate)


def _add_recordings(sub) -> None:
    """bench analyze, bench replay, bench export."""
    an = sub.add_parser("analyze", help="recompute metrics from recordings, compare runs, export CSV/PNG")
    an.add_argument("recordings", nargs="+")
    an.add_argument("--csv", default=None)
    an.add_argument("--png", default=None)
    an.add_argument("--collisions", action="store_true", help="what happened before each collision: partner, "
                    "attribution and why, how the world executed the commands (fresh, held, fallback, brakes)")
    an.set_defaults(func=_analyze)
    rp = sub.add_parser("replay", help="re-drive the world from a recording's commands and check the states")
    rp.add_argument("recording")
    rp.set_defaults(func=_replay)
    ex = sub.add_parser("export", help="a recording as MCAP (Foxglove, ROS 2 tools): JSON messages with JSON Schema")
    ex.add_argument("recording")
    ex.add_argument("--mcap", required=True, help="the MCAP file to write")
    ex.set_defaults(func=_export)


def _add_reports(sub) -> None:
    """bench compare, bench plot, bench formation."""
    c = sub.add_parser("compare", help="DRL comparison table (reward, speed, headway) of the shipped policies")
    c.add_argument("--episodes", type=int, default=10)
    c.add_argument("--seed", type=int, default=1000)
    c.add_argument("--duration", type=float, default=20.0)
    c.add_argument("--out", default=None, help="also write the markdown table here")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=_compare)

    pl = sub.add_parser("plot", help="training curves (reward vs steps, mean +- std over seeds) to PNG")
    pl.add_argument("--runs", default="runs/train", help="folder of <algo>_<scenario>_s<seed> runs")
    pl.add_argument("--out", default="results/training")
    pl.set_defaults(func=_plot)

    f = sub.add_parser("formation", help="HIL cases (leader breakdown, static obstruction): dissolution and "
                                         "reformation steps; routine headway (FSM vs DRL)")
    f.add_argument("--policy", default="tricod")
    f.add_argument("--seeds", type=int, default=3)
    f.add_argument("--checkpoint", default=None, help="policy file (default: the shipped one)")
    f.add_argument("--json", action="store_true")
    f.set_defaults(func=_formation)


def _add_run(sub) -> None:
    """bench run, bench warmup."""
    r = sub.add_parser("run", help="run the distributed bench (router, world, agents, coordinator)")
    add_run_arguments(r)  # one per RunOptions field (bench.runtime.run_options)
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    r.set_defaults(func=_run)
    w = sub.add_parser("warmup", help="compile the numba kernels into their disk cache (once after an install: "
                       "the first bench run then starts in seconds, not after a minute of compiling)")
    w.set_defaults(func=_warmup)


def _warmup(args) -> int:
    import time

    from agents.tricod import scene_kernel, twin, twin_kernel
    from world import levelk
    from world.shield import load_shield

    twins = (twin_kernel.simulate, twin_kernel.priority_search, scene_kernel.window_rows, scene_kernel.ghost_rows,
             scene_kernel.cav_targets, scene_kernel.ahead_rows)
    for name, warm, kernels in (("twin world", lambda: twin.warm_up(load_shield()), twins),
                                ("Level-K look-ahead", levelk.warm_up, (levelk._rollout_kernel,))):
        t0 = time.perf_counter()
        warm()
        how = "compiled" if any(k.stats.cache_misses for k in kernels) else "loaded from the cache"
        print(f"bench warmup: {name} kernels {how} in {time.perf_counter() - t0:.1f} s "
              f"({kernels[0].stats.cache_path})")
    return 0


def _schema(args) -> int:
    from bench.runtime.protocol import SCHEMA_VERSION, TOPICS, json_schemas

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, schema in json_schemas().items():
        (out / f"{name}.schema.json").write_text(json.dumps(schema, indent=1) + "\n")
    topics = {"version": SCHEMA_VERSION, "prefix": "tricod/<run_id>/",
              "topics": {k: {"message": m, "flow": flow} for k, (m, flow) in TOPICS.items()},
              "liveliness": "tricod/<run_id>/alive/<role>/<id>"}
    (out / "topics.json").write_text(json.dumps(topics, indent=1) + "\n")
    print(f"bench schema: {len(TOPICS)} messages -> {out}")
    return 0


def _add_nodes(sub) -> None:
    """bench certs, bench agent, bench schema, bench export-actor."""
    ce = sub.add_parser("certs", help="mutual-TLS certificates + per-process Zenoh profiles with access control")
    ce.add_argument("--out", required=True, help="directory for ca.pem, <process>.pem/.key/.json5")
    ce.add_argument("--n-cavs", type=int, default=3)
    ce.add_argument("--endpoint", default="tls/127.0.0.1:7447", help="the router's TLS endpoint")
    ce.set_defaults(func=_certs)

    a = sub.add_parser("agent", help="start one agent process by hand (hardware in the loop)")
    add_node_arguments(a)  # every option of the agent node, as it defines them
    add_agent_arguments(a)
    a.set_defaults(func=_agent)

    sc = sub.add_parser("schema", help="write the JSON Schema of every wire message (docs/protocol.md), for clients "
                        "in any language")
    sc.add_argument("--out", required=True, help="directory for <Message>.schema.json and topics.json")
    sc.set_defaults(func=_schema)

    ex = sub.add_parser("export-actor", help="write a TriCoD checkpoint's actor as numpy weights (<name>.actor.npz), "
                        "which agent processes run without torch")
    ex.add_argument("checkpoints", nargs="*", help="checkpoint zips (default: the shipped TriCoD policies)")
    ex.set_defaults(func=_export_actor)


def _add_train(sub) -> None:
    """bench train."""
    t = sub.add_parser("train", help="train tricod | dqn | a2c | ppo | rppo")
    t.add_argument("--algo", required=True, choices=["tricod", "dqn", "a2c", "ppo", "rppo"])
    t.add_argument("--scenario", default="traffic_accident")
    t.add_argument("--density", default=None)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--steps", type=int, default=None, help="environment steps (default: the config's 1e5)")
    t.add_argument("--out", default=None)
    t.add_argument("--config", default=None, help="training YAML (default configs/train/default.yaml)")
    t.add_argument("--n-envs", type=int, default=None)
    t.add_argument("--reward", default=None,
                   help="training reward: configs/reward/<name>.yaml or a path (default: the config's, "
                        "crash_never_pays; paper = the paper's weights, under which a crash can pay)")
    t.add_argument("--seeds", default=None,
                   help="a sweep over training seeds (A-B or a comma-separated list), one task each; "
                        "with --out, seed s writes to OUT/s<s>")
    t.add_argument("--workers", type=int, default=None, help="parallel trainings of a sweep (default: one per seed)")
    _executor_args(t)
    t.set_defaults(func=_train)
