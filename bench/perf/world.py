"""``bench perf world``: steps/s of our world against stock highway-v0 on the same scene."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import world  # noqa: F401
from world.actions import CRUISE, TO_HIGHWAY_INDEX
from world.stock import stock_env_like

SPAWN_KM = 0.6  # spawn segment of the perf scene [km]


def scene_env(hdvs: int, n_cavs: int = 3, seed: int = 0):
    """A PlatoonEnv holding exactly ``hdvs`` HDVs around the platoon (no disturbances)."""
    lanes = 3
    density = (hdvs + n_cavs) / (SPAWN_KM * lanes)
    env = gym.make("tricod/Platoon-v0", scenario="human_interference", variant="aggressive_crowd",
                   overrides={"density": density, "n_cavs": n_cavs, "duration": 3600.0,
                              "spawn_behind": 200.0, "spawn_ahead": SPAWN_KM * 1000 - 200.0}).unwrapped
    env.reset(seed=seed)
    return env


def _time_steps(step, steps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - t0)


def perf_world(hdvs=(20, 40, 60), steps: int = 300, seed: int = 0) -> dict:
    ours, stock, counts = [], [], []
    for h in hdvs:
        env = scene_env(h, seed=seed)
        counts.append(len(env.road.vehicles) - env.n_cavs)
        ref = stock_env_like(env)
        act = np.full(env.n_cavs, CRUISE)
        stock_act = tuple(TO_HIGHWAY_INDEX[CRUISE] for _ in range(env.n_cavs))
        ours.append(_time_steps(lambda: env.step(act), steps))
        stock.append(_time_steps(lambda: ref.step(stock_act), steps))
    return {
        "hdvs": counts,
        "ours_steps_per_s": [round(x, 1) for x in ours],
        "stock_steps_per_s": [round(x, 1) for x in stock],
        "ratio": [round(a / b, 2) for a, b in zip(ours, stock)],
        "steps": steps,
    }


def format_world(res: dict) -> str:
    lines = ["world steps/s, 3 CAVs, 15 Hz (ours vs stock highway-v0, same scene, same run)",
             f"{'HDVs':>6} {'ours':>10} {'stock':>10} {'ratio':>7}"]
    for h, a, b, r in zip(res["hdvs"], res["ours_steps_per_s"], res["stock_steps_per_s"], res["ratio"]):
        lines.append(f"{h:>6} {a:>10.1f} {b:>10.1f} {r:>6.2f}x")
    return "\n".join(lines)


def perf_levelk(seeds=(0, 1, 2, 3), steps: int = 150) -> dict:
    """Steps/s of ``adversarial_levelk`` against its control ``adversarial_level0`` (the same scenes at level
    0), the platoon cruising for ``steps`` steps (or to its first crash) on each seed, in the same run; and
    how many Level-K decisions a step took on average."""
    act = np.full(3, CRUISE)
    out = {}
    for name in ("adversarial_levelk", "adversarial_level0"):
        env = gym.make("tricod/Platoon-v0", scenario=name).unwrapped
        n, elapsed, decisions = 0, 0.0, 0
        for s in seeds:
            env.reset(seed=s)
            t0 = time.perf_counter()
            for _ in range(steps):
                n += 1
                _, _, term, trunc, _ = env.step(act)
                if term or trunc:
                    break
            elapsed += time.perf_counter() - t0
            decisions += sum(len(getattr(v, "choices", ())) for v in env.road.vehicles)
        out[name] = {"steps": n, "steps_per_s": round(n / elapsed, 1), "decisions_per_step": round(decisions / n, 2)}
    out["ratio"] = round(out["adversarial_levelk"]["steps_per_s"] / out["adversarial_level0"]["steps_per_s"], 3)
    return out


def format_levelk(res: dict) -> str:
    k, c = res["adversarial_levelk"], res["adversarial_level0"]
    return "\n".join([
        "world steps/s with Level-K drivers vs the same scenes at level 0 (same run, platoon cruising)",
        f"  adversarial_levelk {k['steps_per_s']:>8.1f}  ({k['decisions_per_step']:.2f} Level-K decisions per step)",
        f"  adversarial_level0 {c['steps_per_s']:>8.1f}",
        f"  ratio {res['ratio']:.3f}x"])
