"""``bench falsify``: search a scenario's parameters for the platoon's failures, keep every counterexample.

The search space is the scenario file's ``search`` block (``world.search_space``); the objective is the robustness of
"always: no contact and TTC >= 1 s" (``world.robustness``), minimised by optuna (TPE or CMA-ES, seeded).  Trials go in
fixed-size batches, evaluated in parallel (``--executor process|ray``) and told in trial order, so both executors
give the same study.  The study lives in SQLite (``OUT/study.db``): a run resumes it, trials a crash left running are
queued again, evaluations of several runs add up.  Each collision is written as a scenario file
(``OUT/counterexamples/*.yaml``) that pins the scene, the seed, the policy, the projection and the checkpoint with
their hashes, and that ``bench run --scenario FILE --seed S --policy P --projection X`` replays; the first
``--shrink`` of them are first moved back toward the nominal scene while they still collide, and each one is
replayed once in-process to check it (shrinking and replays are extra to the budget, reported).

Every episode of a trial runs in-process, as ``bench eval`` runs it: the agents' policies (``tricod``, ``rule``, a
plug-in) through ``bench.runtime.inprocess`` (equal to a lockstep ``bench run``), the centralised baselines (the
DRL ones and the planners, unshielded: projection ``none``) in the environment; their counterexamples replay with
``bench eval --scenarios FILE``.  Network faults are not in the space: real time does not replay.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import msgspec
import numpy as np
import yaml

from bench.orchestration.executors import run_tasks
from world.scenario_config import load_scenario_file
from world.search_space import beyond_contract, load_search, nested
from world.shield import SHIELD_FILE

BASELINES = ("ppo", "a2c", "dqn", "rppo", "suplc", "siplc")  # centralised: no agents, no projection
BATCH = 4  # trials per batch (asked, evaluated in parallel, told in order)
CAP = 10.0  # robustness reported to the optimiser at most this (a scene with nothing near scores +inf)


def evaluate(task: dict) -> dict:
    """One trial's episode, in-process: its robustness, collision and attribution."""
    from bench.experiments.evaluate import _episodes  # lazy: each worker imports the world once
    from world.robustness import robustness

    beyond = {"outside_contract": True} if task.get("beyond") else {}
    shield = {} if task["policy"] in BASELINES else {"projection": task["projection"]}
    traces: list = []
    (ep,) = _episodes(task["policy"], task["scenario"], [task["seed"]], None, task["checkpoint"], shield,
                      variant=task["variant"], overrides=nested(task["params"]) | beyond, traces=traces)
    return {"number": task["number"], "robustness": robustness(traces[0]), "collision": bool(ep["collision"]),
            "at_fault": bool(ep["collision_at_fault"]), "min_ttc": float(ep["min_ttc"]), "steps": int(ep["steps"]),
            "outcome": ep.get("outcome", "")}


def _sha(path) -> str | None:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest() if path and Path(path).is_file() else None


class Workers:
    """Where a study's episodes run, for all its batches: one process pool for the study (a pool per batch of 4
    would spawn its interpreters again each time, which re-import the simulator and torch and warm the kernels:
    about 8 s a batch, more than half its episodes' time), or Ray through ``run_tasks``."""

    def __init__(self, workers: int | None, executor: str = "process", address: str | None = None):
        self.workers, self.executor, self.address, self.pool = workers, executor, address, None

    def __enter__(self) -> "Workers":
        if self.executor == "process":
            from concurrent.futures import ProcessPoolExecutor
            from multiprocessing import get_context

            self.pool = ProcessPoolExecutor(self.workers or os.cpu_count() or 2, mp_context=get_context("spawn"))
        return self

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)
            self.pool = None

    def run(self, tasks: list[dict]) -> list[dict]:
        """``evaluate`` of every task, in the tasks' order."""
        if self.pool is None:
            order = [t["number"] for t in tasks]
            return sorted(run_tasks(evaluate, tasks, self.workers, self.executor, self.address),
                          key=lambda r: order.index(r["number"]))
        return [f.result() for f in [self.pool.submit(evaluate, t) for t in tasks]]


def shrink(base: dict, params: dict, seed: int, nominal: dict, scenario: str, workers: Workers,
           steps: int = 2) -> tuple[dict, dict, int]:
    """Move each parameter back toward the nominal scene (bisection, ``steps`` per parameter) while the episode
    still collides: the counterexample nearest the nominal scene found.  Returns (params, result, evaluations)."""
    best, result, n = dict(params), None, 0
    for key in params:
        lo_fail, hi_ok = best[key], nominal[key]  # collides at lo_fail; hi_ok: toward the nominal (may pass)
        for _ in range(steps):
            trial = dict(best, **{key: (lo_fail + hi_ok) / 2})
            (r,) = workers.run([base | {"number": 0, "seed": seed, "params": trial,
                                        "beyond": beyond_contract(scenario, trial)}])
            n += 1
            if r["collision"]:
                lo_fail, best, result = trial[key], trial, r
            else:
                hi_ok = trial[key]
    if result is None:  # nothing moved: the search's own result stands
        (result,) = workers.run([base | {"number": 0, "seed": seed, "params": best,
                                         "beyond": beyond_contract(scenario, best)}])
        n += 1
    return best, result, n


def _portable(path) -> str | None:
    """A checkpoint's path as the file names it: relative to the project's packages where it lies among them
    (``agents/trained/...``, the same on every machine and install), else as given."""
    if not path:
        return None
    root = Path(__file__).resolve().parents[2]
    try:
        return str(Path(path).resolve().relative_to(root))
    except ValueError:
        return str(path)


def counterexample(out: Path, args, space, params: dict, seed: int, number: int, result: dict, checkpoint,
                   found: dict | None = None) -> Path:
    """The failing scene as a scenario file of one variant that pins what chose the run."""
    beyond = {"outside_contract": True} if beyond_contract(args.scenario, params) else {}
    cfg = load_scenario_file(args.scenario, overrides=nested(params) | beyond).variant(space.variant)
    base = {k: v for k, v in msgspec.to_builtins(cfg).items() if k not in ("name", "variant")}
    name = f"{args.scenario}-falsified-{args.policy.replace(':', '_')}-{args.projection}-t{number}"
    doc = {"name": name, "trained_on": args.scenario,
           "description": f"bench falsify counterexample: {result['outcome']} (robustness {result['robustness']:.3f})",
           "falsified": {"scenario": args.scenario, "variant": space.variant, "seed": seed, "policy": args.policy,
                         "projection": args.projection, "params": params, "trial": number,
                         "found": found,  # the search's point, before shrinking toward the nominal scene
                         "checkpoint": _portable(checkpoint), "checkpoint_sha256": _sha(checkpoint),
                         "shield_sha256": _sha(SHIELD_FILE), "at_fault": result["at_fault"],
                         "replay": (f"bench eval --scenarios FILE --policies {args.policy} --seeds {seed}"
                                    if args.policy in BASELINES else
                                    f"bench run --scenario FILE --seed {seed} --policy {args.policy} --projection "
                                    f"{args.projection}")},
           "base": base, "variants": {"falsified": {}}}
    path = out / "counterexamples" / f"{name}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def main(args) -> int:
    try:
        import optuna  # optional: pip install -e '.[falsify]'
        from optuna.trial import TrialState
    except ImportError:
        raise SystemExit("bench falsify: optuna is not installed; pip install -e '.[falsify]'") from None
    from agents.checkpoints import resolve_checkpoint  # lazy: torch-free, but only the search needs it

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    outside = bool(getattr(args, "outside_contract", False))
    space, point = load_search(args.scenario, outside)
    ranges = space.ranges(outside)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.policy in BASELINES:
        args.projection = "none"  # a centralised baseline decides for the platoon itself, unshielded
    drl = args.policy in BASELINES[:4]
    checkpoint = (str(resolve_checkpoint(None, args.scenario, algo=args.policy)) if args.policy == "tricod" or drl
                  else None)
    sampler = {"cmaes": lambda: optuna.samplers.CmaEsSampler(seed=args.seed, x0=point),
               "random": lambda: optuna.samplers.RandomSampler(seed=args.seed),
               "tpe": lambda: optuna.samplers.TPESampler(seed=args.seed)}[args.sampler]()
    name = f"{args.scenario}/{args.policy}/{args.projection}/{args.sampler}/{args.seed}"
    study = optuna.create_study(study_name=name + ("/outside_contract" if outside else ""),
                                storage=f"sqlite:///{out / 'study.db'}", sampler=sampler, direction="minimize",
                                load_if_exists=True)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):  # left by a crash: again
        study.enqueue_trial(t.params)
        study.tell(t.number, state=TrialState.FAIL)
    if not study.get_trials(deepcopy=False):
        study.enqueue_trial(point)  # the nominal scene first
    base = {"scenario": args.scenario, "variant": space.variant, "policy": args.policy,
            "projection": args.projection, "checkpoint": checkpoint}
    with Workers(args.workers, args.executor, args.address) as workers:
        search(study, args, ranges, outside, base, workers)
        return report(study, out, args, space, checkpoint, workers)


def search(study, args, ranges: dict, outside: bool, base: dict, workers: Workers) -> None:
    """Ask, evaluate and tell batches until the study holds ``args.budget`` completed evaluations."""
    from optuna.trial import TrialState

    while (done := len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))) < args.budget:
        trials = [study.ask() for _ in range(min(BATCH, args.budget - done))]
        tasks = [base | {"number": t.number, "seed": args.seed * 100_003 + t.number,
                         "params": {k: t.suggest_float(k, lo, hi) for k, (lo, hi) in ranges.items()}}
                 for t in trials]
        for task in tasks:
            task["beyond"] = outside and beyond_contract(args.scenario, task["params"])
        for t, task, r in zip(trials, tasks, workers.run(tasks)):  # in trial order: the same study on any executor
            for k in ("collision", "at_fault", "min_ttc", "outcome", "robustness"):
                t.set_user_attr(k, r[k])
            t.set_user_attr("seed", task["seed"])
            t.set_user_attr("beyond", task["beyond"])
            study.tell(t, min(r["robustness"], CAP))
        print(f"bench falsify: {done + len(trials)}/{args.budget} evaluations, min robustness "
              f"{study.best_value:.3f}", file=sys.stderr, flush=True)


def report(study, out: Path, args, space, checkpoint, workers: Workers) -> int:
    from optuna.trial import TrialState

    every = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    trials = [t for t in every if not t.user_attrs.get("beyond")]  # inside the shield's contract
    apart = [t for t in every if t.user_attrs.get("beyond")]
    failing = [t for t in every if t.user_attrs.get("collision")]
    cex, replays, shrink_evals = [], 0, 0
    base = {"scenario": args.scenario, "variant": space.variant, "policy": args.policy,
            "projection": args.projection, "checkpoint": checkpoint}
    for k, t in enumerate(failing):
        params, result, n = t.params, dict(t.user_attrs), 0
        if k < args.shrink:
            params, result, n = shrink(base, t.params, t.user_attrs["seed"],
                                       load_search(args.scenario, outside=set(t.params) - set(space.parameters)
                                                   != set())[1], args.scenario, workers)
            shrink_evals += n
        path = counterexample(out, args, space, params, t.user_attrs["seed"], t.number, result, checkpoint,
                              found=t.params if n else None)
        cex.append(str(path))
    for path in cex:  # replayed once from the file alone (the scene, seed, policy and projection it pins)
        doc = yaml.safe_load(Path(path).read_text())["falsified"]
        again = evaluate({"scenario": path, "variant": "falsified", "policy": doc["policy"], "checkpoint": checkpoint,
                          "projection": doc["projection"], "seed": doc["seed"], "params": {}, "number": -1})
        replays += 1
        if not again["collision"]:
            raise SystemExit(f"bench falsify: counterexample {path} does not replay to a collision")
    rob = [t.value for t in trials]
    summary = {"scenario": args.scenario, "policy": args.policy, "projection": args.projection,
               "sampler": args.sampler, "seed": args.seed,
               "outside_contract_searched": bool(apart) or bool(getattr(args, "outside_contract", False)),
               "evaluations": len(every), "collisions": sum(bool(t.user_attrs.get("collision")) for t in trials),
               "at_fault": sum(bool(t.user_attrs.get("collision") and t.user_attrs.get("at_fault")) for t in trials),
               "violations": sum(t.value < 0 for t in trials), "min_robustness": min(rob) if rob else None,
               "first_failure": next((i + 1 for i, t in enumerate(every) if t.user_attrs.get("collision")
                                 and not t.user_attrs.get("beyond")), None),
               "counterexamples": cex, "replays": replays, "shrink_evaluations": shrink_evals,
               "outside_contract": {"evaluations": len(apart),  # beyond the contract: not the shield's failures
                                    "collisions": sum(bool(t.user_attrs.get("collision")) for t in apart),
                                    "at_fault": sum(bool(t.user_attrs.get("collision") and t.user_attrs.get(
                                        "at_fault")) for t in apart),
                                    "min_robustness": min((t.value for t in apart), default=None)}}
    (out / "falsify.json").write_text(json.dumps(summary, indent=1) + "\n")
    if args.json:
        print(json.dumps(summary))
    else:
        o, low = summary["outside_contract"], summary["min_robustness"]
        print(f"{summary['evaluations']} evaluations: {summary['collisions']} collisions ({summary['at_fault']} at "
              f"fault), {summary['violations']} property violations, min robustness "
              f"{'-' if low is None else f'{low:.3f}'}" + (f"; beyond the shield's contract: {o['evaluations']} "
                                                          f"evaluations, {o['collisions']} collisions ({o['at_fault']}"
                                                          f" at fault)" if o["evaluations"] else ""))
    _plot([t.value for t in every], out / "robustness.png", summary)
    return 0


def write_summary(root: Path) -> list[dict]:
    """``root/falsification.{md,json}``: one row per study under ``root`` (its ``falsify.json``)."""
    runs = [json.loads(f.read_text()) | {"dir": f.parent.name} for f in sorted(root.glob("*/falsify.json"))]
    if not runs:
        raise SystemExit(f"bench falsify --summary: no */falsify.json under {root}")
    (root / "falsification.json").write_text(json.dumps(runs, indent=1) + "\n")
    lines = ["# Falsification\n", "Each row a study (`bench falsify`, its directory here): evaluations inside the "
             "shield's contract unless marked; *first failure*: evaluations to the first collision; *min "
             "robustness*: the lowest of \"always: no contact, TTC >= 1 s\" (negative: the property failed).\n",
             "| study | scenario | policy | projection | sampler | seed | evaluations | collisions | at fault | "
             "violations | min robustness | first failure | beyond the contract: evaluations / collisions / at fault |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        o = r.get("outside_contract") or {}
        low = r.get("min_robustness")
        lines.append(f"| {r['dir']} | {r['scenario']} | {r['policy']} | {r['projection']} | {r.get('sampler', '-')} | "
                     f"{r.get('seed', '-')} | {r['evaluations']} | {r['collisions']} | {r['at_fault']} | "
                     f"{r['violations']} | {'-' if low is None else f'{low:.3f}'} | {r.get('first_failure') or '-'} | "
                     + (f"{o['evaluations']} / {o['collisions']} / {o['at_fault']} |" if o.get("evaluations") else
                        "- |"))
    (root / "falsification.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return runs


def _plot(rob: list[float], path: Path, summary: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(np.arange(1, len(rob) + 1), rob, ".", ms=4, label="evaluation")
    ax.plot(np.arange(1, len(rob) + 1), np.minimum.accumulate(rob), "-", label="lowest so far")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(xlabel="evaluation", ylabel="robustness", title=f"{summary['scenario']}: {summary['policy']}, "
           f"projection {summary['projection']}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
