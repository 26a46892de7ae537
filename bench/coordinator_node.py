"""The coordinator: gathers the tick's proposals, runs FSM + twin-world projection, publishes the command."""

from __future__ import annotations

import queue
import sys
import threading
import time

from bench import protocol as P
from bench.bus import Bus
from bench.faults import fault_stats
from bench.decision import PROJECTIONS, AgentProposal, Decider
from bench.node_common import StopFlag, base_parser, init_rerun, make_faults, setup_logging, write_stats
from world.shield import DEFAULT_SHIELD, ShieldConfig, load_shield
from world.twin import TwinScene


def parse(argv):
    p = base_parser("bench-coordinator")
    p.add_argument("--n-cavs", type=int, required=True)
    p.add_argument("--projection", choices=PROJECTIONS, default="priority")
    p.add_argument("--horizon", type=int, default=15, help="twin-world horizon T_n [steps]")
    p.add_argument("--fsm", action="store_true", help="switch to LQR (S1) in routine traffic")
    p.add_argument("--deadline", type=float, default=1.0, help="wait this long for proposals [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--shield", default=None, help="shield YAML (default configs/shield.yaml)")
    return p.parse_args(argv)


def make_decider(n_cavs: int, projection: str, horizon: int, seed: int, fsm: bool, record: bool = False,
                 shield: ShieldConfig = DEFAULT_SHIELD) -> Decider:
    machine = None
    if fsm:
        from agents.fsm import PlatoonFSM

        machine = PlatoonFSM()
    return Decider(n_cavs, projection, horizon, shield, seed=seed, fsm=machine, record_trajectories=record)


class ProposalBox:
    def __init__(self):
        self.cond = threading.Condition()
        self.props: dict[tuple[int, int], dict[int, P.Proposal]] = {}
        self.duplicates = 0

    def put(self, msg: P.Proposal, _key=None):
        with self.cond:
            d = self.props.setdefault((msg.episode, msg.step), {})
            if msg.vid in d:
                self.duplicates += 1
                return
            d[msg.vid] = msg
            self.cond.notify_all()

    def gather(self, k, expected, until: float) -> dict[int, P.Proposal]:
        with self.cond:
            while True:
                got = self.props.get(k, {})
                if expected() <= set(got) or time.perf_counter() >= until:
                    break
                self.cond.wait(min(0.02, max(until - time.perf_counter(), 0.0)))
            out = dict(self.props.pop(k, {}))
            for old in [q for q in self.props if q < k]:  # late leftovers of past ticks
                del self.props[old]
            return out


def main(argv=None) -> int:
    args = parse(argv)
    setup_logging(args.log_level, "coordinator")
    stop = StopFlag()
    rr = init_rerun(args, "coordinator", "0")
    decider = make_decider(args.n_cavs, args.projection, args.horizon, args.seed, args.fsm, record=rr is not None,
                           shield=load_shield(args.shield) if args.shield else DEFAULT_SHIELD)
    if args.projection != "identity":
        from world.twin import warm_up

        warm_up()  # the first decision must not pay for loading the kernel
    bus = Bus(args.connect, args.run_id, "coordinator", "0", faults=make_faults(args, "coordinator", "0"),
              zenoh_file=args.zenoh_config)
    alive_agents: set[int] = set()
    lock = threading.Lock()
    states: queue.Queue = queue.Queue()
    box = ProposalBox()
    counters = {"ticks": 0, "stale_states_skipped": 0, "stand_ins": 0, "replaced": 0, "mode_switches": 0, "agents_lost": 0,
                "agents_joined": 0, "decision_ms": [],
                "stage_ms": {k: [] for k in ("state_transit", "agents", "proposal_transit", "coordinator")}}
    episode_seen = None
    decided: dict = {}

    def on_alive(role, ident, up):
        if role != "agent" or not ident.isdigit():
            return
        with lock:
            was = int(ident) in alive_agents
            (alive_agents.add if up else alive_agents.discard)(int(ident))
        if up and not was:
            counters["agents_joined"] += 1
            _event(bus, -1, "agent_joined", int(ident), {})
        elif not up and was:
            counters["agents_lost"] += 1
            _event(bus, -1, "agent_lost", int(ident), {})
        with box.cond:
            box.cond.notify_all()

    def expected():
        with lock:
            return set(alive_agents)

    try:
        bus.watch_alive(on_alive)
        bus.answer_ends.add("world/0")  # the world reads our streams' ends before it writes its counts
        bus.watch_stream_ends()
        bus.subscribe(bus.key("agent", "*", "proposal"), P.Proposal, box.put)
        bus.subscribe(bus.key("world", "state"), P.WorldState, lambda m, k: states.put((m, time.time())))
        bus.prepare(bus.key("coord", "command"), bus.key("events"))
        bus.declare_alive()
        while not stop:
            try:
                st, t_state = states.get(timeout=0.2)
            except queue.Empty:
                continue
            while True:  # only the newest state matters (after a stall, skip the backlog)
                try:
                    st, t_state = states.get_nowait()
                    counters["stale_states_skipped"] += 1
                except queue.Empty:
                    break
            if st.done or (st.episode, st.step) in decided:
                if (st.episode, st.step) in decided:  # retransmitted tick: repeat the command
                    bus.publish(bus.key("coord", "command"), decided[(st.episode, st.step)])
                continue
            if decided and (st.episode, st.step) < next(iter(decided)):  # a past tick that came late
                counters["stale_states_skipped"] += 1  # (deciding it again would advance the FSM for nothing)
                continue
            if st.episode != episode_seen:
                episode_seen = st.episode
                decider.reset()
            scene = TwinScene.from_arrays(st.scene, st.lanes, st.speed_limit, st.dt)
            props = box.gather((st.episode, st.step), expected, time.perf_counter() + args.deadline)
            t_gathered = time.time()
            proposals = {v: AgentProposal(p.kind, tuple(p.probs) if p.kind == "probs" else (), p.accel)
                         for v, p in props.items() if v < args.n_cavs}
            d = decider.decide(scene, proposals, st.episode, st.step)
            cmd = P.Command(episode=st.episode, step=st.step, mode=d.mode, replaced=d.replaced,
                            stand_ins=d.stand_ins, decision_ms=d.decision_ms,
                            actions=[{"kind": c.kind, "action": int(c.action), "accel": float(c.accel)}
                                     for c in d.commands])
            bus.publish(bus.key("coord", "command"), cmd)
            _stages(counters["stage_ms"], st, t_state, props, t_gathered)
            decided.clear()
            decided[(st.episode, st.step)] = cmd
            counters["ticks"] += 1
            counters["stand_ins"] += len(d.stand_ins)
            counters["replaced"] += len(d.replaced)
            counters["decision_ms"].append(d.decision_ms)
            for typ, cav, detail in d.events:
                if typ == "mode_switch":
                    counters["mode_switches"] += 1
                if typ != "stand_in":
                    _event(bus, st.step, typ, cav, detail, st.episode)
            if rr is not None:
                rr.log_decision(st.step, cmd, d, scene)
        return 0
    finally:
        counters["rejected"] = dict(bus.rejected)
        counters["duplicate_proposals"] = box.duplicates
        counters.update(fault_stats(bus))
        write_stats(args.stats, counters)
        bus.close()
        if rr is not None:
            rr.close()


def _stages(out: dict, st, t_state: float, props: dict, t_gathered: float) -> None:
    """Where one tick's time went [ms], from the messages' send times (one host clock): the state's
    transit, the agents (state sent -> last proposal sent), the proposals' transit, the coordinator's
    whole share (proposals in -> command out; its decision alone is ``decision_ms``)."""
    now = time.time()
    out["state_transit"].append((t_state - st.t_send) * 1e3)
    if props:
        last = max(p.t_send for p in props.values())
        out["agents"].append((last - st.t_send) * 1e3)
        out["proposal_transit"].append((t_gathered - last) * 1e3)
    out["coordinator"].append((now - t_gathered) * 1e3)


def _event(bus, step, typ, cav, detail, episode=0):
    bus.publish(bus.key("events"), P.Event(episode=max(episode, 0), step=max(step, 0), event=typ,
                                                   source="coordinator", cav=cav, detail=detail))


if __name__ == "__main__":
    sys.exit(main())
