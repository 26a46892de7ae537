"""A scenario's falsification search space (``bench falsify``): the ``search`` block of its YAML file.

    search:
      variant: cut_in_then_brake            # the scene searched around; its values are the nominal point
      parameters:                           # dotted keys of the variant's ScenarioConfig -> [low, high]
        disturbances.cut_in.at_s: [1.0, 10.0]
        disturbances.emergency_brake.decel: [2.0, 6.0]
      outside_contract:                     # ranges that may leave the shield's contract (--outside-contract only)
        disturbances.emergency_brake.decel: [2.0, 9.0]

Every range is checked at load: the key must name a number of the variant (its disturbance present), low <= high,
the nominal value inside, and the scenes at both corners must be valid scenario configs, which keeps
``parameters`` inside the shield's contract (an HDV's scripted brake no harder than ``hdv_brake_max``).  An
``outside_contract`` range must reach beyond it (else it belongs in ``parameters``); its nominal value is the
variant's too, and for a key in both it replaces the contract's range.  A point beyond the contract runs with the scene's
``outside_contract: true``; ``bench falsify`` reports its findings apart.  Pure configuration.
"""

from __future__ import annotations

from typing import Mapping

from world.scenario_config import ScenarioConfig, load_scenario_file
from world.typed_config import Config, ConfigError, load, read_yaml


class SearchSpace(Config):
    variant: str
    parameters: dict[str, tuple[float, float]]
    outside_contract: dict[str, tuple[float, float]] = {}

    def ranges(self, outside: bool) -> dict[str, tuple[float, float]]:
        """The searched ranges: the contract's, and with ``outside`` those that may leave it."""
        return self.parameters | (self.outside_contract if outside else {})


def nominal(cfg: ScenarioConfig, key: str):
    """The value of the dotted ``key`` in ``cfg`` (None when a part of it is absent)."""
    v = cfg
    for part in key.split("."):
        v = getattr(v, part, None)
        if v is None:
            return None
    return v


def nested(params: Mapping[str, float]) -> dict:
    """``{"a.b": 1}`` -> ``{"a": {"b": 1}}``: scenario overrides."""
    out: dict = {}
    for key, value in params.items():
        d = out
        *head, last = key.split(".")
        for part in head:
            d = d.setdefault(part, {})
        d[last] = value
    return out


def beyond_contract(scenario: str, params: Mapping[str, float]) -> bool:
    """Whether the scene at ``params`` leaves the shield's contract (valid only as ``outside_contract``)."""
    try:
        load_scenario_file(scenario, overrides=nested(params))
    except ConfigError:
        load_scenario_file(scenario, overrides=nested(params) | {"outside_contract": True})  # else: a real error
        return True
    return False


def load_search(scenario: str, outside: bool = False) -> tuple[SearchSpace, dict[str, float]]:
    """The scenario's search space and its nominal point (the variant's values; with ``outside``, also those of
    the ranges that may leave the shield's contract)."""
    f = load_scenario_file(scenario)
    raw = read_yaml(f.path).get("search")
    if raw is None:
        raise ConfigError(f"{f.path}: no 'search' block: bench falsify needs the scenario's search space")
    space = load(SearchSpace, raw, source=f.path, prefix="search")
    cfg = f.variant(space.variant) if space.variant in f.variants else None
    if cfg is None:
        raise ConfigError(f"{f.path}: key 'search.variant': {space.variant!r} is not a variant; {sorted(f.variants)}")
    point = {}
    for key, (lo, hi) in [*space.parameters.items(), *space.outside_contract.items()]:
        inside = key in space.parameters and (lo, hi) == space.parameters[key]
        where = f"{f.path}: key 'search.{'parameters' if inside else 'outside_contract'}.{key}'"
        v = nominal(cfg, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{where}: not a number of variant {space.variant!r} (value {v!r})")
        if not lo <= v <= hi:
            raise ConfigError(f"{where}: range [{lo}, {hi}] does not hold the nominal value {v}")
        for corner in (lo, hi):
            try:
                load_scenario_file(scenario, overrides=nested({key: corner}) | ({} if inside else
                                                                              {"outside_contract": True}))
            except ConfigError as exc:
                raise ConfigError(f"{where}: {corner} is not a valid scene: {exc}") from None
        if not inside and not any(beyond_contract(scenario, {key: c}) for c in (lo, hi)):
            raise ConfigError(f"{where}: [{lo}, {hi}] stays inside the shield's contract: put it under "
                              f"search.parameters")
        if inside or outside:
            point[key] = float(v)
    return space, point
