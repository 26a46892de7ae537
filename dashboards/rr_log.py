"""Rerun logging of a run: one recording shared by every process (same recording id).

Each process owns a ``RecordingStream`` (no global singleton) writing to its own file
sink (the launcher merges the parts into the ``--record`` file) and, with ``--viewer``,
to a viewer over gRPC.  Everything is batched per frame: one ``Boxes2D`` for all
vehicles, one ``AnyValues`` row holding the step's state columns for offline analysis.

Entity paths::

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

import numpy as np
import rerun as rr

from dashboards.blueprint import default_blueprint
from world.actions import COMMAND_KINDS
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


class RunLogger:
    def __init__(self, recording_id: str, role: str, ident: str, path: str | None, viewer_url: str | None):
        self.role, self.ident = role, ident
        self.rec = rr.RecordingStream("tricod", recording_id=recording_id)
        sinks = []
        if path:
            sinks.append(rr.FileSink(path))
        if viewer_url:
            sinks.append(rr.GrpcSink(viewer_url))
        self.rec.set_sinks(*sinks)
        self._static_done = False
        self.mode = "S2"

    def _t(self, step: int) -> None:
        self.rec.set_time(STEP, sequence=int(step))

    # ------------------------------------------------------------- world
    def log_static(self, env) -> None:
        lanes = env.cfg.lanes
        x0, x1 = 0.0, 3000.0
        strips = [[[x0, -2.0 + 4.0 * k], [x1, -2.0 + 4.0 * k]] for k in range(lanes + 1)]
        self.rec.log("world/lanes", rr.LineStrips2D(strips, colors=[(200, 200, 200)]), static=True)

        self.rec.send_blueprint(default_blueprint(env.n_cavs), make_active=True, make_default=True)
        self._static_done = True

    def log_properties(self, props: dict) -> None:
        """Run metadata as recording properties (``/__properties/run``; the viewer lists them), and a name."""
        self.rec.send_recording_name(f"{props.get('scenario')} {props.get('policy')} seed {props.get('seed')}")
        # keys prefixed: a component name shared with another entity's AnyValues (``seed`` of world/episode)
        # but of another type makes Rerun drop one of them
        self.rec.send_property("run", rr.AnyValues(**{f"run_{k}": [str(v)] for k, v in props.items()}))

    def log_config(self, scenario: str, variant: str | None, density, n_cavs: int | None) -> None:
        """What ``bench replay`` needs to rebuild the world (static)."""
        self.rec.log("world/config", rr.AnyValues(scenario=[scenario], variant=[variant or ""],
                                                  density=[str(density) if density is not None else ""],
                                                  n_cavs=np.array([n_cavs if n_cavs else 0], dtype=np.int64)),
                     static=True)

    def log_episode_start(self, tick: int, episode: int, seed: int, env) -> None:
        """Episode id, seed and the entity table (roles, lengths, hazard) of the new scene."""
        self._t(tick)
        self.rec.log("world/episode", rr.AnyValues(episode=np.array([episode], dtype=np.int64),
                                                   seed=np.array([seed], dtype=np.int64)))
        ents = env.road.vehicles + env.road.objects
        hz = env.scene.hazard_x, env.scene.hazard_end_x
        self.rec.log("world/meta", rr.AnyValues(
            role=np.array([getattr(e, "role", ROLE_STALLED) for e in ents], dtype=np.int64),
            length=np.array([e.LENGTH for e in ents], dtype=float),
            cav_cols=np.arange(env.n_cavs, dtype=np.int64),
            hazard=np.array([np.nan if h is None else h for h in hz], dtype=float)))

    def log_command(self, tick: int, commands) -> None:
        """The commands the world applied between state ``tick`` and ``tick + 1``."""
        self._t(tick)
        self.rec.log("world/command", rr.AnyValues(
            kind=np.array([COMMAND_KINDS.index(c.kind) for c in commands], dtype=np.int64),
            action=np.array([c.action for c in commands], dtype=np.int64),
            accel=np.array([c.accel for c in commands], dtype=float)))

    def log_world(self, env, tick: int, episode: int, step: int, cmd=None, frame: bool = False) -> None:
        """One world state: ``tick`` is the global step timeline, ``step`` the step in ``episode``; ``cmd``
        the command that led to it (its mode colours the CAVs: the world knows it from the command)."""
        if not self._static_done:
            self.log_static(env)
        self._t(tick)
        if cmd is not None:
            self.mode = cmd.mode
        ents = env.road.vehicles + env.road.objects
        pos = np.array([e.position for e in ents])
        kinds = []
        for e in ents:
            r = getattr(e, "role", ROLE_STALLED)
            kinds.append(BROKEN if r == ROLE_CAV and getattr(e, "broken", False) else r)
        colors = [COLORS[k] if k != ROLE_CAV else MODE_COLORS.get(self.mode, COLORS[ROLE_CAV]) for k in kinds]
        colors = [(255, 0, 255) if e.crashed else c for e, c in zip(ents, colors)]
        sizes = np.array([[e.LENGTH, e.WIDTH] for e in ents])
        labels = [f"CAV{e.cav_index}" if getattr(e, "role", ROLE_STALLED) == ROLE_CAV else "" for e in ents]
        self.rec.log("world/vehicles", rr.Boxes2D(centers=pos, sizes=sizes, colors=colors, labels=labels))
        one = env.trace(last=True)
        self.rec.log("world/state", rr.AnyValues(
            x=one.x[0], y=one.y[0], vx=one.vx[0], lane=one.lane[0].astype(np.int64),
            crashed=one.crashed[0].astype(np.int64), active=one.active[0].astype(np.int64),
            time=np.array([env.time]), episode=np.array([episode], dtype=np.int64),
            ep_step=np.array([step], dtype=np.int64)))
        hw = headways(one)[0]
        ttc = ttc_series(one)[0]
        drac = drac_series(one)[0]
        for c in env.cavs:
            i = c.cav_index
            self.rec.log(f"cav/{i}/speed", rr.Scalars(float(c.speed)))
            if np.isfinite(hw[i]):
                self.rec.log(f"cav/{i}/gap", rr.Scalars(float(hw[i])))
            if c.active:
                self.rec.log(f"cav/{i}/ttc", rr.Scalars(float(ttc[i])))
                self.rec.log(f"cav/{i}/drac", rr.Scalars(float(drac[i])))
            if c.last_action is not None:
                self.rec.log(f"cav/{i}/action", rr.Scalars(float(c.last_action)))
        if frame:
            img = env.render()
            if img is not None:
                self.rec.log("world/frame", rr.Image(img))

    def log_episode_end(self, step: int, metrics: dict) -> None:
        self._t(step)
        text = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in metrics.items())
        self.rec.log("world/summary", rr.TextLog(text, level="INFO"))
        nums = {k: np.array([float(v)]) for k, v in metrics.items() if isinstance(v, (int, float, bool, np.number))}
        self.rec.log("world/episode_metrics", rr.AnyValues(**nums))

    # ------------------------------------------------------- coordinator
    def log_decision(self, tick: int, cmd, decision, scene) -> None:
        """The coordinator's decision for the world's ``tick`` (``WorldState.tick``: the world's timeline)."""
        self._t(tick)
        self.rec.log("coord/mode", rr.Scalars(1.0 if cmd.mode == "S1" else 2.0))
        self.rec.log("coord/decision_ms", rr.Scalars(float(cmd.decision_ms)))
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
        """An agent's proposal for the world's ``tick`` (``LocalObs.tick``)."""
        self._t(tick)
        if prop.kind == "probs":
            self.rec.log(f"agent/{prop.vid}/probs", rr.BarChart(np.asarray(prop.probs)))
        else:
            self.rec.log(f"agent/{prop.vid}/accel", rr.Scalars(float(prop.accel)))
        self.rec.log(f"agent/{prop.vid}/compute_ms", rr.Scalars(float(prop.compute_ms)))

    def close(self) -> None:
        try:
            self.rec.flush()
        except Exception:
            pass
        self.rec.disconnect()



