"""What the twin-world shield assumes and requires: a typed config and the stopping-distance rule.

The shield's margin is RSS-style (Shalev-Shwartz, Shammah, Shashua, "On a Formal Model of
Safe and Scalable Self-driving Cars", 2017, Definition 1): a follower keeps a gap from which
it can still stop if the vehicle ahead brakes at the most it physically can, after the
follower's response time.  ``required_gap`` is the exact worst case of the two braking
profiles (not only the stopping points, which understate it when the follower brakes
harder than the leader): the largest distance the follower closes in before both stand.

Values live in ``configs/shield.yaml``; this module has the defaults and their sources.
Pure computation: no transport, no simulator.
"""

from __future__ import annotations

import functools
from functools import cached_property
from pathlib import Path
from typing import Literal

import msgspec
import numpy as np

from world.config_files import config_file
from world.dimensions import CAV_ACC_MAX, CAV_BRAKE_MAX, DEFAULT_FREQUENCY, HDV_ACC_MAX
from world.typed_config import Config, ConfigError, Range, load, read_yaml

SHIELD_FILE = config_file("shield.yaml")


class ShieldConfig(Config, dict=True):  # dict: room for kernel_params, cached
    """Assumptions (what others can do) and requirements (what a CAV keeps) of the shield.

    Units: [m], [s], [m/s^2].
    """

    d_min: Range(float, 0.0, 20.0) = 2.0  # gap left when all have stopped
    response_hdv: Range(float, 0.0, 3.0) = 0.2  # CAV's response to an HDV
    response_mate: Range(float, 0.0, 3.0) = 1 / DEFAULT_FREQUENCY  # to a mate: next tick
    hdv_brake_max: Range(float, 0.5, 15.0) = HDV_ACC_MAX  # IDMVehicle.ACC_MAX
    cav_brake_max: Range(float, 0.5, 15.0) = CAV_BRAKE_MAX  # no more than a CAV can
    rear_brake: Range(float, 0.5, 15.0) = 6.0  # rear HDV brakes at least this
    rear_response: Range(float, 0.0, 3.0) = 0.2  # ... after this
    lane_change_done: Range(float, 0.01, 2.0) = 0.5  # |y - target| below: done
    s1_check_steps: Range(int, 1, 200) = 1  # margin look-ahead for S1 (LQR) commands
    # the elements, each of which can be switched off for an ablation (docs/twin.md)
    stopping_distance: bool = True  # off: the margin is the bare bumper gap less d_min
    emergency_brake: bool = True  # off: BRAKE is not among the options
    contact: Literal["rectangles", "circles"] = "rectangles"  # circles: three of radius width/2 per car
    lane_change_discipline: bool = True  # off: lane changes may be re-targeted, several at once

    def validate(self) -> None:
        if self.cav_brake_max > CAV_BRAKE_MAX:
            raise ConfigError(f"key 'cav_brake_max': {self.cav_brake_max} m/s^2 is more than a CAV can brake "
                             f"({CAV_BRAKE_MAX}, world.dimensions.CAV_BRAKE_MAX): the shield would assume a brake "
                             "that does not exist")

    def at_rate(self, dt: float) -> "ShieldConfig":
        """The shield for decisions every ``dt`` [s]: a CAV answers a mate no sooner than the next tick
        (``response_mate`` >= dt) and an HDV no sooner than two ticks (one to see it, one to act:
        ``response_hdv`` >= 2 dt).  At the configured 15 Hz both hold already (the same shield)."""
        mate, hdv = max(self.response_mate, dt), max(self.response_hdv, 2.0 * dt)
        if (mate, hdv) == (self.response_mate, self.response_hdv):
            return self
        return _at_rate(self, mate, hdv)

    @cached_property
    def kernel_params(self) -> np.ndarray:
        """The array the numba kernel reads (order fixed by ``agents.tricod.twin_kernel.P_*``), built once: the
        shield's values, then a CAV's command limits (``world.dimensions``: kernel parameters, not constants)."""
        return np.array([self.d_min, self.response_hdv, self.response_mate, self.hdv_brake_max,
                         self.cav_brake_max, self.rear_brake, self.rear_response, self.lane_change_done,
                         float(self.stopping_distance), float(self.contact == "rectangles"), CAV_ACC_MAX,
                         CAV_BRAKE_MAX], dtype=float)


@functools.lru_cache(maxsize=64)
def _at_rate(shield: ShieldConfig, mate: float, hdv: float) -> ShieldConfig:
    return msgspec.structs.replace(shield, response_mate=mate, response_hdv=hdv)  # one object per rate: its kernel
    # parameters built once


def load_shield(path: str | Path | None = None) -> ShieldConfig:
    """``configs/shield.yaml``, overridden key by key by the file ``path`` if given."""
    data = read_yaml(SHIELD_FILE)
    if path is None:
        return load(ShieldConfig, data, source=SHIELD_FILE)
    return load(ShieldConfig, data | read_yaml(path), source=Path(path))


DEFAULT_SHIELD = load_shield()
"""``configs/shield.yaml``: the shipped shield, and the contract of the world's scenarios (scripted brakes, cut-ins and
spawned scenes stay inside its assumptions) and of the referee (``world.metrics`` judges fault against it).  A run's
``--shield`` changes what the controller assumes (the coordinator, the world's held-tick check), never the scenes or
the verdict; every function of the method takes its shield as an argument."""


def closing_distance(v_f: float, v_l: float, rho: float, b_f: float, b_l: float) -> float:
    """Most distance [m] a follower at ``v_f`` closes on a leader at ``v_l`` when the leader brakes
    at ``b_l`` from now and the follower keeps its speed for ``rho`` then brakes at ``b_f``.

    The gap's rate of change is piecewise linear in time, so its minimum lies at a breakpoint
    (end of the response, either stop) or where the speeds meet; the maximum over those.
    """
    v_f, v_l = max(v_f, 0.0), max(v_l, 0.0)
    t_f = rho + v_f / b_f
    t_l = v_l / b_l
    times = [rho, t_f, t_l]
    if b_f > b_l:
        t_eq = (v_f - v_l + b_f * rho) / (b_f - b_l)
        if rho <= t_eq <= min(t_f, t_l):
            times.append(t_eq)
    best = 0.0
    for t in times:
        s_f = v_f * min(t, rho) + (_braked(v_f, b_f, t - rho) if t > rho else 0.0)
        best = max(best, s_f - _braked(v_l, b_l, t))
    return best


def _braked(v: float, b: float, t: float) -> float:
    """Distance covered in ``t`` seconds braking at ``b`` from ``v`` (standing after the stop)."""
    t = min(max(t, 0.0), v / b)
    return v * t - 0.5 * b * t * t


def required_gap(v_f: float, v_l: float, rho: float, b_f: float, b_l: float, d_min: float) -> float:
    """The bumper gap [m] a follower needs (``closing_distance`` + ``d_min``)."""
    return closing_distance(v_f, v_l, rho, b_f, b_l) + d_min
