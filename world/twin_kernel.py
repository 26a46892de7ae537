"""The twin world's batched look-ahead kernel (numba).

It re-implements, on arrays, what highway-env does each simulation step on a straight
road: HDVs decide with MOBIL (every ``LANE_CHANGE_DELAY``) and IDM, CAVs track a target
lane and target speed with highway-env's lateral controller and proportional speed
control, everybody moves with the kinematic bicycle model, crashed vehicles brake to a
stop.  IDM terms use the *deciding* vehicle's parameters with the other vehicle's speed,
as highway-env's ``IDMVehicle.acceleration`` does.

Collision test: each car is covered by three circles of radius width/2 along its axis
(centres at 0 and +-(length - width)/2); two cars collide when any pair of circles
overlaps.  The paper's single circle of radius length/2 would flag cars side by side in
adjacent 4 m lanes as colliding.
"""

from __future__ import annotations

import numpy as np
from numba import njit

KIND_HDV, KIND_CAV, KIND_STATIC, KIND_BROKEN, KIND_GHOST = 0, 1, 2, 3, 4
KP_A = 1 / 0.6  # ControlledVehicle.KP_A [1/s]
KP_HEADING = 1 / 0.2
KP_LATERAL = 1 / 0.6
MAX_STEERING = np.pi / 3
MAX_SPEED = 40.0
LANE_CHANGE_DELAY = 1.0  # [s]
CAV_ACC_MAX = 5.0  # PlatoonVehicle.ACC_MAX
CAV_BRAKE_MAX = 8.0  # PlatoonVehicle.BRAKE_MAX
BIG = 1e9


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _nz(x):
    if abs(x) > 1e-2:
        return x
    return 1e-2 if x >= 0 else -1e-2


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _wrap(x):
    while x > np.pi:
        x -= 2 * np.pi
    while x < -np.pi:
        x += 2 * np.pi
    return x


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _neighbours(i, lane, x, y, onlane_w, n):
    """Front and rear entity of i in ``lane`` (membership by |y - y_lane| <= w/2 + 1)."""
    yl = lane * onlane_w[0]
    hw = onlane_w[1]
    s = x[i]
    front, rear = -1, -1
    sf, sr = BIG, -BIG
    for j in range(n):
        if j == i or abs(y[j] - yl) > hw:
            continue
        if s <= x[j] and x[j] <= sf:
            sf, front = x[j], j
        elif x[j] < s and x[j] > sr:
            sr, rear = x[j], j
    return front, rear


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _idm(s, e, f, x, ch, sh, v, kind, v0, a_i, b_i, t_i, s0_i, d_i, limit):
    """highway-env IDMVehicle.acceleration of ego e (front f) with the parameters of vehicle s."""
    if e < 0 or kind[e] == KIND_STATIC:
        return 0.0
    tgt = min(max(v0[e], 0.0), limit)
    acc = a_i[s] * (1 - (max(v[e], 0.0) / abs(_nz(tgt))) ** d_i[s])
    if f >= 0:
        d = x[f] - x[e]
        ce, se = ch[e], sh[e]
        dv = (v[e] * ce - v[f] * ch[f]) * ce + (v[e] * se - v[f] * sh[f]) * se
        gap = s0_i[s] + v[e] * t_i[s] + v[e] * dv / (2 * np.sqrt(-a_i[s] * b_i[s]))
        acc -= a_i[s] * (gap / _nz(d)) ** 2
    return acc


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _steer(y, h, v, length, tlane, lane_w):
    """highway-env's lateral controller; returns the slip angle beta and sin(beta) it produces.

    The steering angle is atan(2 tan(slip)) and the bicycle model's beta = atan(tan(steer)/2),
    so unless the steering saturates, beta = slip and sin(beta) = the arcsin argument."""
    lat = y - tlane * lane_w
    hc = np.arcsin(min(max(-KP_LATERAL * lat / _nz(v), -1.0), 1.0))
    href = min(max(hc, -np.pi / 4), np.pi / 4)
    rate = KP_HEADING * _wrap(href - h)
    arg = min(max(length / 2 / _nz(v) * rate, -1.0), 1.0)
    slip = np.arcsin(arg)
    st = np.arctan(2 * np.tan(slip)) if abs(arg) > 0.85 else 0.0  # saturation needs |slip| > 1.0 rad
    if abs(st) > MAX_STEERING:
        beta = np.arctan(0.5 * np.tan(MAX_STEERING if st > 0 else -MAX_STEERING))
        return beta, np.sin(beta)
    return slip, arg


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _collide(i, j, x, y, h, length, width):
    if abs(x[i] - x[j]) > (length[i] + length[j]) / 2 + 0.5 or abs(y[i] - y[j]) > (length[i] + length[j]) / 2:
        return False
    r = (width[i] + width[j]) / 2
    oi = (length[i] - width[i]) / 2
    oj = (length[j] - width[j]) / 2
    ci, si, cj, sj = np.cos(h[i]), np.sin(h[i]), np.cos(h[j]), np.sin(h[j])
    for a in (-1.0, 0.0, 1.0):
        xa, ya = x[i] + a * oi * ci, y[i] + a * oi * si
        for b in (-1.0, 0.0, 1.0):
            dx = xa - (x[j] + b * oj * cj)
            dy = ya - (y[j] + b * oj * sj)
            if dx * dx + dy * dy < r * r:
                return True
    return False


@njit(cache=True, error_model="numpy", fastmath=True)
def simulate(x0, y0, h0, v0s, lane0, tlane0, kind, crashed0, length, width,
             a_i, b_i, t_i, s0_i, d_i, pol, gain, brake_imp, accmax, v0des, timer0, lc_en, brake_dec, accel0,
             tl_c, tv_c, cav_rows, n_lanes, lane_w, limit, dt, steps, record):
    """Simulate B candidates for ``steps`` steps.

    tl_c, tv_c: (B, M) target lane and target (desired) speed of every row per candidate.
    Returns margin (B, N) [m] (min over steps of the gap ahead, and in the target lane
    ahead/behind while changing lanes; -1 after a collision), collided (B, N) and, if
    ``record``, positions (B, steps, M, 2).
    """
    nb, m = tl_c.shape
    nc = cav_rows.shape[0]
    margin = np.full((nb, nc), BIG)
    collided = np.zeros((nb, nc), dtype=np.bool_)
    traj = np.zeros((nb, steps if record else 0, m, 2))
    cav_of = np.full(m, -1, np.int64)
    for k in range(nc):
        if cav_rows[k] >= 0:
            cav_of[cav_rows[k]] = k
    for b in range(nb):
        _run_one(b, x0, y0, h0, v0s, lane0, kind, crashed0, length, width, a_i, b_i, t_i, s0_i, d_i, pol, gain,
                 brake_imp, accmax, timer0, lc_en, brake_dec, accel0, tl_c, tv_c, cav_rows, cav_of, n_lanes, lane_w,
                 limit, dt, steps, record, margin, collided, traj)
    return margin, collided, traj


@njit(cache=True, error_model="numpy", fastmath=True)
def _run_one(b, x0, y0, h0, v0s, lane0, kind, crashed0, length, width, a_i, b_i, t_i, s0_i, d_i, pol, gain,
             brake_imp, accmax, timer0, lc_en, brake_dec, accel0, tl_c, tv_c, cav_rows, cav_of, n_lanes, lane_w,
             limit, dt, steps, record, margin, collided, traj):
    m = x0.shape[0]
    nc = cav_rows.shape[0]
    ow = np.array([lane_w, lane_w / 2 + 1.0])
    x, y, h, v = x0.copy(), y0.copy(), h0.copy(), v0s.copy()
    ch, sh = np.cos(h), np.sin(h)
    lane = lane0.copy()
    tl = tl_c[b].copy()
    tv = tv_c[b].copy()
    timer = timer0.copy()
    crashed = crashed0.copy()
    acc, st, sb = np.zeros(m), np.zeros(m), np.zeros(m)  # acceleration, slip angle beta, sin(beta)
    if True:
        for t in range(steps):
            # --- decide (all on the state at the start of the step) ---
            for i in range(m):
                k = kind[i]
                acc[i] = 0.0
                st[i] = 0.0
                sb[i] = 0.0
                if k == KIND_STATIC:
                    continue
                if crashed[i]:
                    acc[i] = -v[i]
                    continue
                if k == KIND_GHOST:  # beyond the window: its current acceleration, held
                    st[i], sb[i] = _steer(y[i], h[i], v[i], length[i], tl[i], lane_w)
                    acc[i] = accel0[i]
                    continue
                if k == KIND_HDV:
                    if lc_en[i] and lane[i] == tl[i] and timer[i] > LANE_CHANGE_DELAY:
                        timer[i] = 0.0
                        for side in (lane[i] - 1, lane[i] + 1):
                            if side < 0 or side >= n_lanes or abs(v[i]) < 1:
                                continue
                            nf, nr = _neighbours(i, side, x, y, ow, m)
                            nr_a = _idm(i, nr, nf, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                            nr_pa = _idm(i, nr, i, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                            if nr_pa < -brake_imp[i]:
                                continue
                            of, orr = _neighbours(i, lane[i], x, y, ow, m)
                            self_pa = _idm(i, i, nf, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                            self_a = _idm(i, i, of, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                            or_a = _idm(i, orr, i, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                            or_pa = _idm(i, orr, of, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                            jerk = self_pa - self_a + pol[i] * (nr_pa - nr_a + or_pa - or_a)
                            if jerk >= gain[i]:
                                tl[i] = side
                    st[i], sb[i] = _steer(y[i], h[i], v[i], length[i], tl[i], lane_w)
                    f, _r = _neighbours(i, lane[i], x, y, ow, m)
                    a = _idm(i, i, f, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                    if lane[i] != tl[i]:
                        f2, _r2 = _neighbours(i, tl[i], x, y, ow, m)
                        a = min(a, _idm(i, i, f2, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit))
                    acc[i] = min(max(a, -accmax[i]), accmax[i])
                else:  # CAV, broken CAV
                    st[i], sb[i] = _steer(y[i], h[i], v[i], length[i], tl[i], lane_w)
                    if k == KIND_BROKEN:
                        a = -min(brake_dec[i], max(v[i], 0.0) / dt)
                    else:
                        a = KP_A * (tv[i] - v[i])
                    acc[i] = min(max(a, -CAV_BRAKE_MAX), CAV_ACC_MAX)
            # --- move ---
            for i in range(m):
                if kind[i] == KIND_STATIC:
                    continue
                a = acc[i]
                if crashed[i]:
                    st[i] = 0.0
                    sb[i] = 0.0
                if v[i] > MAX_SPEED:
                    a = min(a, MAX_SPEED - v[i])
                beta = st[i]
                x[i] += v[i] * np.cos(h[i] + beta) * dt
                y[i] += v[i] * np.sin(h[i] + beta) * dt
                h[i] += v[i] * sb[i] / (length[i] / 2) * dt
                v[i] += a * dt
                if kind[i] == KIND_HDV or kind[i] == KIND_GHOST:
                    timer[i] += dt
                ch[i], sh[i] = np.cos(h[i]), np.sin(h[i])
                li = int(np.floor(y[i] / lane_w + 0.5))
                lane[i] = min(max(li, 0), n_lanes - 1)
            # --- collisions and margins ---
            for i in range(m):
                for j in range(i + 1, m):
                    if kind[i] == KIND_STATIC and kind[j] == KIND_STATIC:
                        continue
                    if _collide(i, j, x, y, h, length, width):
                        crashed[i] = crashed[i] or kind[i] != KIND_STATIC
                        crashed[j] = crashed[j] or kind[j] != KIND_STATIC
                        for q in (i, j):
                            if cav_of[q] >= 0:
                                collided[b, cav_of[q]] = True
            for k in range(nc):
                i = cav_rows[k]
                if i < 0:
                    continue
                if collided[b, k]:
                    margin[b, k] = -1.0
                    continue
                f, _r = _neighbours(i, lane[i], x, y, ow, m)
                d = BIG
                if f >= 0:
                    d = x[f] - x[i] - (length[f] + length[i]) / 2
                if lane[i] != tl[i]:
                    f2, r2 = _neighbours(i, tl[i], x, y, ow, m)
                    if f2 >= 0:
                        d = min(d, x[f2] - x[i] - (length[f2] + length[i]) / 2)
                    if r2 >= 0:
                        d = min(d, x[i] - x[r2] - (length[r2] + length[i]) / 2)
                margin[b, k] = min(margin[b, k], d)
            if record:
                for i in range(m):
                    traj[b, t, i, 0] = x[i]
                    traj[b, t, i, 1] = y[i]
