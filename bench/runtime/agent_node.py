"""One agent process per CAV: its own local observation in, a proposal out (decentralized execution).

Start one by hand on another host or the hardware under test::

    bench agent --vehicle 1 --connect tcp/10.0.0.1:7447 --run-id R --policy rule
"""

from __future__ import annotations

import sys
import time
from array import array

import numpy as np

from agents.lqr import FormationController, LQRConfig
from agents.plugins import Guarded, is_plugin, load_policy
from agents.policies import make_agent_policy
from bench.runtime import protocol as P
from bench.runtime.bus import Bus
from world.dimensions import DEFAULT_FREQUENCY
from bench.runtime.node_common import (
    DEFAULT_PLUGIN_TIMEOUT,
    StopFlag,
    add_agent_arguments,
    base_parser,
    finish_node,
    init_rerun,
    make_faults,
    one_zenoh_thread,
    ready,
    realtime_scheduling,
    setup_logging,
)


def parse(argv):
    p = base_parser("bench-agent")
    add_agent_arguments(p)
    return p.parse_args(argv)


def agent_seed(seed: int, vid: int, episode: int) -> int:
    return (seed * 1_000_003 + vid * 10_007 + episode) % 2**31


class AgentLogic:
    """Pure part of the agent: observation -> Proposal (shared with the in-process runner)."""

    def __init__(self, vid: int, policy_name: str, seed: int = 0, checkpoint: str | None = None,
                 plugin_timeout: float | None = DEFAULT_PLUGIN_TIMEOUT):
        self.vid, self.seed = vid, seed
        self.guard = Guarded(load_policy(policy_name), policy_name, vid, plugin_timeout) \
            if is_plugin(policy_name) else None
        base = "cruise" if policy_name in ("lqr",) or self.guard else policy_name
        self.policy = make_agent_policy(base, seed=agent_seed(seed, vid, 0), checkpoint=checkpoint)
        self.name = policy_name
        self.over_budget = 0  # a plug-in's calls longer than the tick (counted, never cut, in lockstep)
        self.lqr = FormationController(vid)
        self.episode = None

    def propose(self, episode: int, step: int, obs, dt: float = 1.0 / DEFAULT_FREQUENCY) -> P.Proposal:
        """The proposal for a float32 observation (K x 6): an array, or rows of numbers (a ``LocalObs``'s, each
        rounded to float32 here), taken every ``dt`` seconds (the LQR is designed for that rate).  The rule and
        cruise policies and the LQR run on Python floats: no numpy on an agent's every tick."""
        if dt != self.lqr.cfg.dt:
            self.lqr = FormationController(self.vid, LQRConfig().at_rate(dt))
        if episode != self.episode:
            self.episode = episode
            self.policy.reset(agent_seed(self.seed, self.vid, episode))
            self.lqr.reset()
            if self.guard is not None:
                self.reset_error = self.guard.reset(agent_seed(self.seed, self.vid, episode))
        t0 = time.perf_counter()
        rows = obs.tolist() if isinstance(obs, np.ndarray) else [array("f", r).tolist() for r in obs]
        accel = self.lqr.accel(rows)  # the lower layer, used by the coordinator in S1
        if self.guard is not None:
            return self._plugin(episode, step, obs, rows, accel, dt, t0)
        if self.name == "lqr":
            return P.Proposal(episode=episode, step=step, vid=self.vid, kind="accel", accel=accel,
                              policy=self.name, compute_ms=(time.perf_counter() - t0) * 1e3)
        probs_rows = getattr(self.policy, "probs_rows", None)  # the built-ins'; the TriCoD actor takes an array
        if probs_rows is not None:
            probs = normalized(probs_rows(rows))
        else:
            p = np.asarray(self.policy.probs(np.asarray(obs if isinstance(obs, np.ndarray) else rows,
                                                        dtype=np.float32)), dtype=float)
            probs = (p / p.sum()).tolist()
        return P.Proposal(episode=episode, step=step, vid=self.vid, kind="probs", probs=probs,
                          accel=accel, policy=self.name, compute_ms=(time.perf_counter() - t0) * 1e3)


    reset_error = ""

    def _plugin(self, episode: int, step: int, obs, rows, accel: float, dt: float, t0: float) -> P.Proposal:
        """A plug-in's proposal (``agents.interface``), every call guarded: a failure is this tick's stand-in."""
        arr = np.array(obs if isinstance(obs, np.ndarray) else rows, dtype=np.float32)  # its own copy
        probs, error = self.guard.probs(arr)
        own, accel_error = self.guard.accel(arr)
        error = self.reset_error or error or accel_error
        self.reset_error = ""
        ms = (time.perf_counter() - t0) * 1e3
        self.over_budget += ms > dt * 1e3
        return P.Proposal(episode=episode, step=step, vid=self.vid, kind="probs", probs=probs,
                          accel=accel if own is None else own, policy=self.name, compute_ms=ms, error=error)

    def stats(self) -> dict:
        """A plug-in's failures and overruns (the run's summary sums them over the agents)."""
        if self.guard is None:
            return {}
        return {"policy_errors": self.guard.errors, "policy_error": self.guard.first_error,
                "policy_over_budget": self.over_budget}


def normalized(p: list[float]) -> list[float]:
    """``p / p.sum()`` of numpy for a handful of Python floats: the sum in numpy's order for fewer than 8 values
    (one after the other from 0.0), then each divided by it."""
    s = 0.0
    for x in p:
        s += x
    return [x / s for x in p]


def main(argv=None) -> int:
    return run(parse(argv))


def run(args) -> int:
    """The agent process of ``args`` (``parse``'s, or ``bench agent``'s: the same options)."""
    setup_logging(args.log_level, f"agent{args.vehicle}")
    realtime_scheduling(args.rt_priority, f"agent{args.vehicle}")
    one_zenoh_thread()
    stop = StopFlag()
    logic = AgentLogic(args.vehicle, args.policy, args.seed, args.checkpoint, args.plugin_timeout)
    rr = init_rerun(args, "agent", str(args.vehicle))
    bus = Bus(args.connect, args.run_id, "agent", str(args.vehicle),
              faults=make_faults(args, "agent", str(args.vehicle)), zenoh_file=args.zenoh_config, links=args.links)
    counters = {"proposals": 0, "stale_obs": 0}
    out_key = bus.key("agent", args.vehicle, "proposal")

    last: dict = {}

    def on_obs(msg: P.LocalObs, _key):
        if msg.vid != args.vehicle:
            bus.reject("wrong-vehicle")
            return
        k = (msg.episode, msg.step)
        if "key" in last and k < last["key"]:  # a past tick's observation that came late: the world is past it
            counters["stale_obs"] += 1
            return
        if last.get("key") == k:  # a retransmitted tick: repeat the same proposal
            prop = last["prop"]
        else:
            prop = logic.propose(msg.episode, msg.step, msg.obs, msg.dt)
            last.update(key=k, prop=prop)
        bus.publish(out_key, prop)
        counters["proposals"] += 1
        if rr is not None:
            rr.log_proposal(msg.tick, prop)

    try:
        bus.subscribe(bus.key("world", "obs", args.vehicle), P.LocalObs, on_obs)
        bus.watch_stream_ends()
        bus.prepare(out_key)
        ready(bus)
        print(f"agent {args.vehicle}: policy {args.policy}, joined run {args.run_id} at {args.connect}",
              file=sys.stderr, flush=True)
        while not stop.wait(0.2):
            pass
        return 0
    finally:
        counters.update(logic.stats())
        finish_node(bus, rr, counters, args.stats)


if __name__ == "__main__":
    sys.exit(main())
