"""Rerun logging of a run: one recording shared by every process (same recording id).

Each process owns a ``RecordingStream`` (no global singleton) writing to its own file
sink (the launcher merges the parts into the ``--record`` file) and, with ``--viewer``,
to a viewer over gRPC.  Everything is batched per frame: one ``Boxes2D`` for all
vehicles, one ``AnyValues`` row holding the step's state columns for offline analysis.

Logging never costs a tick: a ``log_*`` call copies what it needs of the live objects (the world's
vehicles) and queues it; one thread per process makes every Rerun call.  The queue is bounded
(``QUEUE_SIZE``): when it is full the item is dropped, never the caller delayed, and the drops are
counted (``dropped``) and recorded at the end (``log/dropped``).  Time series (``Scalars``: the CAVs'
speed, gap, TTC, DRAC, action; the coordinator's mode and decision time; the agents' probabilities and
compute time) go out as columns, ``FLUSH_TICKS`` rows at a time (``send_columns``: a sixth of the
CPU of one log call per row).

Entity paths::

    platoon/lanes, platoon/vehicles   the vehicles near the platoon in its own frame (the viewer's first view)
    world/lanes               lane lines (static)
    world/vehicles            boxes coloured by role (CAV blue, HDV grey, stalled red, broken orange)
    world/state               AnyValues: x, y, vx, lane, crashed, active (for ``bench analyze``)
    world/meta                AnyValues per episode: role, length, cav_cols, hazard
    world/episode, world/command, world/config   seeds, applied commands, scenario (replay)
    world/episode_metrics     the metrics the run reported
    world/frame               rendered frames (optional)
    world/twin/trajectories   predicted trajectories of the chosen joint action
    cav/<i>/speed|gap|action  per-CAV series
    coord/mode|decision_ms    FSM mode (1 = S1 LQR, 2 = S2 DRL) and decision latency
    coord/events              text log of mode switches, replaced actions, fallbacks, agents lost/joined
    world/summary             episode metrics as text
    __properties/run          recording properties: scenario, variant, policy, seeds, episodes, run id, commit
"""

from __future__ import annotations

import os
import queue
import threading
import time

import numpy as np
import rerun as rr

from dashboards.blueprint import PLATOON_VIEW, default_blueprint
from world.actions import COMMAND_KINDS
from world.dimensions import LANE_WIDTH
from world.metrics import (
    ROLE_CAV,
    ROLE_HDV,
    ROLE_STALLED,
    drac_series,
    headways,
    ttc_series,
)

BROKEN = 3  # colour key of a broken-down CAV, beside the roles
COLORS = {ROLE_HDV: (150, 150, 150), ROLE_CAV: (40, 110, 255), ROLE_STALLED: (220, 40, 40), BROKEN: (255, 150, 0)}
MODE_COLORS = {"S1": (20, 190, 90), "S2": (40, 110, 255)}
STEP = "step"
QUEUE_SIZE = 512  # items waiting for the logging thread (a world tick queues two)
FLUSH_TICKS = 15  # time series are sent as columns of this many ticks (and at the end)
LOG_NICE = 10  # the logging thread's nice value: below every tick thread


def _warm_archetypes() -> None:
    """Build (not log) one of each archetype the bench logs: the first one built in a process costs a few hundred
    ms (Rerun's lazy imports), paid here at start-up rather than on the logging thread during the first ticks."""
    two = np.zeros((2, 2))
    rr.Boxes2D(centers=two, sizes=two, colors=[(0, 0, 0)] * 2, labels=["", ""])
    rr.AnyValues(x=np.zeros(2), k=np.zeros(2, dtype=np.int64), s=[""])
    rr.Scalars(0.0), rr.TextLog("", level="INFO"), rr.Points2D(two, radii=1.0)
    rr.TimeColumn(STEP, sequence=np.zeros(2, dtype=np.int64)), rr.Scalars.columns(scalars=np.zeros(4)).partition([2, 2])
    rr.LineStrips2D([two], colors=[(0, 0, 0)], radii=0.1), rr.Clear(recursive=False)


class RunLogger:
    def __init__(self, recording_id: str, role: str, ident: str, path: str | None, viewer_url: str | None,
                 queue_size: int = QUEUE_SIZE):
        self.role, self.ident = role, ident
        self._stream = (recording_id, path, viewer_url)
        self.rec: rr.RecordingStream | None = None  # made on the logging thread (``_open``)
        self._static_done = False
        self.mode = "S2"
        self.dropped = 0  # items the full queue refused
        self.errors = 0  # items whose logging raised (counted, the thread goes on)
        self._q: queue.Queue = queue.Queue(maxsize=queue_size)
        self._series: dict[str, tuple[list, list]] = {}  # path -> (ticks, values) not sent yet (logging thread)
        self._flushed_at = 0
        _warm_archetypes()
        self._opened = threading.Event()
        self._open_error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name="rerun-log", daemon=True)
        self._thread.start()
        self._opened.wait()
        if self._open_error is not None:
            raise self._open_error

    def _open(self) -> None:
        """The recording stream and its sinks, made on the logging thread once it is niced: the threads Rerun
        starts for them (chunk batcher, stream, file writer) inherit its nice value, so encoding and writing
        the recording never compete with a tick's threads for the CPU."""
        recording_id, path, viewer_url = self._stream
        self.rec = rr.RecordingStream("tricod", recording_id=recording_id)
        sinks = []
        if path:
            sinks.append(rr.FileSink(path))
        if viewer_url:
            sinks.append(rr.GrpcSink(viewer_url))
        self.rec.set_sinks(*sinks)
        # the stream's first chunk encoded and written now, at start-up, not during a run's first ticks (a
        # component name no other entity uses: one shared with another type makes Rerun drop one of them)
        self.rec.log("log/opened", rr.AnyValues(opened_by=[f"{self.role} {self.ident}"]), static=True)
        self.rec.flush()

    def _put(self, fn, *args) -> None:
        """Queue ``fn(*args)`` for the logging thread; dropped (and counted) when the queue is full."""
        try:
            self._q.put_nowait((fn, args))
        except queue.Full:
            self.dropped += 1

    def _drain(self) -> None:
        try:  # the host's CPU goes to the tick's threads first (Linux: a thread's own nice value)
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), LOG_NICE)
        except (OSError, AttributeError):
            pass
        try:
            self._open()
        except BaseException as e:  # noqa: BLE001 - raised in the constructor's thread
            self._open_error = e
            return
        finally:
            self._opened.set()
        while True:
            item = self._q.get()
            if item is None:
                return
            fn, args = item
            try:
                fn(*args)
            except Exception:  # noqa: BLE001 - a logging failure must not end the process's logging
                self.errors += 1
            finally:
                self._q.task_done()

    def settle(self, timeout: float = 5.0) -> bool:
        """Wait (at most ``timeout``) until the logging thread has done what is queued: before a run's first tick,
        so that the start-up's logging (the static scene, the blueprint, the first episode's entity table) does
        not share the first ticks' CPU and GIL with them.  True if it has."""
        end = time.monotonic() + timeout
        while self._q.unfinished_tasks and time.monotonic() < end:
            time.sleep(0.005)
        return not self._q.unfinished_tasks

    def _t(self, step: int) -> None:
        self.rec.set_time(STEP, sequence=int(step))
        if step - self._flushed_at >= FLUSH_TICKS:
            self._flush_series()
            self._flushed_at = int(step)

    def _scalar(self, path: str, tick: int, value) -> None:
        """One row of a time series (a number, or a few numbers: one series each), sent with its column later."""
        ticks, values = self._series.setdefault(path, ([], []))
        ticks.append(int(tick))
        values.append(value)

    def _flush_series(self) -> None:
        for path, (ticks, values) in self._series.items():
            if not ticks:
                continue
            index = [rr.TimeColumn(STEP, sequence=np.array(ticks, dtype=np.int64))]
            if isinstance(values[0], (list, tuple)):
                cols = rr.Scalars.columns(scalars=np.concatenate(values)).partition([len(v) for v in values])
            else:
                cols = rr.Scalars.columns(scalars=np.array(values, dtype=float))
            self.rec.send_columns(path, indexes=index, columns=cols)
            ticks.clear()
            values.clear()

    # ------------------------------------------------------------- world
    def log_static(self, env) -> None:
        self._static_done = True
        self._put(self._static, env.cfg.lanes, env.n_cavs)

    def _static(self, lanes: int, n_cavs: int) -> None:
        x0, x1 = 0.0, 3000.0
        strips = [[[x0, (k - 0.5) * LANE_WIDTH], [x1, (k - 0.5) * LANE_WIDTH]] for k in range(lanes + 1)]
        self.rec.log("world/lanes", rr.LineStrips2D(strips, colors=[(200, 200, 200)]), static=True)
        lo, hi = PLATOON_VIEW
        near = [[[lo, (k - 0.5) * LANE_WIDTH], [hi, (k - 0.5) * LANE_WIDTH]] for k in range(lanes + 1)]
        self.rec.log("platoon/lanes", rr.LineStrips2D(near, colors=[(200, 200, 200)]), static=True)
        self.rec.send_blueprint(default_blueprint(n_cavs, lanes), make_active=True, make_default=True)

    def log_properties(self, props: dict) -> None:
        self._put(self._properties, dict(props))

    def _properties(self, props: dict) -> None:
        """Run metadata as recording properties (``/__properties/run``; the viewer lists them), and a name."""
        self.rec.send_recording_name(f"{props.get('scenario')} {props.get('policy')} seed {props.get('seed')}")
        # keys prefixed: a component name shared with another entity's AnyValues (``seed`` of world/episode)
        # but of another type makes Rerun drop one of them
        self.rec.send_property("run", rr.AnyValues(**{f"run_{k}": [str(v)] for k, v in props.items()}))

    def log_label(self, name: str, text: str) -> None:
        """One more recording property (``/__properties/<name>``), e.g. the coordinator's projection."""
        self._put(lambda: self.rec.send_property(name, rr.AnyValues(**{name: [text]})))

    def log_config(self, scenario: str, variant: str | None, density, n_cavs: int | None) -> None:
        """What ``bench replay`` needs to rebuild the world (static)."""
        self._put(self._config, scenario, variant, density, n_cavs)

    def _config(self, scenario: str, variant: str | None, density, n_cavs: int | None) -> None:
        self.rec.log("world/config", rr.AnyValues(scenario=[scenario], variant=[variant or ""],
                                                  density=[str(density) if density is not None else ""],
                                                  n_cavs=np.array([n_cavs if n_cavs else 0], dtype=np.int64)),
                     static=True)

    def log_episode_start(self, tick: int, episode: int, seed: int, env) -> None:
        """Episode id, seed and the entity table (roles, lengths, hazard) of the new scene."""
        ents = env.road.vehicles + env.road.objects
        hz = env.scene.hazard_x, env.scene.hazard_end_x
        meta = rr.AnyValues(
            role=np.array([getattr(e, "role", ROLE_STALLED) for e in ents], dtype=np.int64),
            length=np.array([e.LENGTH for e in ents], dtype=float),
            cav_cols=np.arange(env.n_cavs, dtype=np.int64),
            hazard=np.array([np.nan if h is None else h for h in hz], dtype=float))
        self._put(self._episode_start, tick, episode, seed, meta)

    def _episode_start(self, tick: int, episode: int, seed: int, meta) -> None:
        self._t(tick)
        self.rec.log("world/episode", rr.AnyValues(episode=np.array([episode], dtype=np.int64),
                                                   seed=np.array([seed], dtype=np.int64)))
        self.rec.log("world/meta", meta)

    def log_command(self, tick: int, commands, how: str = "fresh", offset: int = 0) -> None:
        """The commands the world executed between state ``tick`` and ``tick + 1``; ``how``: fresh (the tick's own
        command), held (step ``offset`` of an earlier state's plan) or fallback (``agents.tricod.execution``)."""
        self._put(self._command, tick, list(commands), how, offset)

    def _command(self, tick: int, commands, how: str, offset: int) -> None:
        self._t(tick)
        self.rec.log("world/command", rr.AnyValues(
            kind=np.array([COMMAND_KINDS.index(c.kind) for c in commands], dtype=np.int64),
            action=np.array([c.action for c in commands], dtype=np.int64),
            accel=np.array([c.accel for c in commands], dtype=float)))
        self.rec.log("world/executed", rr.AnyValues(how=[how], plan_offset=np.array([offset], dtype=np.int64)))

    def log_world(self, env, tick: int, episode: int, step: int, cmd=None, frame: bool = False) -> None:
        """One world state: ``tick`` is the global step timeline, ``step`` the step in ``episode``; ``cmd``
        the command that led to it (its mode colours the CAVs: the world knows it from the command).  Copies the
        state here (the caller's thread; a rendered frame too), logs it on the logging thread."""
        if not self._static_done:
            self.log_static(env)
        if cmd is not None:
            self.mode = cmd.mode
        ents = env.road.vehicles + env.road.objects
        pos = np.array([e.position for e in ents])
        kinds = [BROKEN if getattr(e, "role", ROLE_STALLED) == ROLE_CAV and getattr(e, "broken", False)
                 else getattr(e, "role", ROLE_STALLED) for e in ents]
        crashed = [e.crashed for e in ents]
        sizes = np.array([[e.LENGTH, e.WIDTH] for e in ents])
        labels = [f"CAV{e.cav_index}" if getattr(e, "role", ROLE_STALLED) == ROLE_CAV else "" for e in ents]
        cavs = [(c.cav_index, float(c.speed), c.active, c.last_action) for c in env.cavs]
        img = env.render() if frame else None
        self._put(self._world, tick, episode, step, self.mode, pos, kinds, crashed, sizes, labels,
                  env.trace(last=True), float(env.time), cavs, img)

    def _world(self, tick, episode, step, mode, pos, kinds, crashed, sizes, labels, one, t, cavs, img) -> None:
        self._t(tick)
        colors = [COLORS[k] if k != ROLE_CAV else MODE_COLORS.get(mode, COLORS[ROLE_CAV]) for k in kinds]
        colors = [(255, 0, 255) if c else col for c, col in zip(crashed, colors)]
        self.rec.log("world/vehicles", rr.Boxes2D(centers=pos, sizes=sizes, colors=colors, labels=labels))
        self._platoon_frame(pos, sizes, colors, labels, one)
        self.rec.log("world/state", rr.AnyValues(
            x=one.x[0], y=one.y[0], vx=one.vx[0], lane=one.lane[0].astype(np.int64),
            crashed=one.crashed[0].astype(np.int64), active=one.active[0].astype(np.int64),
            time=np.array([t]), episode=np.array([episode], dtype=np.int64),
            ep_step=np.array([step], dtype=np.int64)))
        hw = headways(one)[0]
        ttc = ttc_series(one)[0]
        drac = drac_series(one)[0]
        for i, speed, active, last_action in cavs:
            self._scalar(f"cav/{i}/speed", tick, speed)
            if np.isfinite(hw[i]):
                self._scalar(f"cav/{i}/gap", tick, float(hw[i]))
            if active:
                self._scalar(f"cav/{i}/ttc", tick, float(ttc[i]))
                self._scalar(f"cav/{i}/drac", tick, float(drac[i]))
            if last_action is not None:
                self._scalar(f"cav/{i}/action", tick, float(last_action))
        if img is not None:
            self.rec.log("world/frame", rr.Image(img))

    def _platoon_frame(self, pos, sizes, colors, labels, one) -> None:
        """The vehicles near the platoon, in its frame (x less the active members' mean x): the first view."""
        members = one.cav_cols[one.active[0, one.cav_cols]]
        if not len(members):
            return
        centre = float(one.x[0, members].mean())
        rel = pos - np.array([centre, 0.0])
        lo, hi = PLATOON_VIEW
        keep = np.flatnonzero((rel[:, 0] > lo - 10.0) & (rel[:, 0] < hi + 10.0))
        self.rec.log("platoon/vehicles", rr.Boxes2D(centers=rel[keep], sizes=sizes[keep],
                                                    colors=[colors[k] for k in keep], labels=[labels[k] for k in keep]))

    def log_episode_end(self, step: int, metrics: dict) -> None:
        self._put(self._episode_end, step, dict(metrics))

    def _episode_end(self, step: int, metrics: dict) -> None:
        self._t(step)
        text = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in metrics.items())
        self.rec.log("world/summary", rr.TextLog(text, level="INFO"))
        nums = {k: np.array([float(v)]) for k, v in metrics.items() if isinstance(v, (int, float, bool, np.number))}
        self.rec.log("world/episode_metrics", rr.AnyValues(**nums))

    # ------------------------------------------------------- coordinator
    def log_decision(self, tick: int, cmd, decision, scene) -> None:
        """The coordinator's decision for the world's ``tick`` (``WorldState.tick``: the world's timeline); the
        command, decision and scene are not changed after (a tick's own objects)."""
        self._put(self._decision, tick, cmd, decision, scene)

    def _decision(self, tick: int, cmd, decision, scene) -> None:
        self._t(tick)
        self._scalar("coord/mode", tick, 1.0 if cmd.mode == "S1" else 2.0)
        self._scalar("coord/decision_ms", tick, float(cmd.decision_ms))
        for typ, cav, detail in decision.events:
            if typ == "stand_in":
                continue
            self.rec.log("coord/events", rr.TextLog(f"{typ} cav={cav} {detail}", level="WARN"))
        if decision.trajectories is not None:
            traj = decision.trajectories  # (T, M', 2)
            strips = [traj[:, k, :] for k in range(traj.shape[1])]
            rows = decision.traj_rows
            colors = [COLORS[1] if scene["cav_index"][r] >= 0 else COLORS[0] for r in rows]
            self.rec.log("world/twin/trajectories", rr.LineStrips2D(strips, colors=colors, radii=0.15))
        if decision.replaced:
            rows = scene.cav_rows()
            pts = [[scene["x"][rows[r["cav"]]], scene["y"][rows[r["cav"]]]] for r in decision.replaced]
            self.rec.log("world/twin/replaced", rr.Points2D(pts, radii=2.0, colors=[(255, 200, 0)]))
        else:
            self.rec.log("world/twin/replaced", rr.Clear(recursive=False))

    # -------------------------------------------------------------- agent
    def log_proposal(self, tick: int, prop) -> None:
        """An agent's proposal for the world's ``tick`` (``LocalObs.tick``; a frozen message)."""
        self._put(self._proposal, tick, prop)

    def _proposal(self, tick: int, prop) -> None:
        self._t(tick)
        if prop.kind == "probs":
            self._scalar(f"agent/{prop.vid}/probs", tick, list(prop.probs))  # one series per meta-action
        else:
            self._scalar(f"agent/{prop.vid}/accel", tick, float(prop.accel))
        self._scalar(f"agent/{prop.vid}/compute_ms", tick, float(prop.compute_ms))
        if prop.error:
            self.rec.log(f"agent/{prop.vid}/policy_error", rr.TextLog(prop.error, level="ERROR"))

    def close(self) -> None:
        """Log what is queued (waiting for it), the drop count, then flush and disconnect."""
        self._q.put(None)
        self._thread.join()
        try:
            self._flush_series()
            self.rec.log("log/dropped", rr.AnyValues(dropped=np.array([self.dropped], dtype=np.int64),
                                                     errors=np.array([self.errors], dtype=np.int64)), static=True)
            self.rec.flush()
        except Exception:
            pass
        self.rec.disconnect()



