"""The coordinator: gathers the tick's proposals, runs FSM + twin-world projection, publishes the command."""

from __future__ import annotations

import queue
import sys
import threading
import time

import msgspec

from agents.plugins import GuardedProjection, is_plugin, load_plugin
from agents.tricod.fsm import PlatoonFSM
from bench.runtime import protocol as P
from bench.runtime.bus import Bus
from agents.tricod.decision import AgentProposal, Decider
from agents.tricod.lookahead import advance, in_flight
from bench.runtime.node_common import (
    StopFlag,
    base_parser,
    finish_node,
    init_rerun,
    make_faults,
    ready,
    realtime_scheduling,
    setup_logging,
)
from bench.runtime.run_options import COORDINATOR_OPTIONS
from bench.runtime.run_options import add_arguments as add_run_arguments
from world.shield import ShieldConfig, load_shield
from agents.tricod.twin import TwinScene, warm_up

REALTIME_GATHER = 0.4  # in real time the proposals are awaited this share of the tick at most (then stand-ins):
# the rest is the decision's and the command's, so that one late agent does not cost the whole platoon its tick
STALE_TICKS = 5  # in real time a missing proposal is the CAV's last one if it is at most this many ticks old
LAG_WINDOW = 15  # [ticks] real time: the decision looks ahead by the largest command lag the world reported in these


def parse(argv):
    p = base_parser("bench-coordinator")
    p.add_argument("--n-cavs", type=int, required=True)
    add_run_arguments(p, COORDINATOR_OPTIONS)  # as bench run defines them (bench.runtime.run_options)
    p.add_argument("--deadline", type=float, default=1.0, help="wait this long for proposals [s] (in real time at "
                   f"most {REALTIME_GATHER:g} of the tick)")
    return p.parse_args(argv)


def make_decider(n_cavs: int, projection: str, horizon: int, seed: int, fsm: bool, *, shield: ShieldConfig,
                 record: bool = False) -> Decider:
    machine = PlatoonFSM() if fsm else None
    user = GuardedProjection(load_plugin(projection, "projection"), projection) \
        if is_plugin(projection, "projection") else None
    return Decider(n_cavs, projection, horizon, shield=shield, seed=seed, fsm=machine, record_trajectories=record,
                   user=user)


class ProposalBox:
    """The proposals that came, per tick.  ``gather`` is woken once, when its tick's set is complete (each
    wake of the deciding thread costs a context switch on a loaded host), or by ``wake`` (the agents
    alive changed), or polls every 20 ms."""

    def __init__(self):
        self.cond = threading.Condition()
        self.props: dict[tuple[int, int], dict[int, P.Proposal]] = {}
        self.latest: dict[int, P.Proposal] = {}  # each CAV's proposal of the newest tick, late ones included
        self.duplicates = 0
        self.waiting: tuple | None = None  # (tick, the agents expected) that gather waits for

    def put(self, msg: P.Proposal, _key=None):
        with self.cond:
            k = (msg.episode, msg.step)
            d = self.props.setdefault(k, {})
            if msg.vid in d:
                self.duplicates += 1
                return
            d[msg.vid] = msg
            last = self.latest.get(msg.vid)
            if last is None or (last.episode, last.step) < k:
                self.latest[msg.vid] = msg
            if self.waiting is not None and self.waiting[0] == k and self.waiting[1] <= d.keys():
                self.cond.notify_all()

    def stale(self, k, missing, max_age: int) -> dict[int, P.Proposal]:
        """For the CAVs ``missing`` a proposal at tick ``k``: their last one, if of ``k``'s episode and at most
        ``max_age`` ticks old."""
        with self.cond:
            got = {v: self.latest.get(v) for v in missing}
        return {v: p for v, p in got.items() if p is not None and p.episode == k[0] and 0 < k[1] - p.step <= max_age}

    def wake(self) -> None:
        with self.cond:
            self.cond.notify_all()

    def gather(self, k, expected, until: float) -> dict[int, P.Proposal]:
        with self.cond:
            while True:
                got = self.props.get(k, {})
                want = expected()
                if want <= got.keys() or time.perf_counter() >= until:
                    break
                self.waiting = (k, want)
                self.cond.wait(min(0.02, max(until - time.perf_counter(), 0.0)))
            self.waiting = None
            out = dict(self.props.pop(k, {}))
            for old in [q for q in self.props if q < k]:  # late leftovers of past ticks
                del self.props[old]
            return out


class Coordinator:
    """One coordinator process: per world state, gather the tick's proposals, decide, publish (small handlers)."""

    def __init__(self, args):
        self.args = args
        self.rr = init_rerun(args, "coordinator", "0")
        self.decider = make_decider(args.n_cavs, args.projection, args.horizon, args.seed, args.fsm,
                                    record=self.rr is not None,
                                    shield=load_shield(args.shield))
        if self.rr is not None and self.decider.user is not None:
            self.rr.log_label("projection", self.decider.user.label)  # "user projection (unshielded): ..."
        if args.projection != "identity":
            t0 = time.perf_counter()
            warm_up(self.decider.shield)  # the first decision must not pay for loading the kernel
            if time.perf_counter() - t0 > 5.0:  # compiled: the first run after an install
                print(f"coordinator: compiled the twin-world kernels in {time.perf_counter() - t0:.0f} s "
                      "(`bench warmup` does it once after an install)", file=sys.stderr, flush=True)
        self.bus = Bus(args.connect, args.run_id, "coordinator", "0", faults=make_faults(args, "coordinator", "0"),
                       zenoh_file=args.zenoh_config, links=args.links)
        self.alive_agents: set[int] = set()
        self.lock = threading.Lock()
        self.states: queue.Queue = queue.Queue()
        self.box = ProposalBox()
        self.counters = {"ticks": 0, "stale_states_skipped": 0, "stand_ins": 0, "replaced": 0, "mode_switches": 0,
                         "agents_lost": 0, "agents_joined": 0, "decision_ms": [], "stale_proposals": 0,
                         "state_age_ms": [], "command_lag": [], "lookahead_ticks": 0, "lookahead_max": 0,
                         "stage_ms": {k: [] for k in ("state_transit", "agents", "proposal_transit", "coordinator")}}
        self.episode_seen = None
        self.decided: dict = {}  # the last tick decided -> its command (repeated for a retransmitted tick)
        self.shield = self.decider.shield  # as configured; in real time grown by the command lag (shield_for)
        self.lags: list[int] = []  # the command lags of the last LAG_WINDOW states
        self.sent: dict[int, list] = {}  # real time: step -> the joint command sent for it (the ones in flight)
        self._shields: dict[tuple[int, float], ShieldConfig] = {}

    def on_alive(self, role, ident, up) -> None:
        if role != "agent" or not ident.isdigit():
            return
        with self.lock:
            was = int(ident) in self.alive_agents
            (self.alive_agents.add if up else self.alive_agents.discard)(int(ident))
        if up and not was:
            self.counters["agents_joined"] += 1
            _event(self.bus, -1, "agent_joined", int(ident), {})
        elif not up and was:
            self.counters["agents_lost"] += 1
            _event(self.bus, -1, "agent_lost", int(ident), {})
        self.box.wake()

    def expected(self) -> set[int]:
        with self.lock:
            return set(self.alive_agents)

    def connect(self) -> None:
        bus = self.bus
        bus.watch_alive(self.on_alive)
        bus.answer_ends.add("world/0")  # the world reads our streams' ends before it writes its counts
        bus.watch_stream_ends()
        bus.subscribe(bus.key("agent", "*", "proposal"), P.Proposal, self.box.put)
        bus.subscribe(bus.key("world", "state"), P.WorldState, lambda m, k: self.states.put((m, time.time())))
        bus.prepare(bus.key("coord", "command"), bus.key("events"))
        ready(bus)

    def newest_state(self):
        """The newest state received (after a stall, the backlog is skipped), or None after 0.2 s."""
        try:
            st, t_state = self.states.get(timeout=0.2)
        except queue.Empty:
            return None
        while True:
            try:
                st, t_state = self.states.get_nowait()
                self.counters["stale_states_skipped"] += 1
            except queue.Empty:
                return st, t_state

    def wants_decision(self, st: P.WorldState) -> bool:
        """Whether ``st`` is a new tick to decide (a retransmitted one gets its command again)."""
        k = (st.episode, st.step)
        if k in self.decided:
            self.bus.publish(self.bus.key("coord", "command"), self.decided[k])
            return False
        if st.done:
            return False
        if self.decided and k < next(iter(self.decided)):  # a past tick that came late
            self.counters["stale_states_skipped"] += 1  # (deciding it again would advance the FSM for nothing)
            return False
        return True

    def shield_for(self, lag: int, dt: float) -> ShieldConfig:
        """The shield for commands applied ``lag`` ticks after their state, decided on the scene looked ahead by the
        commands in flight (``look_ahead``): the response time to an HDV grown by the lag (what an HDV does beyond
        the twin's prediction, the CAV answers that much later); a mate's is not (its commands are known)."""
        key = (lag, dt)
        if key not in self._shields:
            s = self.shield
            self._shields[key] = s if lag == 0 else msgspec.structs.replace(s, response_hdv=s.response_hdv + lag * dt)
        return self._shields[key]

    def look_ahead(self, scene: TwinScene, step: int, lag: int) -> TwinScene:
        """Real time: the scene where this state's command will apply, ``lag`` ticks on, advanced by the commands
        sent for the ``lag`` steps before it (``agents.tricod.lookahead``; one not sent is held)."""
        for old in [q for q in self.sent if q < step - LAG_WINDOW]:
            del self.sent[old]
        if lag == 0:
            return scene
        return advance(scene, in_flight(self.sent, step, lag), self.shield)

    def decide(self, st: P.WorldState, t_state: float) -> None:
        if st.episode != self.episode_seen:
            self.episode_seen = st.episode
            self.decider.reset(seed=self.args.seed + st.episode)
            self.lags.clear()
            self.sent.clear()
        realtime = self.args.mode == "realtime"
        scene = TwinScene.from_arrays(st.scene, st.lanes, st.speed_limit, st.dt)
        lag = 0
        if realtime:
            self.lags = (self.lags + [st.command_lag])[-LAG_WINDOW:]
            lag = max(self.lags)
            self.decider.shield = self.shield_for(lag, st.dt)
            self.counters["state_age_ms"].append((time.time() - st.t_send) * 1e3)
            self.counters["command_lag"].append(st.command_lag)
            scene = self.look_ahead(scene, st.step, lag)
            self.counters["lookahead_ticks"] += lag > 0
            self.counters["lookahead_max"] = max(self.counters["lookahead_max"], lag)
        self.decider.prepare(scene, st.episode, st.step)  # while the proposals are on their way
        wait = min(self.args.deadline, REALTIME_GATHER * st.dt) if realtime else self.args.deadline
        until = time.perf_counter() - (time.time() - t_state) + wait  # from the state's arrival
        k = (st.episode, st.step)
        props = self.box.gather(k, self.expected, until)
        t_gathered = time.time()
        stale = self.box.stale(k, set(range(self.args.n_cavs)) - props.keys(), STALE_TICKS) if realtime else {}
        proposals = {v: AgentProposal.of(p) for v, p in (props | stale).items() if v < self.args.n_cavs}
        d = self.decider.decide(scene, proposals, st.episode, st.step)
        verified = self.args.projection not in ("identity",) and self.decider.user is None  # a user's: unshielded
        horizon = self.args.horizon - 1 if verified else 0  # what the plan was checked over (from ``lag`` on)
        cmd = P.Command(episode=st.episode, step=st.step, mode=d.mode, replaced=d.replaced, lookahead=lag,
                        valid_until=st.step + lag + horizon,
                        stand_ins=d.stand_ins, stale=sorted(stale), decision_ms=d.decision_ms,
                        actions=[{"kind": c.kind, "action": int(c.action), "accel": float(c.accel)}
                                 for c in d.commands])
        self.counters["stale_proposals"] += len(stale)
        if realtime:
            self.sent[st.step] = list(d.commands)
        self.bus.publish(self.bus.key("coord", "command"), cmd)
        _stages(self.counters["stage_ms"], st, t_state, props, t_gathered)
        self.decided.clear()
        self.decided[(st.episode, st.step)] = cmd
        self.count(st, d)
        if self.rr is not None:
            self.rr.log_decision(st.tick, cmd, d, scene)

    def count(self, st: P.WorldState, d) -> None:
        c = self.counters
        c["ticks"] += 1
        if self.decider.user is not None:  # a user's projection: its failures and the shield's verdict
            c.update(projection=self.decider.user.label, projection_errors=self.decider.user.errors,
                     projection_unsafe=self.decider.user.unsafe)
        c["stand_ins"] += len(d.stand_ins)
        c["replaced"] += len(d.replaced)
        c["decision_ms"].append(d.decision_ms)
        for typ, cav, detail in d.events:
            if typ == "mode_switch":
                c["mode_switches"] += 1
            if typ != "stand_in":
                _event(self.bus, st.step, typ, cav, detail, st.episode)

    def close(self) -> None:
        self.counters["duplicate_proposals"] = self.box.duplicates
        finish_node(self.bus, self.rr, self.counters, self.args.stats)


def main(argv=None) -> int:
    args = parse(argv)
    setup_logging(args.log_level, "coordinator")
    realtime_scheduling(args.rt_priority, "coordinator")
    stop = StopFlag()
    node = Coordinator(args)
    try:
        node.connect()
        while not stop:
            got = node.newest_state()
            if got is not None and node.wants_decision(got[0]):
                node.decide(*got)
        return 0
    finally:
        node.close()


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
