"""``bench validate FILE``: check a deployment topology, scenario, fault plan or training config."""

from __future__ import annotations

from pathlib import Path

from world.typed_config import ConfigError, read_yaml


def validate_file(path: str | Path) -> str:
    p = Path(path)
    data = read_yaml(p)
    if "hosts" in data:
        from bench.deploy import load_topology

        t = load_topology(p)
        return f"{p}: topology {t.name!r} OK: {len(t.hosts)} hosts, {len(t.partitions)} partition(s)"
    if "rules" in data:
        from bench.faults import load_faults

        f = load_faults(p)
        return f"{p}: fault plan OK: {len(f.rules)} rule(s), seed {f.seed}"
    if "variants" in data or "base" in data:
        from world.scenario_config import load_scenario_file

        s = load_scenario_file(p)
        return f"{p}: scenario {s.name!r} OK: variants {sorted(s.variants)}"
    if "learning_rate" in data or "n_steps" in data:
        from agents.train_config import load_train_config

        load_train_config(p)
        return f"{p}: training config OK"
    raise ConfigError(f"{p}: not a topology (hosts), fault plan (rules), scenario (base/variants) or training file")
