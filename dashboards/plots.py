"""``bench plot``: training curves (episode reward against steps, mean +- std over seeds) to PNG."""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path

import numpy as np

ALGO_ORDER = ("tricod", "ppo", "a2c", "dqn", "rppo")
LABELS = {"tricod": "TriCoD (ours)", "ppo": "PPO", "a2c": "A2C", "dqn": "DQN", "rppo": "RecurrentPPO"}


def load_runs(root: Path) -> dict:
    """{scenario: {algo: [(steps, reward) per seed]}} from ``<algo>_<scenario>_s<seed>/progress.csv``."""
    import pandas as pd

    out: dict = defaultdict(lambda: defaultdict(list))
    for d in sorted(Path(root).glob("*_s*")):
        m = re.match(r"(tricod|ppo|a2c|dqn|rppo)_(.+)_s(\d+)$", d.name)
        f = d / "progress.csv"
        if not m or not f.is_file():
            continue
        df = pd.read_csv(f)
        if len(df):
            out[m.group(2)][m.group(1)].append((df["env_steps"].to_numpy(), df["episode_reward"].to_numpy()))
    return out


def smooth_on_grid(steps, reward, grid, window: int = 20):
    r = np.convolve(reward, np.ones(window) / window, mode="valid") if len(reward) >= window else reward
    s = steps[len(steps) - len(r):]
    return np.interp(grid, s, r, left=np.nan, right=np.nan)


def plot(root: str | Path, out: str | Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = load_runs(Path(root))
    if not runs:
        raise FileNotFoundError(f"no training runs (<algo>_<scenario>_s<seed>/progress.csv) under {root}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    scen = sorted(runs)
    fig, axes = plt.subplots(1, len(scen), figsize=(5 * len(scen), 3.6), squeeze=False)
    for ax, sc in zip(axes[0], scen):
        for algo in ALGO_ORDER:
            seeds = runs[sc].get(algo)
            if not seeds:
                continue
            top = max(s[-1] for s, _ in seeds)
            grid = np.linspace(0, top, 200)
            ys = np.array([smooth_on_grid(s, r, grid) for s, r in seeds])
            some = ~np.all(np.isnan(ys), axis=0)  # before the first smoothed point of any seed: nothing to draw
            grid, ys = grid[some], ys[:, some]
            mean, std = np.nanmean(ys, axis=0), np.nanstd(ys, axis=0)
            ax.plot(grid, mean, label=f"{LABELS[algo]} ({len(seeds)} seed{'s' if len(seeds) > 1 else ''})")
            ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
        ax.set_title(sc)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("episode reward (20-episode mean)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "training_curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(str(path))
    return written
