"""``bench eval``'s command line: the performance table, the cross-density table, the distributed check."""

from __future__ import annotations

import json
from pathlib import Path

from agents.plugins import load_policy, names_plugin
from bench.experiments import cross_density as cd
from bench.experiments.eval_distributed import compare_subset
from bench.experiments.eval_distributed import to_markdown as dist_md
from bench.experiments.evaluate import (
    DRL,
    SCENARIOS,
    across_training_seeds,
    evaluate,
    parse_seeds,
    seeds_markdown,
    to_markdown,
    write_csv,
)
from world.scenario_config import load_scenario_file
from world.shield import load_shield


def main(args) -> int:
    names = args.scenarios or ("traffic_accident" if args.cross_density else "all")
    scenarios = SCENARIOS if names == "all" else tuple(names.split(","))
    default = "tricod,ppo" if args.cross_density else "tricod,ppo,suplc,siplc"
    policies = tuple((args.policies or default).split(","))
    unknown = [p for p in policies if p not in ("tricod", "rule", "suplc", "siplc") + DRL and not names_plugin(p)]
    if unknown:
        raise SystemExit(f"bench eval: --policies: unknown {unknown}; choose among tricod, rule, suplc, siplc, "
                         f"{', '.join(DRL)}, or a plug-in (PKG.MODULE:NAME, agents.interface)")
    for p in policies:
        if names_plugin(p):
            load_policy(p)  # a clear error naming a plug-in that cannot load, before any worker starts
    for sc in scenarios:
        load_scenario_file(sc)  # a clear error naming an unknown scenario, before any worker starts
    if args.cross_density and len(scenarios) != 1:
        raise SystemExit("bench eval --cross-density: name one scenario with --scenarios (e.g. traffic_accident)")
    if args.distributed and "tricod" not in policies:
        raise SystemExit("bench eval: --distributed runs TriCoD through bench run; add tricod to --policies")
    seeds = parse_seeds(args.seeds) if args.seeds else list(range(args.seed, args.seed + args.episodes))
    what = f"--seeds {args.seeds}" if args.seeds else f"--episodes {args.episodes} --seed {args.seed}"
    out = Path(args.out) if args.out else None
    if args.cross_density:
        sc = scenarios[0]
        table = cd.cross_density(policies, sc, seeds, args.workers)
        md = cd.to_markdown(table, policies, sc, f"bench eval --cross-density --scenarios {sc} --policies "
                                                 f"{','.join(policies)} {what}")
        print(md)
        if out:
            cd.write(table, out, md)
        return 0
    shield = {}
    if args.shield or args.projection != "priority":
        shield = {"projection": args.projection} | ({"shield": load_shield(args.shield)} if args.shield else {})
        what += f" --projection {args.projection}" + (f" --shield {args.shield}" if args.shield else "")
    training = parse_seeds(args.training_seeds, "--training-seeds") if args.training_seeds else None
    if training is not None:
        if args.distributed:
            raise SystemExit("bench eval: --distributed compares the seed-0 policy; leave out --training-seeds")
        what += f" --training-seeds {args.training_seeds}"
    table = evaluate(policies, scenarios, seeds=seeds, workers=args.workers, shield=shield,
                     executor=args.executor, address=args.address, training_seeds=training)
    cmd = f"bench eval --scenarios {names} --policies {','.join(policies)} {what}"
    if args.distributed:
        cmd += f" --distributed {args.distributed}"
    md = to_markdown(table, cmd)
    if training is not None:
        md += "\n\n" + seeds_markdown(table, training)
    ok = True
    if args.distributed:
        rows = compare_subset(table, scenarios, seeds[:args.distributed])
        md += "\n\n" + dist_md(rows, cmd)
        ok = not any(r["differs"] for r in rows)
    print(md)
    if out:
        out.mkdir(parents=True, exist_ok=True)
        (out / "eval.md").write_text(md + "\n")
        write_csv(table, out / "eval.csv")
        summary = {sc: {p: {k: v for k, v in s.items() if k != "per_episode"} for p, s in r.items()}
                   for sc, r in table.items()}
        if training is not None:  # [mean, sd, seeds] per metric
            summary["across_training_seeds"] = across_training_seeds(table)
        (out / "eval.json").write_text(json.dumps(summary, indent=1))
    return 0 if ok else 1
