"""``bench validate FILE``: check a deployment topology, scenario, fault plan, training, reward or shield config."""

from __future__ import annotations

from pathlib import Path

from msgspec.structs import fields

from agents.train_config import TrainConfig, load_reward, load_train_config
from bench.orchestration.deploy import load_topology
from bench.runtime.faults import load_faults
from world.scenario_config import load_scenario_file
from world.search_space import load_search
from world.shield import ShieldConfig, load_shield
from world.typed_config import ConfigError, read_yaml


def validate_file(path: str | Path) -> str:
    p = Path(path)
    data = read_yaml(p)
    if "hosts" in data:

        t = load_topology(p)
        return f"{p}: topology {t.name!r} OK: {len(t.hosts)} hosts, {len(t.partitions)} partition(s)"
    if "rules" in data:

        f = load_faults(p)
        return f"{p}: fault plan OK: {len(f.rules)} rule(s), seed {f.seed}"
    if "variants" in data or "base" in data:

        s = load_scenario_file(p)
        search = ""
        if "search" in data:  # bench falsify's search space, checked against the variant and the contract
            space, _ = load_search(str(p))
            search = f"; search space: {len(space.parameters)} parameters around {space.variant!r}" + (
                f" ({len(space.outside_contract)} beyond the contract with --outside-contract)"
                if space.outside_contract else "")
        return f"{p}: scenario {s.name!r} OK: variants {sorted(s.variants)}{search}"
    if "learning_rate" in data or "n_steps" in data or (data and set(data) <= {f.name for f in fields(TrainConfig)}):

        load_train_config(p)
        return f"{p}: training config OK"
    if "collision" in data or "headway" in data:

        w = load_reward(p)
        lo, _ = w.step_bounds(3, 8.0)
        margin = w.crash_margin(3, 3, 0.8, 8.0)
        return (f"{p}: reward OK: w_C {w.collision}; for 3 CAVs at gamma 0.8 a crash "
                + ("never pays" if margin > 0 else f"can pay (crash-free steps down to {lo:.2f})")
                + f" (margin {margin:.2f})")

    if data and set(data) <= {f.name for f in fields(ShieldConfig)}:
        sh = load_shield(p)
        return f"{p}: shield OK: d_min {sh.d_min} m, HDVs brake <= {sh.hdv_brake_max} m/s^2, CAVs {sh.cav_brake_max}"
    raise ConfigError(f"{p}: not a topology (hosts), fault plan (rules), scenario (base/variants), training, "
                      f"reward (collision/headway) or shield file")
