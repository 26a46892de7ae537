"""``bench falsify``: its parser and command (``bench.experiments.falsify``)."""

from __future__ import annotations

from bench.cli.fault_commands import executor_args


def add_falsify(sub) -> None:
    f = sub.add_parser("falsify", help="search a scenario's parameters for collisions and property violations; "
                       "every collision kept as a scenario file that replays it")
    f.add_argument("--scenario", required=True, help="a scenario with a search block (configs/scenarios/)")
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
    f.add_argument("--out", required=True, help="the study (study.db), falsify.json, robustness.png, "
                   "counterexamples/")
    f.add_argument("--json", action="store_true")
    executor_args(f)
    f.set_defaults(func=_falsify)


def _falsify(args) -> int:
    from bench.experiments import falsify  # lazy: as every command, its module only when run

    return falsify.main(args)
