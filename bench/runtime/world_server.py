"""The world server: runs the platoon world, publishes states and local observations, applies commands.

Clock modes: ``lockstep`` waits for the tick's command up to ``--deadline`` (at once
falling back when no coordinator is alive); ``realtime`` ticks at the scenario rate and
uses whatever command arrived in time.  A CAV without a command gets the minimal-risk
fallback (keep lane, IDM following, bounded braking) and the event is recorded.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np

from bench.runtime import protocol as P
from bench.runtime.bus import Bus
from bench.runtime.node_common import (
    StopFlag,
    base_parser,
    finish_node,
    init_rerun,
    make_faults,
    ready,
    realtime_scheduling,
    setup_logging,
    source_commit,
)
from bench.runtime.run_options import WORLD_OPTIONS
from bench.runtime.run_options import add_arguments as add_run_arguments
from agents.lqr import FormationController, LQRConfig
from agents.tricod.execution import FALLBACK, FRESH, HELD, Plan, PlanBook, execute
from agents.tricod.twin import TwinScene, warm_up
from world.env import FALLBACK_COMMAND, CavCommand, PlatoonEnv
from world.shield import load_shield


def parse(argv):
    p = base_parser("bench-world")
    add_run_arguments(p, WORLD_OPTIONS)  # as bench run defines them (bench.runtime.run_options)
    p.add_argument("--summary", default=None, help="write the run summary JSON here")
    return p.parse_args(argv)


def run_properties(args) -> dict:
    """What a recording says of its run (Rerun recording properties)."""
    last = args.seed + args.episodes - 1
    return {"scenario": args.scenario, "variant": args.variant or "random per episode", "policy": args.policy,
            "seed": args.seed, "seeds": f"{args.seed}-{last}" if last > args.seed else str(args.seed),
            "episodes": args.episodes, "density": args.density or "scenario's", "id": args.run_id,
            "commit": source_commit()}


class CommandBox:
    """The first command that came for each (episode, step), with a condition to wait on; later ones for
    the same tick (the coordinator repeating itself for a retransmitted tick) are counted as duplicates."""

    def __init__(self):
        self.cond = threading.Condition()
        self.cmds: dict[tuple[int, int], P.Command] = {}
        self.recv_time: dict[tuple[int, int], float] = {}
        self.duplicates = 0

    def put(self, msg: P.Command, _key=None):
        with self.cond:
            k = (msg.episode, msg.step)
            if k in self.cmds:
                self.duplicates += 1
                return
            self.cmds[k] = msg
            self.recv_time[k] = time.perf_counter()
            self.cond.notify_all()

    def newest_upto(self, k) -> P.Command | None:
        """The command of the newest state up to tick ``k`` (of its episode) that came after its own tick
        (real time, under delay); every older one is dropped."""
        with self.cond:
            old = [q for q in self.cmds if q <= k]
            best = max((q for q in old if q[0] == k[0]), default=None)
            out = self.cmds[best] if best is not None else None
            for q in old:
                del self.cmds[q]
                self.recv_time.pop(q, None)
            return out

    def wait(self, k, until: float, give_up) -> P.Command | None:
        with self.cond:
            while k not in self.cmds:
                left = until - time.perf_counter()
                if left <= 0 or give_up():
                    return None
                self.cond.wait(min(left, 0.05))
            return self.cmds.pop(k)


class WorldServer:
    """One world process: waits for its nodes, then runs the episodes tick by tick (small handlers)."""

    def __init__(self, args):
        self.args = args
        self.env = PlatoonEnv(scenario=args.scenario, density=args.density, variant=args.variant,
                              n_cavs=args.n_cavs, render_mode="rgb_array" if args.frame_every else None)
        self.n = self.env.n_cavs
        self.rr = init_rerun(args, "world", "0")
        self.bus = Bus(args.connect, args.run_id, "world", "0", faults=make_faults(args, "world", "0"),
                       zenoh_file=args.zenoh_config, links=args.links)
        self.alive: dict[str, set] = {"agent": set(), "coordinator": set()}
        self.alive_lock = threading.Lock()
        self.box = CommandBox()
        self.stats = {"fallbacks": 0, "fallback_steps": 0, "deadline_misses": 0, "missed_ticks": [], "latency_ms": [],
                      "episodes": [], "steps": 0, "retransmits": 0, "log_ms": [], "command_transit_ms": [],
                      "tick_late_ms": []}
        self.tick = 0  # global tick across episodes (the Rerun "step" timeline)
        self.shield = load_shield(args.shield)  # the coordinator's, as passed
        self.scene: TwinScene | None = None  # the tick's true scene (the state published)
        self.book = PlanBook()  # real time: the verified plan executed (agents.tricod.execution)
        self.formation = [FormationController(i, LQRConfig().at_rate(self.env.cfg.dt)) for i in range(self.n)]  # real
        # time: the LQR where the command applies, at the scenario's rate
        self.lag = 0  # [ticks] the executed plan's lateness (WorldState.command_lag)
        self.executed = (FRESH, 0)  # how the last tick was executed (fresh | held | fallback) and the plan's offset
        if args.mode == "realtime":
            warm_up(self.shield)  # the held ticks' check runs the twin kernel
            self.stats.update(held_ticks=0, check_brakes=0, plans_ended=0, late_plans=0)

    # ------------------------------------------------------------------ set-up
    def on_alive(self, role, ident, up) -> None:
        with self.alive_lock:
            if role in self.alive:
                (self.alive[role].add if up else self.alive[role].discard)(ident)

    def no_coordinator(self) -> bool:
        with self.alive_lock:
            return not self.alive["coordinator"]

    def connect(self) -> None:
        bus, n = self.bus, self.n
        bus.watch_alive(self.on_alive)
        bus.watch_stream_ends()
        bus.subscribe(bus.key("coord", "command"), P.Command, self.box.put)
        bus.prepare(bus.key("world", "state"), bus.key("events"), bus.key("world", "summary"),
                    *[bus.key("world", "obs", v) for v in range(n)])
        ready(bus)

    def wait_for_nodes(self, stop) -> bool:
        """Until the coordinator and every agent are alive; False (with the reason printed) on timeout."""
        t0 = time.perf_counter()
        while not stop:
            with self.alive_lock:
                if self.alive["coordinator"] and len(self.alive["agent"]) >= self.n:
                    return True
                if time.perf_counter() - t0 > self.args.join_timeout:
                    print(f"world: timed out after {self.args.join_timeout:.0f} s waiting for the coordinator and "
                          f"{self.n} agents (alive: coordinator={sorted(self.alive['coordinator'])}, "
                          f"agents={sorted(self.alive['agent'])})", file=sys.stderr)
                    return False
            time.sleep(0.02)
        return True

    # ------------------------------------------------------------------ ticks
    def publish_tick(self, state: P.WorldState, obs) -> None:
        bus = self.bus
        for vid in range(self.n):  # the agents' first: they are the tick's critical path
            o = P.LocalObs(episode=state.episode, step=state.step, vid=vid, obs=obs[vid].astype(float).tolist(),
                           tick=state.tick, dt=state.dt)
            bus.publish(bus.key("world", "obs", vid), o)
        bus.publish(bus.key("world", "state"), state)

    def await_command(self, state: P.WorldState, obs, t_pub: float, until: float) -> P.Command | None:
        """The tick's command; in lockstep the tick is re-sent (receivers de-duplicate) until it comes."""
        args, k = self.args, (state.episode, state.step)
        lockstep = args.mode == "lockstep"
        give_up = self.no_coordinator if lockstep else (lambda: False)
        cmd = self.box.wait(k, min(until, t_pub + args.retransmit), give_up)
        while cmd is None and lockstep and time.perf_counter() < until and not give_up():
            self.stats["retransmits"] += 1
            self.publish_tick(state, obs)
            cmd = self.box.wait(k, min(until, time.perf_counter() + args.retransmit), give_up)
        return cmd

    def commands_from(self, cmd: P.Command | None, ep: int, step: int, t_pub: float) -> list[CavCommand]:
        """What each CAV executes: the command's actions, the fallback where there is none."""
        stats, n = self.stats, self.n
        if cmd is None:
            stats["deadline_misses"] += 1
            stats["missed_ticks"].append([ep, step])
            stats["fallback_steps"] += 1
            stats["fallbacks"] += n
            _event(self.bus, ep, step, "fallback", -1, {"reason": "no command"})
            return [FALLBACK_COMMAND] * n
        stats["latency_ms"].append((self.box.recv_time.pop((ep, step), time.perf_counter()) - t_pub) * 1e3)
        stats["command_transit_ms"].append((time.time() - cmd.t_send) * 1e3)
        commands = _cav_commands(cmd, n)
        stats["fallbacks"] += max(n - len(cmd.actions), 0)
        return commands

    def realtime_commands(self, cmd: P.Command | None, ep: int, step: int, t_pub: float, obs) -> list[CavCommand]:
        """Real time: the plan of the newest state executed, held or the fallback, checked on the true state
        (``agents.tricod.execution``); every tick without its own command a deadline miss."""
        stats, n, env = self.stats, self.n, self.env
        late = self.box.newest_upto((ep, step))  # commands of earlier states that came after their own tick
        for c in (late, cmd):
            if c is not None:
                taken = self.book.offer(Plan(c.step, max(c.valid_until, c.step), c.mode, tuple(_cav_commands(c, n))))
                stats["late_plans"] += taken and c is late
        formation = [self.formation[i].accel(obs[i]) for i in range(n)]  # run every tick: its own state stays fresh
        fallback = [cav.fallback_accel() for cav in env.cavs]
        commands, how, braked, plan = execute(self.book, step, self.scene, self.shield.at_rate(env.cfg.dt), formation,
                                              fallback)
        self.lag = plan.first_applied - plan.step if plan is not None else 0
        if cmd is not None:
            stats["latency_ms"].append((self.box.recv_time.pop((ep, step), time.perf_counter()) - t_pub) * 1e3)
            stats["command_transit_ms"].append((time.time() - cmd.t_send) * 1e3)
        else:
            stats["deadline_misses"] += 1
            stats["missed_ticks"].append([ep, step])
        if how == HELD:
            stats["held_ticks"] += 1
        elif how == FALLBACK:
            stats["fallback_steps"] += 1
            stats["fallbacks"] += n
            _event(self.bus, ep, step, "fallback", -1, {"reason": "no plan covers the tick"})
        if braked:
            stats["check_brakes"] += len(braked)
            stats["plans_ended"] += plan is not None
            _event(self.bus, ep, step, "check_brake", -1, {"cavs": braked, "how": how})
        self.executed = (how, step - plan.step if plan is not None else -1)
        return commands

    def log_world(self, ep: int, step: int, cmd, frame: bool = False) -> None:
        if self.rr is not None:
            t_log = time.perf_counter()
            self.rr.log_world(self.env, self.tick, ep, step, cmd, frame=frame)
            self.stats["log_ms"].append((time.perf_counter() - t_log) * 1e3)

    def state(self, ep: int, step: int, done: bool = False) -> P.WorldState:
        env = self.env
        self.scene = TwinScene.from_env(env)
        return P.WorldState(episode=ep, step=step, time=env.time, n_cavs=self.n, lanes=env.cfg.lanes,
                            speed_limit=env.cfg.speed_limit, dt=env.cfg.dt, scene=self.scene.to_arrays(), done=done,
                            tick=self.tick, command_lag=self.lag)

    # ------------------------------------------------------------------ episodes
    def run_episode(self, ep: int, stop) -> None:
        args, env, stats, rr = self.args, self.env, self.stats, self.rr
        obs, _ = env.reset(seed=args.seed + ep)
        self.book.reset()
        for f in self.formation:
            f.reset()
        self.lag, self.executed = 0, (FRESH, 0)
        total_reward, step, s1_steps = 0.0, 0, 0
        if rr is not None:
            if ep == 0:
                rr.log_config(args.scenario, args.variant, args.density, args.n_cavs)
                rr.log_properties(run_properties(args))
            rr.log_episode_start(self.tick, ep, args.seed + ep, env)
            self.log_world(ep, 0, None)
            rr.settle()  # the start-up's logging done before the first tick (its CPU and GIL not the tick's)
        next_tick = time.perf_counter()
        while not stop:
            if args.mode == "realtime":  # how late this tick starts against the wall-clock schedule
                late = time.perf_counter() - next_tick
                stats["tick_late_ms"].append(late * 1e3)
                if late > env.cfg.dt:  # its slot is gone: the schedule restarts now (no burst of ticks to catch up,
                    stats["overruns"] = stats.get("overruns", 0) + 1  # each of which would miss its command)
                    next_tick = time.perf_counter()
            state = self.state(ep, step)
            t_pub = time.perf_counter()
            self.publish_tick(state, obs)
            stats.setdefault("first_state_time", time.time())  # Unix time: the launcher's startup_s
            if args.mode == "lockstep":
                until = t_pub + args.deadline
            else:
                next_tick += env.cfg.dt
                until = next_tick
            cmd = self.await_command(state, obs, t_pub, until)
            if args.mode == "realtime":
                commands = self.realtime_commands(cmd, ep, step, t_pub, obs)
                s1_steps += self.book.plan is not None and self.book.plan.mode == "S1"
            else:
                s1_steps += cmd is not None and cmd.mode == "S1"
                commands = self.commands_from(cmd, ep, step, t_pub)
                self.executed = (FRESH, 0) if cmd is not None else (FALLBACK, -1)
            if rr is not None:
                rr.log_command(self.tick, commands, *self.executed)
            obs, r, term, trunc, _ = env.step_commands(commands)
            total_reward += r
            step += 1
            stats["steps"] += 1
            self.tick += 1
            self.log_world(ep, step, cmd, frame=bool(args.frame_every) and step % args.frame_every == 0)
            if (args.max_steps and step >= args.max_steps) or term or trunc:
                break
            if args.mode == "realtime":
                time.sleep(max(0.0, next_tick - time.perf_counter()))
        self.end_episode(ep, step, total_reward, s1_steps)

    def end_episode(self, ep: int, step: int, total_reward: float, s1_steps: int) -> None:
        bus = self.bus
        bus.publish(bus.key("world", "state"), self.state(ep, step, done=True))
        m = self.env.episode_metrics()
        m["reward"] = total_reward
        m["seed"] = self.args.seed + ep
        m["s1_share"] = s1_steps / max(step, 1)  # the coordinator's mode, as each command carries it
        self.stats["episodes"].append(m)
        bus.publish(bus.key("world", "summary"), P.EpisodeSummary(episode=ep, metrics=_plain(m)))
        self.tick += 1
        if self.rr is not None:
            self.rr.log_episode_end(self.tick, m)

    def close(self) -> None:
        """Counts written whatever happened; the coordinator's stream ends awaited (a loss at the end of the
        commands would go unseen otherwise)."""
        bus, stats = self.bus, self.stats
        stats["duplicate_commands"] = self.box.duplicates
        coordinator_up = not self.no_coordinator()
        try:
            bus.announce_end()
            if coordinator_up:
                bus.wait_end("coordinator/0", 1.0)
        except Exception:  # noqa: BLE001 - the session may be gone; the stats are written regardless
            pass
        finish_node(bus, self.rr, stats, self.args.stats, self.args.summary)


def main(argv=None) -> int:
    args = parse(argv)
    setup_logging(args.log_level, "world")
    realtime_scheduling(args.rt_priority, "world")
    stop = StopFlag()
    world = WorldServer(args)
    try:
        world.connect()
        if not world.wait_for_nodes(stop):
            return 3
        time.sleep(0.2)  # let subscriptions settle
        if args.summary:  # tells the launcher that the episodes begin (partitions are timed from here)
            Path(args.summary).with_suffix(".started").write_text(str(time.time()))
        for ep in range(args.episodes):
            if stop:
                break
            world.run_episode(ep, stop)
        return 0
    finally:
        world.close()


def _cav_commands(cmd: P.Command, n: int) -> list[CavCommand]:
    """A command's entries as the world's commands; the fallback for a CAV it has none for."""
    return [CavCommand(a["kind"], int(a["action"]), float(a["accel"])) for a in cmd.actions[:n]] + \
        [FALLBACK_COMMAND] * (n - len(cmd.actions))


def _event(bus, ep, step, typ, cav, detail):
    bus.publish(bus.key("events"), P.Event(episode=ep, step=step, event=typ, source="world", cav=cav,
                                                   detail=detail))


def _plain(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (int, np.integer)):
            out[k] = int(v)
        elif isinstance(v, (float, np.floating)):
            out[k] = float(v) if np.isfinite(v) else None
        else:
            out[k] = v
    return out


if __name__ == "__main__":
    sys.exit(main())
