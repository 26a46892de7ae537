"""Formation keeping: a discrete LQR on each follower's spacing dynamics (python-control).

Spacing policy: constant time headway, d*_i = d0 + h v_i (bumper to bumper); with d0 = 2 m
and h = 0.2 s the reference gap at 25 m/s is 7 m, the authors' reference value.  (A
constant spacing with predecessor information only cannot be string stable; a time
headway can.)

State of follower i (predecessor p)::

    x = [e, dv, a]   e = gap - d0 - h v_i   [m]
                     dv = v_p - v_i         [m/s]
                     a  = a_i               [m/s^2]
    e'  = dv - h a
    dv' = a_p - a          (a_p: disturbance)
    a'  = (u - a) / tau    (actuator lag; tau = one control period in our world)

discretised with zero-order hold at T = the world's control period (1/15 s at the scenarios' 15 Hz;
``LQRConfig.at_rate``: T and tau follow the rate); u = -K x, K = dlqr(Ad, Bd, Q, R).
The leader tracks its cruise speed: u = k_v (v_ref - v).  Behind a vehicle that is not a
platoon member (an HDV: its commands are unknown) a CAV keeps the time headway ``h_traffic``
of an ACC instead, with the gain designed for it, and never exceeds the cruise command:
u = min(-K_traffic x, k_v (v_ref - v)).  Behind a mate far away the LQR would close at any speed:
it is capped at k_v (min(v_p + c(e), v_max) - v), c(e) = max(close_max, min(sqrt(2 b_c e), close_max_far)):
a wide gap closes faster, slowing as it shrinks (``closing_speed``).  A CAV with no mate ahead (the leader)
holds its cruise acceleration to ``lead_accel_spread`` while the nearest mate behind it in the lane lags more than
``lag_tolerance`` beyond its reference gap (``follower_lag``): a follower accelerates at most k_v (c(e) + dv), so a
leader accelerating harder after a slowdown would pull away from the platoon it leads.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import os
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from world.dimensions import DEFAULT_FREQUENCY
from world.observation import V_RANGE, X_RANGE, Y_RANGE_DEFAULT


@dataclass(frozen=True)
class LQRConfig:
    d0: float = 2.0  # standstill gap [m]
    h: float = 0.2  # time headway to a platoon mate [s]
    h_traffic: float = 1.2  # time headway to a vehicle outside the platoon [s]
    tau: float = 1 / DEFAULT_FREQUENCY  # actuator lag [s]: one control period
    dt: float = 1 / DEFAULT_FREQUENCY  # sampling period [s] (at_rate: another scenario rate)
    q: tuple[float, float, float] = (1.0, 1.0, 0.1)  # diagonal of Q
    r: float = 1.0  # R
    leader_gain: float = 0.5  # k_v [1/s]
    v_ref: float = 25.0  # leader cruise speed [m/s]
    v_max: float = 30.0  # no CAV is driven faster [m/s] (the top of the meta-actions' target speeds)
    close_max: float = 3.0  # a follower closes on its mate at most this fast [m/s] ...
    # ... or, from a wide gap, as fast as it can lose the speed again at close_decel before the reference
    # gap: sqrt(2 close_decel e) for a gap error e, at most close_max_far (close_decel 0: close_max only)
    close_decel: float = 1.0  # [m/s^2]
    close_max_far: float = 8.0  # [m/s]
    # a CAV with no mate ahead accelerates at most lead_accel_spread while its mate behind lags more than
    # lag_tolerance beyond its reference gap (the mate closes at most as fast as the leader pulls away)
    lead_accel_spread: float = 1.0  # [m/s^2]
    lag_tolerance: float = 5.0  # [m]
    accel_limit: tuple[float, float] = (-6.0, 3.0)  # [m/s^2]
    sense_range: float = 60.0  # predecessor searched within this gap [m]
    lane_tolerance: float = 2.0  # |dy| below this counts as the same lane [m]

    def at_rate(self, dt: float) -> "LQRConfig":
        """This design for a control period ``dt`` [s] (the sampling period and the actuator lag: one period)."""
        return self if dt == self.dt and dt == self.tau else dataclasses.replace(self, dt=dt, tau=dt)


def cache_dir() -> Path:
    """Where designed gains are kept across processes (``TRICOD_CACHE``, default ``~/.cache/tricod``)."""
    return Path(os.environ.get("TRICOD_CACHE") or Path.home() / ".cache" / "tricod")


@functools.lru_cache(maxsize=None)
def design(cfg: LQRConfig = LQRConfig(), h: float | None = None) -> np.ndarray:
    """The LQR gain K (1 x 3) for time headway ``h`` (default ``cfg.h``).

    Designed with python-control once per (config, headway, python-control version) and kept on disk
    (``cache_dir()``): importing python-control (scipy.signal, matplotlib) cost an agent process
    about 1.5 s at every start.  The cached gain is the designed one, bit for bit (``.npy``)."""
    h = cfg.h if h is None else h
    tag = hashlib.sha256(repr((cfg, h, metadata.version("control"))).encode()).hexdigest()[:24]
    f = cache_dir() / f"lqr-{tag}.npy"
    try:
        return np.load(f)
    except (OSError, ValueError):
        pass
    k = _design(cfg, h)
    try:
        f.parent.mkdir(parents=True, exist_ok=True)
        tmp = f.with_suffix(f".{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.save(fh, k)
        os.replace(tmp, f)
    except OSError:  # a read-only home: design again next time
        pass
    return k


def spacing_model(cfg: LQRConfig, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A follower's continuous-time spacing dynamics ``x' = A x + B u + E w``: x = [gap error, relative
    speed, own acceleration], u = acceleration command, w = the predecessor's acceleration."""
    a = np.array([[0.0, 1.0, -h], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0 / cfg.tau]])
    b = np.array([[0.0], [0.0], [1.0 / cfg.tau]])
    e = np.array([[0.0], [1.0], [0.0]])
    return a, b, e


def _discrete(cfg: LQRConfig, h: float):
    import control  # heavy (scipy.signal, matplotlib): only where a gain is designed or analysed

    a, b, e = spacing_model(cfg, h)
    sysd = control.c2d(control.ss(a, np.hstack([b, e]), np.eye(3), np.zeros((3, 2))), cfg.dt, method="zoh")
    return sysd.A, sysd.B[:, :1], sysd.B[:, 1:]


def _design(cfg: LQRConfig, h: float) -> np.ndarray:
    import control

    ad, bd, _ = _discrete(cfg, h)
    k, _, _ = control.dlqr(ad, bd, np.diag(cfg.q), np.array([[cfg.r]]))
    return np.asarray(k)


def string_gain(cfg: LQRConfig, h: float, n: int = 2000) -> tuple[float, float]:
    """The peak over frequency of |Gamma(e^{jwT})|, Gamma = a_i / a_{i-1} of the closed loop u = -K x (a
    follower's acceleration over its predecessor's), and the frequency [rad/s] where it peaks: string
    stable iff the peak is <= 1."""
    ad, bd, ed = _discrete(cfg, h)
    acl = ad - bd @ design(cfg, h)
    c = np.array([[0.0, 0.0, 1.0]])
    w = np.linspace(1e-4, np.pi / cfg.dt, n)
    g = [abs((c @ np.linalg.solve(np.exp(1j * om * cfg.dt) * np.eye(3) - acl, ed))[0, 0]) for om in w]
    i = int(np.argmax(g))
    return float(g[i]), float(w[i])


def reference_gap(v: float, cfg: LQRConfig = LQRConfig(), mate: bool = True) -> float:
    return cfg.d0 + (cfg.h if mate else cfg.h_traffic) * v


@dataclass
class FormationController:
    """One CAV's lower layer: local observation -> LQR acceleration (stateful: own acceleration)."""

    vid: int
    cfg: LQRConfig = field(default_factory=LQRConfig)

    def __post_init__(self):
        self.k = design(self.cfg)
        self.k_traffic = design(self.cfg, self.cfg.h_traffic)
        self._gains = {True: tuple(self.k[0].tolist()), False: tuple(self.k_traffic[0].tolist())}
        self.reset()

    def reset(self) -> None:
        self.prev_v: float | None = None
        self.a = 0.0

    def accel(self, obs) -> float:
        """Acceleration command [m/s^2] from one local observation (K x 6, world.observation: an array, or its
        rows of Python floats), on Python floats: an agent's every tick (``u = -K x`` summed in numpy's order,
        ``tests/agents/test_agent_kernels.py``)."""
        rows = obs.tolist() if isinstance(obs, np.ndarray) else obs
        cfg = self.cfg
        v = (rows[0][3] + 1) / 2 * (2 * V_RANGE) - V_RANGE
        if self.prev_v is not None:
            self.a = (v - self.prev_v) / cfg.dt
        self.prev_v = v
        lo, hi = cfg.accel_limit
        pred = predecessor(rows, cfg)
        cruise = cfg.leader_gain * (cfg.v_ref - v)
        if pred is None or not pred[2]:
            lag = follower_lag(rows, v, cfg)
            if lag is not None and lag > cfg.lag_tolerance:
                cruise = min(cruise, cfg.lead_accel_spread)
        if pred is None:
            u = cruise
        else:
            gap, dv, mate = pred
            e = gap - reference_gap(v, cfg, mate)
            k0, k1, k2 = self._gains[mate]
            u = -(k0 * e + k1 * dv + k2 * self.a)
            if not mate:
                u = min(u, cruise)
            else:  # closing a wide gap: at most closing_speed faster than the mate, never above v_max
                u = min(u, cfg.leader_gain * (min(v + dv + closing_speed(e, cfg), cfg.v_max) - v))
        return float(min(max(u, lo), hi))


def closing_speed(gap_error: float, cfg: LQRConfig = LQRConfig()) -> float:
    """How much faster than its mate a follower may drive to close a gap ``gap_error`` [m] too wide: close_max,
    or, farther, the speed it can shed at close_decel within the gap error (at most close_max_far)."""
    far = math.sqrt(2.0 * cfg.close_decel * max(gap_error, 0.0))
    return float(max(cfg.close_max, min(far, cfg.close_max_far)))


def follower_lag(obs, v: float, cfg: LQRConfig = LQRConfig()) -> float | None:
    """How far beyond its reference gap [m] the nearest platoon mate behind in the lane is, if one is within
    ``sense_range``."""
    best, dx_best = None, 0.0
    for r in obs[1:]:
        if r[0] > 0.5 and r[5] > 0.5:
            dx = r[1] * X_RANGE
            if dx < 0 and abs(r[2] * Y_RANGE_DEFAULT) < cfg.lane_tolerance and (best is None or dx > dx_best):
                best, dx_best = r, dx
    if best is None or -dx_best - 5.0 > cfg.sense_range:
        return None
    return -dx_best - 5.0 - reference_gap(v + best[3] * V_RANGE, cfg, True)


def predecessor(obs: np.ndarray, cfg: LQRConfig = LQRConfig()) -> tuple[float, float, bool] | None:
    """(bumper gap [m], relative speed [m/s], whether it is a platoon mate) of the nearest vehicle
    ahead in the lane, if any within ``sense_range`` (of equally near ones the first row; float64 arithmetic
    on Python floats: an agent's every tick)."""
    best, dx_best = None, 0.0
    rows = obs.tolist() if isinstance(obs, np.ndarray) else obs
    for r in rows[1:]:
        if r[0] > 0.5:
            dx = r[1] * X_RANGE
            if dx > 0 and abs(r[2] * Y_RANGE_DEFAULT) < cfg.lane_tolerance and (best is None or dx < dx_best):
                best, dx_best = r, dx
    if best is None:
        return None
    gap = dx_best - 5.0
    if gap > cfg.sense_range:
        return None
    return gap, best[3] * V_RANGE, best[5] > 0.5
