"""User policies: found by name (``PKG.MODULE:NAME`` or the ``tricod_bench.policies`` entry-point group), built,
and contained (``Guarded``: a failing call gets the tick's stand-in, counted, the platoon goes on).

The interface a plug-in implements is ``agents.interface``.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import threading
import time
from importlib import metadata

import numpy as np

from agents.interface import ACC_MAX, BRAKE, BRAKE_MAX, CRUISE_PROBS, N_ACTIONS, Scene
from world.typed_config import ConfigError

GROUPS = {"policy": "tricod_bench.policies", "projection": "tricod_bench.projections"}  # entry-point groups
GROUP = GROUPS["policy"]
BUILTIN = {"policy": ("cruise", "rule", "random", "tricod", "lqr"),
           "projection": ("identity", "priority", "exhaustive")}
METHOD = {"policy": "probs", "projection": "project"}  # what each kind must have


class PluginError(ConfigError):
    """A plug-in that cannot be found, imported or built; the message names it."""


def is_plugin(name: str, kind: str = "policy") -> bool:
    return name not in BUILTIN[kind]


def names_plugin(name: str, kind: str = "policy") -> bool:
    """``name`` is a plug-in's: ``PKG.MODULE:NAME``, or registered by an installed package."""
    return ":" in name or name in registered(kind)


def registered(kind: str = "policy") -> dict[str, metadata.EntryPoint]:
    """The plug-ins installed packages register (``tricod_bench.policies`` / ``.projections``), by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=GROUPS[kind])}


def _target(name: str, kind: str):
    """What ``name`` names: ``PKG.MODULE:NAME`` imported, or a registered entry point loaded."""
    flag = f"--{kind}"
    if ":" in name:
        module, _, attr = name.partition(":")
        if not module or not attr:
            raise PluginError(f"{flag} {name!r}: expected PKG.MODULE:NAME")
        try:
            mod = importlib.import_module(module)
        except Exception as exc:  # noqa: BLE001 - user code: whatever it raises, named
            raise PluginError(f"{flag} {name}: cannot import {module!r}: {type(exc).__name__}: {exc} "
                              f"(is it on PYTHONPATH?)") from None
        try:
            return getattr(mod, attr)
        except AttributeError:
            raise PluginError(f"{flag} {name}: module {module!r} ({getattr(mod, '__file__', '?')}) has no "
                              f"{attr!r}") from None
    eps = registered(kind)
    if name in eps:
        try:
            return eps[name].load()
        except Exception as exc:  # noqa: BLE001
            raise PluginError(f"{flag} {name}: entry point {eps[name].value!r} ({GROUPS[kind]}) fails to load: "
                              f"{type(exc).__name__}: {exc}") from None
    raise PluginError(f"unknown {kind} {name!r}; built-in: {list(BUILTIN[kind])}; installed ({GROUPS[kind]}): "
                      f"{sorted(eps)}; or PKG.MODULE:NAME")


def check_registered(kind: str = "policy") -> None:
    """An installed plug-in may not take a built-in's name."""
    eps = registered(kind)
    clash = sorted(set(eps) & set(BUILTIN[kind]))
    if clash:
        raise PluginError(f"installed {kind} plug-ins {[f'{n} = {eps[n].value}' for n in clash]} ({GROUPS[kind]}) "
                          f"take the name of a built-in; rename them")


def load_plugin(name: str, kind: str = "policy"):
    """The plug-in ``name`` of ``kind``, built (a class with no arguments, or a factory of no arguments)."""
    check_registered(kind)
    target = _target(name, kind)
    try:
        obj = target() if callable(target) else target
    except Exception as exc:  # noqa: BLE001
        raise PluginError(f"--{kind} {name}: building it raised {type(exc).__name__}: {exc}") from None
    if not callable(getattr(obj, METHOD[kind], None)):
        raise PluginError(f"--{kind} {name}: {obj!r} has no {METHOD[kind]}() method (agents.interface)")
    return obj


def load_policy(name: str):
    return load_plugin(name, "policy")


def _reset(plugin, seed: int) -> str:
    """``plugin.reset(seed)`` where it has one; what it raised, or ""."""
    try:
        reset = getattr(plugin, "reset", None)
        if reset is not None:
            reset(seed)
        return ""
    except Exception as exc:  # noqa: BLE001
        return f"reset raised {type(exc).__name__}: {exc}"


class Guarded:
    """A plug-in policy whose every call is checked: ``probs`` -> (5 probabilities, error or ""), ``accel`` ->
    (an acceleration or None, error or "").  The first error of each kind is printed with the plug-in's name."""

    def __init__(self, policy, name: str, vid: int, hang_s: float | None = None):
        self.policy, self.name, self.vid = policy, name, vid
        self.errors = 0
        self.first_error = ""
        self._seen: set[str] = set()
        self._call: tuple[str, float] | None = None  # the call under way and its start (the watchdog's)
        if hang_s:
            threading.Thread(target=self._watch, args=(hang_s,), daemon=True, name="plugin-watchdog").start()

    def _watch(self, hang_s: float) -> None:
        """End the process when a call has not returned after ``hang_s``: a hung plug-in cannot be interrupted
        (a Python thread is not killed), and its agent answering no tick would stall a lockstep run."""
        while True:
            time.sleep(min(0.25, hang_s / 4))
            call = self._call
            if call is not None and time.monotonic() - call[1] > hang_s:
                msg = (f"policy {self.name} (CAV {self.vid}): {call[0]} has not returned after {hang_s:g} s (a hung "
                       "plug-in, --plugin-timeout): the agent ends")
                print(f"agent {self.vid}: {msg}", file=sys.stderr, flush=True)
                os._exit(3)

    def _timed(self, what: str, fn, *args):
        self._call = (what, time.monotonic())
        try:
            return fn(*args)
        finally:
            self._call = None

    def _fail(self, what: str) -> str:
        msg = f"policy {self.name} (CAV {self.vid}): {what}"
        self.errors += 1
        self.first_error = self.first_error or msg
        kind = what.split(":")[0]
        if kind not in self._seen:
            self._seen.add(kind)
            print(f"agent {self.vid}: {msg}; the stand-in for this tick (counted in policy_errors)", file=sys.stderr,
                  flush=True)
        return msg

    def reset(self, seed: int) -> str:
        error = _reset(self.policy, seed)
        return self._fail(error) if error else ""

    def probs(self, obs: np.ndarray) -> tuple[list[float], str]:
        try:
            p = np.asarray(self._timed("probs", self.policy.probs, obs), dtype=float)
        except Exception as exc:  # noqa: BLE001
            return list(CRUISE_PROBS), self._fail(f"probs raised {type(exc).__name__}: {exc}")
        if p.shape != (N_ACTIONS,):
            return list(CRUISE_PROBS), self._fail(f"probs returned shape {p.shape}, not ({N_ACTIONS},)")
        if not np.isfinite(p).all() or (p < 0).any() or p.sum() <= 0:
            return list(CRUISE_PROBS), self._fail(f"probs returned {p.tolist()}: not finite, non-negative "
                                                  "weights with a positive sum")
        return (p / p.sum()).tolist(), ""

    def accel(self, obs: np.ndarray) -> tuple[float | None, str]:
        fn = getattr(self.policy, "accel", None)
        if fn is None:
            return None, ""
        try:
            a = self._timed("accel", fn, obs)
        except Exception as exc:  # noqa: BLE001
            return None, self._fail(f"accel raised {type(exc).__name__}: {exc}")
        if a is None:
            return None, ""
        try:
            a = float(a)
        except (TypeError, ValueError):
            return None, self._fail(f"accel returned {a!r}, not a number")
        if not math.isfinite(a) or not -BRAKE_MAX <= a <= ACC_MAX:
            return None, self._fail(f"accel returned {a}: not within [-{BRAKE_MAX}, {ACC_MAX}] m/s^2")
        return a, ""


class GuardedProjection:
    """A plug-in projection whose every call is checked: ``project`` -> (N actions or None, error or "").  It also
    keeps the count of its joint actions the built-in shield finds unsafe (``unsafe``, counted by the Decider)."""

    def __init__(self, projection, name: str):
        self.projection, self.name = projection, name
        self.errors = self.unsafe = 0
        self.label = f"user projection (unshielded): {name}"

    def reset(self, seed: int) -> str:
        error = _reset(self.projection, seed)
        return self._fail(error)[1] if error else ""

    def project(self, scene: Scene, probs: np.ndarray) -> tuple[np.ndarray | None, str]:
        n = len(probs)
        try:
            out = np.asarray(self.projection.project(scene, probs.copy()))
        except Exception as exc:  # noqa: BLE001
            return self._fail(f"project raised {type(exc).__name__}: {exc}")
        if out.shape != (n,) or not np.issubdtype(out.dtype, np.integer) and not (
                np.issubdtype(out.dtype, np.floating) and np.isfinite(out).all() and (out == np.round(out)).all()):
            return self._fail(f"project returned {out.tolist()!r}: not {n} action indices")
        out = out.astype(np.int64)
        if ((out < 0) | (out > BRAKE)).any():
            return self._fail(f"project returned {out.tolist()}: an action outside 0..{BRAKE}")
        return out, ""

    def _fail(self, what: str) -> tuple[None, str]:
        self.errors += 1
        msg = f"projection {self.name}: {what}"
        if self.errors == 1:
            print(f"coordinator: {msg}; the built-in priority projection for this tick (counted in "
                  "projection_errors)", file=sys.stderr, flush=True)
        return None, msg
