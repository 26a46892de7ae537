"""``bench analyze RUN.rrd [MORE.rrd ...]``: metrics recomputed from the recorded states.

For every episode of every recording the metrics of ``world.metrics`` are computed from
the logged states alone and compared with the metrics the run reported live; runs are
shown side by side; ``--csv`` exports the per-episode table and ``--png`` a picture of
each run (top view at a few instants, per-CAV speed and gap series).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from dashboards.rrd_read import RecordedRun, load_run
from world.metrics import ROLE_CAV, Trace, episode_metrics, platoon_gaps

TAB10 = ("blue", "orange", "green", "red", "purple", "brown", "pink", "grey", "olive", "cyan")  # matplotlib C0..C9
KEYS = ("avg_speed", "avg_headway", "leader_gap", "cohesion", "min_ttc", "max_drac", "collision", "passed")


def episode_trace(run: RecordedRun, ep: int) -> tuple[Trace, dict]:
    st, meta = run.episode(ep), run.meta(ep)
    trace = Trace(x=st["x"], y=st["y"], vx=st["vx"], lane=st["lane"].astype(int), crashed=st["crashed"].astype(bool),
                  active=st["active"].astype(bool), role=meta["role"].astype(int), length=meta["length"],
                  cav_cols=meta["cav_cols"].astype(int))
    hz = meta.get("hazard", np.array([np.nan, np.nan]))
    broken = [c for c in trace.cav_cols if not trace.active[-1, c] and not trace.crashed[-1, c]]
    kw = {"hazard_x": None if np.isnan(hz[0]) else float(hz[0]),
          "hazard_end_x": None if np.isnan(hz[1]) else float(hz[1]),
          "broken_col": int(broken[0]) if broken else None}
    return trace, kw


def analyze_run(path) -> list[dict]:
    run = load_run(path)
    out = []
    for ep in run.episode_ids():
        trace, kw = episode_trace(run, ep)
        m = episode_metrics(trace, **kw)
        live = run.live_metrics[ep] if ep < len(run.live_metrics) else {}
        row = {"run": str(path), "episode": ep, **{k: float(m[k]) for k in KEYS}}
        row.update({f"live_{k}": live.get(k) for k in KEYS})
        row["matches_live"] = all(live.get(k) is not None and _same(float(m[k]), float(live[k])) for k in KEYS)
        out.append(row)
    return out


def _same(a: float, b: float) -> bool:
    return a == b or (np.isnan(a) and np.isnan(b))


def side_by_side(results: dict[str, list[dict]]) -> str:
    names = list(results)
    lines = [f"{'metric':<14}" + "".join(f"{Path(n).name[:22]:>24}" for n in names)]
    for k in KEYS + ("matches_live",):
        cells = []
        for n in names:
            vals = [r[k] for r in results[n]]
            cells.append(f"{np.mean(vals):>24.3f}" if k != "matches_live" else f"{str(all(vals)):>24}")
        lines.append(f"{k:<14}" + "".join(cells))
    lines.append(f"{'episodes':<14}" + "".join(f"{len(results[n]):>24}" for n in names))
    return "\n".join(lines)


def write_csv(rows: list[dict], path: str | Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def picture(path, out, episode: int = 0) -> str:
    """A PNG of one recorded episode: top view at six instants (each CAV in its own colour,
    hatched once broken down) and per-CAV speed, lane and gap to the platoon predecessor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    run = load_run(path)
    trace, _ = episode_trace(run, episode)
    t_n = trace.steps
    fig = plt.figure(figsize=(14, 9))
    gs = fig.add_gridspec(3, 3, height_ratios=[1.2, 1.2, 1])
    role_color = {0: "0.65", 2: "tab:red"}
    cav_color = {int(c): f"C{i}" for i, c in enumerate(trace.cav_cols)}
    instants = np.linspace(0, t_n - 1, 6).astype(int)
    ax_top = fig.add_subplot(gs[0:2, :])
    lanes = int(trace.lane.max()) + 1 if trace.lane.size else 3
    for k, t in enumerate(instants):
        off = -k * (4 * lanes + 3)
        act = trace.active[t, trace.cav_cols]
        cols = trace.cav_cols[act] if act.any() else trace.cav_cols
        x0 = trace.x[t, cols].mean()  # centred on the active members (a broken leader stays behind)
        for ln in range(lanes + 1):
            ax_top.plot([-120, 180], [off + 4 * ln - 2] * 2, color="0.8", lw=0.8)
        for j in range(trace.x.shape[1]):
            dx = trace.x[t, j] - x0
            if not -118 < dx < 178:
                continue
            broken = trace.role[j] == ROLE_CAV and not trace.active[t, j]
            c = "magenta" if trace.crashed[t, j] else cav_color.get(j, role_color.get(int(trace.role[j]), "0.65"))
            y = 4 * (lanes - 1) - trace.y[t, j]  # lane 0 (y = 0) drawn at the top, as in the lane plot
            ax_top.add_patch(Rectangle((dx - trace.length[j] / 2, off + y - 1), trace.length[j], 2,
                                       facecolor=c, edgecolor="black" if broken else c, hatch="xxx" if broken else None,
                                       lw=0.8))
        ax_top.text(-118, off + 4 * lanes - 1.2, f"step {t}", fontsize=9)
    ax_top.set_xlim(-120, 180)
    ax_top.set_ylim(-(len(instants) - 1) * (4 * lanes + 3) - 3, 4 * lanes)
    ax_top.set_aspect("equal")
    names = ", ".join(f"CAV{i} {TAB10[i % len(TAB10)]}" for i in range(len(trace.cav_cols)))
    ax_top.set_title(f"{Path(path).name}, episode {episode}: top view ({names}; hatched: broken down; "
                     "HDV grey, stalled red, crashed magenta)", fontsize=10)
    ax_top.set_xlabel("x relative to the active members' centre [m] (one row per instant, lane 0 at the top)")
    ax_top.set_yticks([])
    ax_v, ax_l, ax_g = (fig.add_subplot(gs[2, i]) for i in range(3))
    gaps, _ = platoon_gaps(trace)
    for i, c in enumerate(trace.cav_cols):
        act = trace.active[:, c]
        ax_v.plot(np.where(act, trace.vx[:, c], np.nan), color=f"C{i}", label=f"CAV{i}")
        ax_v.plot(np.where(act, np.nan, trace.vx[:, c]), color=f"C{i}", ls=":")
        ax_l.plot(trace.lane[:, c] + 0.06 * (i - 1), color=f"C{i}", label=f"CAV{i}", drawstyle="steps-post")
    for k in range(gaps.shape[1]):
        ax_g.plot(gaps[:, k], color="0.3" if k == 0 else "0.6", label=f"follower {k + 1}")
    ax_v.set_ylabel("speed [m/s] (dotted: broken)")
    ax_l.set_ylabel("lane")
    ax_l.invert_yaxis()
    ax_g.set_ylabel("gap to platoon predecessor [m]\n(< 0: side by side in two lanes)")
    for a in (ax_v, ax_l, ax_g):
        a.set_xlabel("step")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return str(out)


def main(args) -> int:
    results = {p: analyze_run(p) for p in args.recordings}
    print(side_by_side(results))
    rows = [r for rs in results.values() for r in rs]
    if args.csv:
        write_csv(rows, args.csv)
        print(f"wrote {args.csv}")
    if args.png:
        for i, p in enumerate(args.recordings):
            out = Path(args.png) if len(args.recordings) == 1 else Path(args.png).with_suffix(f".{i}.png")
            print(f"wrote {picture(p, out)}")
    return 0 if all(r["matches_live"] for r in rows) else 1
