"""The real-time fault experiments' commands (``bench faults campaign --mode realtime``, ``bench faults sweep``):
the rows still missing run (``bench.experiments.realtime_faults``), then their tables and curves are written."""

from __future__ import annotations

import json
from pathlib import Path

from bench.experiments.campaign import parse_seeds
from bench.experiments.realtime_faults import (
    CASES,
    DELAYS_MS,
    LOSSES,
    campaign_rows,
    commits,
    load_rows,
    paired,
    run_rows,
    sweep_cell,
    sweep_rows,
)

SPEED_BOUND = 0.9  # the bound: average speed at least this share of the fault-free run's
DOMAIN = (0.3, 100)  # the bounds hold up to this loss and state -> command delay [ms]; beyond, the table says how far


def _bound(t: dict) -> str:
    broken = []
    if t["caused"] > 0:
        where = "; ".join(t.get("caused_outcomes") or [])
        broken.append(f"{t['caused']} caused" + (f" ({where})" if where else ""))
    if t["speed_ratio"] is not None and t["speed_ratio"] < SPEED_BOUND:
        lag = t.get("command_lag_max") or 0
        why = []
        if t.get("cleared") is not None and t.get("baseline_cleared") is not None and \
                t["cleared"] < t["baseline_cleared"]:
            why.append(f"cleared the hazard in {t['cleared']:.0%} of episodes, the pairs in {t['baseline_cleared']:.0%}")
        why.append(f"fallback {t['fallback_share']:.0%} of ticks" if t["fallback_share"] > 0.05
                   else f"commands up to {lag} ticks late" if lag >= 2
                   else f"{t['check_brakes']} check brakes" if t["check_brakes"] else f"held {t['held_share']:.0%}")
        if t.get("largest_drop"):
            why.append(f"largest drop {t['largest_drop']}")
        broken.append(f"speed {t['speed_ratio']:.2f}x < {SPEED_BOUND}x ({'; '.join(why)})")
    return "met" if not broken else "broken: " + ", ".join(broken)


def _age(t: dict) -> str:
    return "-" if t["state_age_p50_ms"] is None else f"{t['state_age_p50_ms']:.0f} / {t['state_age_p99_ms']:.0f}"


def write_campaign(out: Path, rows: list[dict], command: str, n_todo: int) -> list[dict]:
    table = paired(rows, lambda case: "baseline")
    (out / "campaign.json").write_text(json.dumps(table, indent=1) + "\n")
    lines = [f"# Real-time fault campaign\n\nMade with `{command}` and earlier runs of it that share its rows "
             f"(`rows.jsonl`: {len(rows)} rows, each a run of 5 seeds, run at commit {commits(rows)}; this command's "
             f"grid is {n_todo} rows; a rerun resumes).\n",
             "Every episode is paired with the fault-free real-time episode of its seed (*baseline*); *null* is a "
             "second fault-free run of the same seeds, the pairing's noise floor.  *caused*: collisions with the "
             "fault where its pair had none; *speed ratio*: mean speed against the pair's; *held*, *fallback*: "
             "shares of ticks executed from an earlier state's plan, or on the fallback; *stale*: proposals of "
             "an earlier tick reused; *state age*: at the coordinator's decision, p50 / p99 [ms].  Bounds: 0 "
             f"caused, speed ratio >= {SPEED_BOUND}.\n",
             "| scenario | case | seeds | collisions | caused | at fault | speed m/s | speed ratio | min TTC s | held "
             "| fallback | check brakes | stale | stand-ins | state age ms | bounds |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        base = t["case"] == "baseline"
        ratio = "-" if base or t["speed_ratio"] is None else f"{t['speed_ratio']:.3f}"
        lines.append(f"| {t['scenario']} | {t['case']} | {len(t['seeds'])} | {t['collisions']} | "
                     f"{'-' if base else t['caused']} | {t['at_fault']} | {t['speed']:.2f} | {ratio} | "
                     f"{t['min_ttc']:.2f} | {t['held_share']:.0%} | {t['fallback_share']:.0%} | {t['check_brakes']} | "
                     f"{t['stale_proposals']} | {t['stand_ins']} | {_age(t)} | {'-' if base else _bound(t)} |")
    (out / "campaign.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return table


def write_sweep(out: Path, rows: list[dict], command: str, n_todo: int, losses=LOSSES, delays=DELAYS_MS) -> list[dict]:
    table = paired(rows, lambda case: sweep_cell(0.0, 0))
    for t in table:
        t["collision_rate"] = round(t["collisions"] / max(len(t["seeds"]), 1), 3)
    (out / "sensitivity.json").write_text(json.dumps(table, indent=1) + "\n")
    lines = [f"# Real-time sensitivity to loss and delay\n\nMade with `{command}` (`rows.jsonl`: {len(rows)} rows, "
             f"each a run of 5 seeds, run at commit {commits(rows)}; the grid is {n_todo} rows; a rerun resumes).\n",
             "Loss on the four tick topics (state, observations, proposals, commands); delay = state -> command, half "
             "on the world's messages (state, observations), half on the commands.  Each cell paired with the "
             "fault-free cell (loss 0, delay 0) of the same seeds.  Cells: *caused* collisions / speed ratio; the "
             "state's age at the decision (p50 / p99 ms) in `sensitivity.json`.\n"]
    by = {(t["policy"], t["scenario"], t["loss"], t["delay_ms"]): t for t in table}
    for policy, scenario in sorted({(t["policy"], t["scenario"]) for t in table}):
        lines += [f"\n## {policy}, {scenario}\n", "| delay \\ loss | " + " | ".join(f"{lo:.0%}" for lo in losses) + " |",
                  "|---|" + "---|" * len(losses)]
        for d in delays:
            cells = []
            for lo in losses:
                t = by.get((policy, scenario, lo, d))
                cells.append("" if t is None else f"{t['caused']} / {t['speed_ratio']:.2f}")
            if any(cells):
                lines.append(f"| {d} ms | " + " | ".join(cells) + " |")
        broken = [t for t in table if (t["policy"], t["scenario"]) == (policy, scenario) and _bound(t) != "met"
                  and (t["loss"], t["delay_ms"]) != (0.0, 0)]
        lines.append("\nBounds (0 caused, speed ratio >= 0.9): " + ("met in every cell." if not broken else ""))
        for t in sorted(broken, key=lambda t: (t["delay_ms"], t["loss"])):
            inside = t["loss"] <= DOMAIN[0] and t["delay_ms"] <= DOMAIN[1]
            lines.append(f"- {t['loss']:.0%} loss, {t['delay_ms']} ms{'' if inside else ' (beyond 30 %, 100 ms)'}: "
                         f"{_bound(t)}")
    (out / "sensitivity.md").write_text("\n".join(lines) + "\n")
    _plot(out / "sensitivity.png", table, delays)
    print("\n".join(lines))
    return table


def _plot(path: Path, table: list[dict], delays=DELAYS_MS) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    policies = sorted({t["policy"] for t in table})
    for pi, policy in enumerate(policies):
        for d in delays:
            pts = [(t["loss"], t) for t in table if t["policy"] == policy and t["delay_ms"] == d]
            losses = sorted({lo for lo, _ in pts})
            if len(losses) < 2:
                continue
            rate = [sum(t["collisions"] for lo2, t in pts if lo2 == lo) / sum(len(t["seeds"]) for lo2, t in pts
                                                                           if lo2 == lo) for lo in losses]
            ratio = [sum(t["speed"] for lo2, t in pts if lo2 == lo) / sum(t["baseline_speed"] for lo2, t in pts
                                                                         if lo2 == lo) for lo in losses]
            style = dict(ls="-" if pi == 0 else "--", marker="o", label=f"{policy}, {d} ms")
            axes[0].plot(losses, rate, **style)
            axes[1].plot(losses, ratio, **style)
    axes[0].set(xlabel="loss on the tick topics", ylabel="collision rate", title="collisions (both scenarios)")
    axes[1].set(xlabel="loss on the tick topics", ylabel="speed / fault-free speed", title="speed ratio")
    axes[1].axhline(0.9, color="grey", lw=0.8)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main_campaign(args) -> int:
    out = Path(args.out)
    cases = [c for c in (args.cases or ",".join(CASES)).split(",") if c]
    unknown = sorted(set(cases) - set(CASES))
    if unknown:
        raise SystemExit(f"bench faults campaign --mode realtime: unknown case(s) {unknown}; known: {list(CASES)}")
    scen = [s for s in args.scenarios.split(",") if s]
    todo = campaign_rows(scen, parse_seeds(args.seeds), args.policy, cases)
    rows = [r for r in (load_rows(out) if args.tables_only else run_rows(todo, out, args.base_port, args.max_steps,
                                                                             args.rt_priority))
            if r["experiment"] == "campaign"]
    cmd = (f"bench faults campaign --mode realtime --scenarios {args.scenarios} --seeds {args.seeds} --policy "
           f"{args.policy}" + (f" --cases '{args.cases}'" if args.cases else "") + f" --out {args.out}"
           + (f" --rt-priority {args.rt_priority}" if args.rt_priority else ""))
    table = write_campaign(out, rows, cmd, len(todo))
    return 0 if all(t["caused"] == 0 for t in table if t["case"] not in ("baseline", "null")) else 1


def main_sweep(args) -> int:
    out = Path(args.out)
    scen = [s for s in args.scenarios.split(",") if s]
    policies = {args.policy: "grid"} | {p: "axes" for p in (args.axes_policies or "").split(",") if p}
    losses = tuple(float(x) for x in args.losses.split(","))
    delays = tuple(int(x) for x in args.delays.split(","))
    todo = sweep_rows(scen, parse_seeds(args.seeds), policies, losses, delays)
    rows = [r for r in (load_rows(out) if args.tables_only else run_rows(todo, out, args.base_port, args.max_steps,
                                                                             args.rt_priority))
            if r["experiment"] == "sweep"]
    cmd = (f"bench faults sweep --mode realtime --scenarios {args.scenarios} --seeds {args.seeds} --policy "
           f"{args.policy} --axes-policies {args.axes_policies} --losses {args.losses} --delays {args.delays} "
           f"--out {args.out}" + (f" --rt-priority {args.rt_priority}" if args.rt_priority else ""))
    write_sweep(out, rows, cmd, len(todo), losses, delays)
    return 0
