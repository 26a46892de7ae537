import warnings

import numpy as np

from dashboards.plots import load_runs, plot


def test_plot_writes_png_with_mean_and_std_over_seeds(tmp_path):
    for algo, seeds in (("tricod", 2), ("ppo", 1)):
        for s in range(seeds):
            d = tmp_path / "runs" / f"{algo}_traffic_accident_s{s}"
            d.mkdir(parents=True)
            steps = np.arange(1, 60) * 100
            rew = np.linspace(0, 10 + s, len(steps))
            lines = ["env_steps,episode_reward,episode_length,collision,avg_speed,avg_headway,time"]
            lines += [f"{a},{b},10,0,20,10,0" for a, b in zip(steps, rew)]
            (d / "progress.csv").write_text("\n".join(lines))
    runs = load_runs(tmp_path / "runs")
    assert len(runs["traffic_accident"]["tricod"]) == 2 and len(runs["traffic_accident"]["ppo"]) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no mean of an empty slice where no seed has a point yet
        out = plot(tmp_path / "runs", tmp_path / "png")
    data = open(out[0], "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
