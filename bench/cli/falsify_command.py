"""``bench falsify``: its parser and command (``bench.experiments.falsify``)."""

from __future__ import annotations

from bench.cli.fault_commands import executor_args


def add_falsify(sub) -> None:
    f = sub.add_parser("falsify", help="search a scenario's parameters for collisions and property violations; "
                       "every collision kept as a scenario file that replays it")
    f.add_argument("--scenario", default=None, help="a scenario with a search block (configs/scenarios/)")
    f.add_argument("--policy", default="tricod", help="the agents' policy: tricod | rule | PKG.MODULE:NAME")
    f.add_argument("--projection", default="priority", help="identity (the unshielded actor) | priority | "
                   "exhaustive | PKG.MODULE:NAME")
    f.add_argument("--budget", type=int, default=100, help="search evaluations (the study's, over its runs)")
    f.add_argument("--seed", type=int, default=0, help="the optimiser's seed and the episodes' seeds")
    f.add_argument("--sampler", choices=("tpe", "cmaes", "random"), default="tpe", help="optuna's (cmaes: pip install "
                   "cmaes); random: plain random sampling of the same space, the yardstick of a search")
    f.add_argument("--shrink", type=int, default=3, help="move this many counterexamples back toward the nominal "
                   "scene while they still collide (2 bisection steps a parameter, extra to the budget)")
    f.add_argument("--outside-contract", action="store_true", help="search the scenario's outside_contract ranges "
                   "too (scenes beyond the shield's assumptions); their findings are reported apart")
    f.add_argument("--workers", type=int, default=None)
    f.add_argument("--out", default=None, help="the study (study.db), falsify.json, robustness.png, "
                   "counterexamples/")
    f.add_argument("--summary", default=None, metavar="DIR", help="write DIR/falsification.{md,json} from the "
                   "studies under DIR (DIR/*/falsify.json), running nothing")
    f.add_argument("--json", action="store_true")
    executor_args(f)
    f.set_defaults(func=_falsify)


def _falsify(args) -> int:
    from pathlib import Path

    from bench.experiments import falsify  # lazy: as every command, its module only when run

    if args.summary:
        falsify.write_summary(Path(args.summary))
        return 0
    if not (args.scenario and args.out):
        raise SystemExit("bench falsify: --scenario and --out are required (or --summary DIR)")
    return falsify.main(args)
