"""The twin world's batched look-ahead kernel (numba).

It re-implements, on arrays, what highway-env does each simulation step on a straight
road: HDVs decide with MOBIL (every ``LANE_CHANGE_DELAY``) and IDM, CAVs track a target
lane and target speed with highway-env's lateral controller and proportional speed
control, everybody moves with the kinematic bicycle model, crashed vehicles brake to a
stop, HDVs and ghosts never reverse (as ``world.vehicles.HDV``).  Collision test:
highway-env's, oriented rectangles (separating axes) that overlap or will within one step
at their velocities (``_collide``).  Margin: the shield's stopping-distance margin per CAV
and step (``_cav_margin``, ``world.shield``).  A candidate may hold a fixed acceleration for a CAV
(``ac_c``): the emergency brake is -cav_brake_max, stopping at standstill.

All compiled functions stay in this one file: numba's disk cache does not follow imports, so a
helper edited in another module would run stale.  How it is fast: docs/twin.md, "Speed".
"""

from __future__ import annotations

import numpy as np
from numba import njit

KIND_HDV, KIND_CAV, KIND_STATIC, KIND_BROKEN, KIND_GHOST = 0, 1, 2, 3, 4
STANDING_SPEED = 1.0  # [m/s] a body slower than this stays where it is within the look-ahead (a crashed one's peer)
SLIDE_TIME = 1.0  # [s] highway-env brakes a crashed car at -v (``Vehicle.clip_actions``), steering 0: it slides
                  # v x 1 s further along its heading to rest, beyond the look-ahead's reach
BIG = 1e9
# order of the shield parameters (world.shield.ShieldConfig.kernel_params)
P_DMIN, P_RHO_HDV, P_RHO_MATE, P_B_HDV, P_B_CAV, P_B_REAR, P_RHO_REAR, P_LC_DONE, P_STOPPING, P_RECT = range(10)
P_CAV_ACC, P_CAV_LIMIT = 10, 11  # a CAV's command limits (world.dimensions: parameters, not constants)
J = dict(cache=True, error_model="numpy", fastmath=True)

KP_A = 1 / 0.6  # ControlledVehicle.KP_A [1/s]
KP_HEADING = 1 / 0.2
KP_LATERAL = 1 / 0.6
MAX_STEERING = np.pi / 3
MAX_SPEED = 40.0
LANE_CHANGE_DELAY = 1.0  # [s]
FREE = 1e8  # ac_c at or above this: the CAV tracks its target speed (no NaN: fastmath assumes none)


# |sin(slip)| above which highway-env's steering saturates: |arctan(2 tan(slip))| > MAX_STEERING
SAT_ARG = np.sin(np.arctan(0.5 * np.tan(MAX_STEERING)))
SAT_BETA = np.arctan(0.5 * np.tan(MAX_STEERING))  # the bicycle model's slip angle at full steering


@njit(inline="always", **J)
def _nz(x):
    if abs(x) > 1e-2:
        return x
    return 1e-2 if x >= 0 else -1e-2


@njit(inline="always", **J)
def _wrap(x):
    while x > np.pi:
        x -= 2 * np.pi
    while x < -np.pi:
        x += 2 * np.pi
    return x


@njit(inline="always", **J)
def _sort_lanes(order, x, y, n_lanes, lane_w, members, count):
    """Sort ``order`` by x (insertion sort) and bucket it per lane: lane L holds the entities
    with |y - L w| <= w/2 + 1 (highway-env's on-lane test with a 1 m margin), by increasing x."""
    m = order.shape[0]
    for a in range(1, m):
        j = order[a]
        xj = x[j]
        b = a - 1
        while b >= 0 and x[order[b]] > xj:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = j
    hw = lane_w / 2 + 1.0
    for ln in range(n_lanes):
        count[ln] = 0
    for a in range(m):
        j = order[a]
        lo = max(int(np.ceil((y[j] - hw) / lane_w)), 0)
        hi = min(int(np.floor((y[j] + hw) / lane_w)), n_lanes - 1)
        for ln in range(lo, hi + 1):
            members[ln, count[ln]] = j
            count[ln] += 1


@njit(inline="always", **J)
def _neighbours(i, ln, x, members, count):
    """Front (x >= x_i) and rear (x < x_i) entity of i in lane ``ln``."""
    s = x[i]
    rear = -1
    for a in range(count[ln]):
        j = members[ln, a]
        if j == i:
            continue
        if x[j] >= s:
            return j, rear
        rear = j
    return -1, rear


@njit(inline="always", **J)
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


@njit(inline="always", **J)
def _steer(y, h, v, length, tlane, lane_w):
    """highway-env's lateral controller; returns the slip angle beta and sin(beta) it produces.

    The steering angle is atan(2 tan(slip)) and the bicycle model's beta = atan(tan(steer)/2),
    so beta = slip unless the steering saturates, which happens when |sin(slip)| > SAT_ARG."""
    lat = y - tlane * lane_w
    hc = np.arcsin(min(max(-KP_LATERAL * lat / _nz(v), -1.0), 1.0))
    href = min(max(hc, -np.pi / 4), np.pi / 4)
    rate = KP_HEADING * _wrap(href - h)
    arg = min(max(length / 2 / _nz(v) * rate, -1.0), 1.0)
    if arg > SAT_ARG:
        return SAT_BETA, SAT_ARG
    if arg < -SAT_ARG:
        return -SAT_BETA, -SAT_ARG
    return np.arcsin(arg), arg


@njit(inline="always", **J)
def _half_extent(ux, uy, ci, si, li, wi):
    """Half the extent of a length x width rectangle with heading (ci, si) along axis (ux, uy)."""
    return 0.5 * li * abs(ux * ci + uy * si) + 0.5 * wi * abs(-ux * si + uy * ci)


@njit(inline="always", **J)
def _collide_circles(i, j, x, y, ch, sh, length, width):
    """The former test, for the ablation: three circles of radius width/2 along each car."""
    r2 = ((width[i] + width[j]) / 2) ** 2
    oi = (length[i] - width[i]) / 2
    oj = (length[j] - width[j]) / 2
    for a in range(-1, 2):
        xa, ya = x[i] + a * oi * ch[i], y[i] + a * oi * sh[i]
        for b in range(-1, 2):
            dx = xa - (x[j] + b * oj * ch[j])
            dy = ya - (y[j] + b * oj * sh[j])
            if dx * dx + dy * dy < r2:
                return True
    return False


@njit(inline="always", **J)
def _collide(i, j, x, y, ch, sh, v, length, width, dt, rect=True):
    """highway-env's contact test: the oriented rectangles overlap, or will within one step (``dt``) at their
    velocities.  highway-env counts both as a crash (``RoadObject.handle_collisions``: a pair whose projections
    on an edge normal overlap once one of them is swept by the relative displacement gets an impact, and
    ``Vehicle.step`` marks it crashed), so two cars that pass within one step's travel of each other crash
    although their bodies never touch.  Separating-axis test on the four edge normals, each interval swept as
    ``utils.are_polygons_intersecting`` does; the distance pre-check takes the faster of the two (highway-env:
    the first of the pair), so the twin never misses a crash that highway-env would count.  Returns 2 where
    the bodies overlap (crashed now), 1 where they will within the step (highway-env: crashed at the next
    step, after it moved once more on its own command), else 0; ``dt`` = 0: the plain overlap test."""
    dx, dy = x[j] - x[i], y[j] - y[i]
    s = max(abs(v[i]), abs(v[j])) * dt
    reach = 0.5 * (np.sqrt(length[i] ** 2 + width[i] ** 2) + np.sqrt(length[j] ** 2 + width[j] ** 2)) + s
    if abs(dx) > reach or abs(dy) > reach:
        return 0
    if not rect:
        return 2 if _collide_circles(i, j, x, y, ch, sh, length, width) else 0
    ddx = (v[i] * ch[i] - v[j] * ch[j]) * dt  # displacement of i relative to j in one step
    ddy = (v[i] * sh[i] - v[j] * sh[j]) * dt
    overlap = True
    for a in range(4):
        k = i if a < 2 else j
        ux, uy = (ch[k], sh[k]) if a % 2 == 0 else (-sh[k], ch[k])
        r = (_half_extent(ux, uy, ch[i], sh[i], length[i], width[i])
             + _half_extent(ux, uy, ch[j], sh[j], length[j], width[j]))
        c = dx * ux + dy * uy
        p = ddx * ux + ddy * uy
        if c - max(p, 0.0) >= r or c - min(p, 0.0) <= -r:
            return 0
        overlap = overlap and abs(c) < r
    return 2 if overlap else 1


@njit(inline="always", **J)
def _braked(v, b, t):
    t = min(max(t, 0.0), v / b)
    return v * t - 0.5 * b * t * t


@njit(inline="always", **J)
def _closing(v_f, v_l, rho, b_f, b_l):
    """world.shield.closing_distance, compiled: the most a follower closes in before both stand."""
    v_f = max(v_f, 0.0)
    v_l = max(v_l, 0.0)
    t_f = rho + v_f / b_f
    t_l = v_l / b_l
    t_eq = (v_f - v_l + b_f * rho) / (b_f - b_l) if b_f > b_l else -1.0  # where the speeds meet
    if t_eq < rho or t_eq > min(t_f, t_l):
        t_eq = rho
    best = 0.0
    for t in (rho, t_f, t_l, t_eq):
        s_f = v_f * min(t, rho)
        if t > rho:
            s_f += _braked(v_f, b_f, t - rho)
        best = max(best, s_f - _braked(v_l, b_l, t))
    return best


@njit(inline="always", **J)
def _lead_margin(i, f, x, v, acc, kind, crashed, length, brake_dec, sp, dt):
    """Gap from CAV i to the entity f ahead minus the gap i needs to stop if f brakes its hardest.

    An HDV ahead may have braked at ``hdv_brake_max`` during the step just simulated, whatever the twin predicted
    for it (IDM: an HDV under a scripted or aggressive brake keeps braking where IDM accelerates): its speed is
    judged as if it had (the position does not change within the step: positions move at the step's starting
    speed).  So the margin after one step holds for every HDV within the contract, not only the predicted one,
    and the emergency brake stays available at the next tick (RSS's proper response)."""
    gap = x[f] - x[i] - (length[f] + length[i]) / 2
    k = kind[f]
    v_lead = v[f]
    if k == KIND_HDV or k == KIND_GHOST:
        v_lead = max(v[f] - max(acc[f] + sp[P_B_HDV], 0.0) * dt, 0.0)
    if k == KIND_STATIC or crashed[f]:
        need = _closing(v[i], 0.0, sp[P_RHO_HDV], sp[P_B_CAV], 1.0)
    elif k == KIND_CAV:
        need = _closing(v[i], v[f], sp[P_RHO_MATE], sp[P_B_CAV], sp[P_B_CAV])
    elif k == KIND_BROKEN:  # brakes at its known breakdown deceleration
        b_l = brake_dec[f] if brake_dec[f] > 0 else sp[P_B_CAV]
        need = _closing(v[i], v[f], sp[P_RHO_MATE], sp[P_B_CAV], b_l)
    else:
        need = _closing(v[i], v_lead, sp[P_RHO_HDV], sp[P_B_CAV], sp[P_B_HDV])
    return gap - need * sp[P_STOPPING] - sp[P_DMIN]


@njit(inline="always", **J)
def _rear_margin(i, r, x, v, kind, length, sp):
    """Gap from the vehicle r behind CAV i (in i's target lane) minus what r needs if i brakes."""
    gap = x[i] - x[r] - (length[r] + length[i]) / 2
    if kind[r] == KIND_STATIC:
        return BIG
    if kind[r] == KIND_CAV or kind[r] == KIND_BROKEN:
        need = _closing(v[r], v[i], sp[P_RHO_MATE], sp[P_B_CAV], sp[P_B_CAV])
    else:
        need = _closing(v[r], v[i], sp[P_RHO_REAR], sp[P_B_REAR], sp[P_B_REAR])
    return gap - need * sp[P_STOPPING] - sp[P_DMIN]


@njit(inline="always", **J)
def _cav_margin(i, x, y, v, acc, ch, sh, kind, crashed, length, width, brake_dec, tl, n_lanes, lane_w,
                members, count, sp, dt):
    """The shield's margin of CAV i now: the worst over the lanes its body overlaps and its target lane, and
    over standing bodies (crashed, static, or below ``STANDING_SPEED``) that reach into its path from another
    lane: askew, a crashed car, or one turned across the lanes by a lane change at walking pace."""
    ext = _half_extent(0.0, 1.0, ch[i], sh[i], length[i], width[i])
    lo = max(int(np.ceil((y[i] - ext) / lane_w - 0.5)), 0)
    hi = min(int(np.floor((y[i] + ext) / lane_w + 0.5)), n_lanes - 1)
    d = BIG
    # standing bodies ahead overlapping i laterally, whatever lane their centre is in (a crashed one anywhere
    # on its way to rest)
    for j in range(x.shape[0]):
        if j != i and x[j] > x[i] and (kind[j] == KIND_STATIC or crashed[j] or abs(v[j]) < STANDING_SPEED):
            rest = y[j] + (max(v[j], 0.0) * sh[j] * SLIDE_TIME if crashed[j] else 0.0)
            off = max(0.0, max(min(y[j], rest) - y[i], y[i] - max(y[j], rest)))
            if off < ext + _half_extent(0.0, 1.0, ch[j], sh[j], length[j], width[j]):
                d = min(d, _lead_margin(i, j, x, v, acc, kind, crashed, length, brake_dec, sp, dt))
    for ln in range(min(lo, tl[i]), max(hi, tl[i]) + 1):
        if ln != tl[i] and (ln < lo or ln > hi):
            continue
        f, _r = _neighbours(i, ln, x, members, count)
        if f >= 0:
            d = min(d, _lead_margin(i, f, x, v, acc, kind, crashed, length, brake_dec, sp, dt))
    if abs(y[i] - tl[i] * lane_w) > sp[P_LC_DONE]:
        _f, r = _neighbours(i, tl[i], x, members, count)
        if r >= 0:
            d = min(d, _rear_margin(i, r, x, v, kind, length, sp))
    return d


@njit(**J)
def _scratch(x0, cav_rows, n_lanes):
    """What ``_run_one`` needs beside the scene: each row's CAV index (-1: none), the rows by x, its work arrays."""
    m = x0.shape[0]
    cav_of = np.full(m, -1, np.int64)
    for k in range(cav_rows.shape[0]):
        if cav_rows[k] >= 0:
            cav_of[cav_rows[k]] = k
    order0 = np.argsort(x0, kind="mergesort")
    work = (np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m),
            np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m, np.int64), np.empty(m, np.int64),
            np.empty(m, np.bool_), np.empty(m, np.int64), np.empty((n_lanes, m), np.int64),
            np.empty(n_lanes, np.int64), np.empty(m, np.bool_))
    return cav_of, order0, work


@njit(**J)
def simulate(x0, y0, h0, v0s, lane0, kind, crashed0, length, width,
             a_i, b_i, t_i, s0_i, d_i, pol, gain, brake_imp, accmax, timer0, lc_en, brake_dec, accel0,
             tl_c, tv_c, ac_c, cav_rows, sp, n_lanes, lane_w, limit, dt, steps, record):
    """Simulate B candidates for ``steps`` steps.  tl_c, tv_c: (B, M) target lane and target speed of
    every row per candidate; ac_c: (B, M) fixed acceleration of a CAV row (>= FREE: track the target
    speed); sp: the shield's parameters (``P_*``).  Returns margin (B, N) [m] (min over steps of
    ``_cav_margin``; -1 after a collision), collided (B, N) and, if ``record``, (B, steps, M, 3): x, y, v."""
    nb, m = tl_c.shape
    nc = cav_rows.shape[0]
    margin = np.full((nb, nc), BIG)
    collided = np.zeros((nb, nc), dtype=np.bool_)
    traj = np.zeros((nb, steps if record else 0, m, 3))
    cav_of, order0, work = _scratch(x0, cav_rows, n_lanes)
    for b in range(nb):
        _run_one(b, x0, y0, h0, v0s, lane0, kind, crashed0, length, width, a_i, b_i, t_i, s0_i, d_i, pol, gain,
                 brake_imp, accmax, timer0, lc_en, brake_dec, accel0, tl_c, tv_c, ac_c, cav_rows, cav_of, order0, sp,
                 n_lanes, lane_w, limit, dt, steps, record, margin, collided, traj, work)
    return margin, collided, traj


@njit(**J)
def _run_one(b, x0, y0, h0, v0s, lane0, kind, crashed0, length, width, a_i, b_i, t_i, s0_i, d_i, pol, gain,
             brake_imp, accmax, timer0, lc_en, brake_dec, accel0, tl_c, tv_c, ac_c, cav_rows, cav_of, order0, sp,
             n_lanes, lane_w, limit, dt, steps, record, margin, collided, traj, work):
    m = x0.shape[0]
    nc = cav_rows.shape[0]
    x, y, h, v, ch, sh, tv, timer, acc, st, sb, lane, tl, crashed, order, members, count, pend = work
    lmax = 0.0
    for i in range(m):
        x[i], y[i], h[i], v[i] = x0[i], y0[i], h0[i], v0s[i]
        ch[i], sh[i] = np.cos(h[i]), np.sin(h[i])
        lane[i], tl[i], tv[i] = lane0[i], tl_c[b, i], tv_c[b, i]
        timer[i], crashed[i], order[i] = timer0[i], crashed0[i], order0[i]
        pend[i] = False  # contact within the last step: crashed after this one
        lmax = max(lmax, length[i])
    _sort_lanes(order, x, y, n_lanes, lane_w, members, count)
    for t in range(steps):
        # --- decide (all on the state at the start of the step) ---
        for i in range(m):
            k = kind[i]
            acc[i], st[i], sb[i] = 0.0, 0.0, 0.0
            if k == KIND_STATIC:
                continue
            if crashed[i]:
                acc[i] = -v[i]
                continue
            if k == KIND_GHOST:  # beyond the window: its current acceleration, held (no reversing)
                st[i], sb[i] = _steer(y[i], h[i], v[i], length[i], tl[i], lane_w)
                acc[i] = max(accel0[i], -max(v[i], 0.0) / dt)
                continue
            if k == KIND_HDV:
                of, orr = _neighbours(i, lane[i], x, members, count)
                if lc_en[i] and lane[i] == tl[i] and timer[i] > LANE_CHANGE_DELAY:
                    timer[i] = 0.0
                    for side in range(lane[i] - 1, lane[i] + 2, 2):
                        if side < 0 or side >= n_lanes or abs(v[i]) < 1:
                            continue
                        nf, nr = _neighbours(i, side, x, members, count)
                        nr_a = _idm(i, nr, nf, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                        nr_pa = _idm(i, nr, i, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                        if nr_pa < -brake_imp[i]:
                            continue
                        self_pa = _idm(i, i, nf, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                        self_a = _idm(i, i, of, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                        or_a = _idm(i, orr, i, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                        or_pa = _idm(i, orr, of, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                        jerk = self_pa - self_a + pol[i] * (nr_pa - nr_a + or_pa - or_a)
                        if jerk >= gain[i]:
                            tl[i] = side
                st[i], sb[i] = _steer(y[i], h[i], v[i], length[i], tl[i], lane_w)
                a = _idm(i, i, of, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit)
                if lane[i] != tl[i]:
                    f2, _r2 = _neighbours(i, tl[i], x, members, count)
                    a = min(a, _idm(i, i, f2, x, ch, sh, v, kind, tv, a_i, b_i, t_i, s0_i, d_i, limit))
                acc[i] = max(min(max(a, -accmax[i]), accmax[i]), -max(v[i], 0.0) / dt)  # HDVs do not reverse
            else:  # CAV, broken CAV
                st[i], sb[i] = _steer(y[i], h[i], v[i], length[i], tl[i], lane_w)
                fixed = ac_c[b, i]
                if k == KIND_BROKEN:
                    a = -min(brake_dec[i], max(v[i], 0.0) / dt)
                elif fixed < FREE:  # a commanded acceleration; braking stops at standstill
                    a = max(fixed, -max(v[i], 0.0) / dt) if fixed < 0 else fixed
                else:
                    a = KP_A * (tv[i] - v[i])
                acc[i] = min(max(a, -sp[P_CAV_LIMIT]), sp[P_CAV_ACC])
        # --- move (kinematic bicycle model) ---
        for i in range(m):
            k = kind[i]
            if k == KIND_STATIC:
                continue
            a = acc[i]
            if v[i] > MAX_SPEED:
                a = min(a, MAX_SPEED - v[i])
            s_b = sb[i]
            c_b = np.sqrt(1.0 - s_b * s_b)  # |beta| < pi/2
            x[i] += v[i] * (ch[i] * c_b - sh[i] * s_b) * dt  # cos(h + beta)
            y[i] += v[i] * (sh[i] * c_b + ch[i] * s_b) * dt  # sin(h + beta)
            if s_b != 0.0:
                h[i] += v[i] * s_b / (length[i] / 2) * dt
                ch[i], sh[i] = np.cos(h[i]), np.sin(h[i])
            v[i] += a * dt
            if k == KIND_HDV or k == KIND_GHOST:
                timer[i] += dt
            li = int(np.floor(y[i] / lane_w + 0.5))
            lane[i] = min(max(li, 0), n_lanes - 1)
        _sort_lanes(order, x, y, n_lanes, lane_w, members, count)
        # --- collisions (sweep in x) and margins ---
        vmax = 0.0
        for i in range(m):
            vmax = max(vmax, abs(v[i]))
            if pend[i]:  # highway-env: the impact of the last step's contact lands now
                crashed[i], pend[i] = True, False
        sweep = lmax + 0.5 + vmax * dt  # no pair farther apart in x can touch within a step
        for p in range(m):
            i = order[p]
            for q in range(p + 1, m):
                j = order[q]
                if x[j] - x[i] > sweep:
                    break
                if kind[i] == KIND_STATIC and kind[j] == KIND_STATIC:
                    continue
                hit = _collide(i, j, x, y, ch, sh, v, length, width, dt, sp[P_RECT] > 0.5)
                if hit:
                    if hit == 2:
                        crashed[i] = crashed[i] or kind[i] != KIND_STATIC
                        crashed[j] = crashed[j] or kind[j] != KIND_STATIC
                    else:
                        pend[i] = pend[i] or (kind[i] != KIND_STATIC and not crashed[i])
                        pend[j] = pend[j] or (kind[j] != KIND_STATIC and not crashed[j])
                    if cav_of[i] >= 0:
                        collided[b, cav_of[i]] = True
                    if cav_of[j] >= 0:
                        collided[b, cav_of[j]] = True
        for k in range(nc):
            i = cav_rows[k]
            if i < 0:
                continue
            if collided[b, k]:
                margin[b, k] = -1.0
                continue
            d = _cav_margin(i, x, y, v, acc, ch, sh, kind, crashed, length, width, brake_dec, tl, n_lanes, lane_w,
                            members, count, sp, dt)
            margin[b, k] = min(margin[b, k], d)
        if record:
            for i in range(m):
                traj[b, t, i, 0], traj[b, t, i, 1], traj[b, t, i, 2] = x[i], y[i], v[i]


# ------------------------------------------------------------------ the priority projection's search
# agents.tricod.projection.project_priority (its module docstring has the rules) compiled: the same choices, each joint
# action simulated once by _run_one (as ``simulate`` does it); tests/world/test_twin.py checks it against the
# readable version (``lazy=False``).
LEFT_A, RIGHT_A, BRAKE_A, N_OPTS = 0, 1, 5, 6  # world.actions: LEFT, RIGHT, BRAKE, SHIELD_ACTIONS


@njit(**J)
def priority_search(x0, y0, h0, v0s, lane0, kind, crashed0, length, width,
                    a_i, b_i, t_i, s0_i, d_i, pol, gain, brake_imp, accmax, timer0, lc_en, brake_dec, accel0,
                    tl0, tv0, ks, cols, lane_of, speed_of, cav_rows, sp, n_lanes, lane_w, limit, dt, steps, brake,
                    opts, feasible, changing, active, order, discipline, emergency):
    """The strict Algorithm 1 over the CAVs in ``order``: opts (N, 6) each CAV's options in rank order (BRAKE
    last), feasible (N, 6), changing (N,) the lane change under way (+1 / -1 / 0), active (N,).  Returns the
    joint action (N,), each assessed CAV's first-ranked option's margin against the proposals (-1 after a
    collision), the final joint's margin and collided (N,), and how many joints were simulated."""
    m, nc = x0.shape[0], opts.shape[0]
    cap = 12 * nc + 2  # at most six new joints per assessment, two passes, and the two joints checked
    memo_j = np.empty((cap, nc), np.int64)
    memo_m = np.empty((cap, nc))
    memo_c = np.empty((cap, nc), np.bool_)
    count = np.zeros(1, np.int64)
    row0, no_record = np.int64(0), np.bool_(False)  # typed, not literals: ``_run_one`` compiles once for both kernels
    tl_c, tv_c, ac_c = np.empty((1, m), np.int64), np.empty((1, m)), np.empty((1, m))
    margin, collided = np.empty((1, nc)), np.zeros((1, nc), np.bool_)
    traj = np.zeros((1, 0, m, 3))
    cav_of, order0, work = _scratch(x0, cav_rows, n_lanes)
    top = np.zeros(nc, np.int64)
    for i in range(nc):
        for a in range(N_OPTS):
            if feasible[i, a]:
                top[i] = a
                break
    proposal = np.empty(nc, np.int64)
    for i in range(nc):
        proposal[i] = opts[i, top[i]]
    first = np.zeros(nc)
    first_set = np.zeros(nc, np.bool_)
    joint = proposal.copy()

    def sim(cand):  # the memo row of joint ``cand``, simulated if new
        for r in range(count[0]):
            same = True
            for k in range(nc):
                if memo_j[r, k] != cand[k]:
                    same = False
                    break
            if same:
                return r
        for c in range(m):
            tl_c[0, c], tv_c[0, c], ac_c[0, c] = tl0[c], tv0[c], 2 * FREE
        for k in range(ks.shape[0]):
            act = cand[ks[k]]
            c = cols[k]
            tl_c[0, c], tv_c[0, c] = lane_of[k, act], speed_of[k, act]
            if act == BRAKE_A:
                ac_c[0, c] = -brake
        margin[0, :] = BIG
        collided[0, :] = False
        _run_one(row0, x0, y0, h0, v0s, lane0, kind, crashed0, length, width, a_i, b_i, t_i, s0_i, d_i, pol, gain,
                 brake_imp, accmax, timer0, lc_en, brake_dec, accel0, tl_c, tv_c, ac_c, cav_rows, cav_of, order0, sp,
                 n_lanes, lane_w, limit, dt, steps, no_record, margin, collided, traj, work)
        r = count[0]
        memo_j[r, :], memo_m[r, :], memo_c[r, :] = cand, margin[0], collided[0]
        count[0] = r + 1
        return r

    def ok(r, j):
        return (not memo_c[r, j]) and memo_m[r, j] >= 0.0

    def lateral(a):
        return a == LEFT_A or a == RIGHT_A

    def safe(i, a, r, rb, check_others):  # CAV i's option a (joint row r; rb: the joint now) is safe
        if not feasible[i, a] or not ok(r, i):
            return False
        start = lateral(opts[i, a]) and changing[i] == 0
        for j in range(nc):
            if active[j] and j != i:
                if ok(rb, j) and not ok(r, j):  # another CAV that is safe now stays safe
                    return False
                if check_others and start and not ok(r, j):  # a second change at once: all others safe
                    return False
        return True

    def assess(i):  # CAV i's choice against the others at ``joint`` (no closure inside it: numba would
        # silently lose its writes to the arrays it captures)
        cand = joint.copy()
        base = 0
        for a in range(N_OPTS):
            if opts[i, a] == joint[i]:
                base = a
                break
        t = top[i]
        if not first_set[i]:
            cand[i] = opts[i, 0]
            r0 = sim(cand)
            first[i] = -1.0 if memo_c[r0, i] else memo_m[r0, i]
            first_set[i] = True
        cand[i] = opts[i, t]
        rt = sim(cand)
        cand[i] = opts[i, base]
        rb = sim(cand)
        busy = False
        for j in range(nc):
            if active[j] and j != i and (changing[j] != 0 or (lateral(joint[j]) and changing[j] == 0)):
                busy = True
        check_others = busy and discipline
        abort_t = lateral(opts[i, t]) and changing[i] != 0
        if safe(i, t, rt, rb, check_others) and not abort_t:
            return opts[i, t]
        rows = np.empty(N_OPTS, np.int64)
        for a in range(N_OPTS):
            cand[i] = opts[i, a]
            rows[a] = sim(cand)
        for tier in range(2):
            for a in range(N_OPTS):
                if safe(i, a, rows[a], rb, check_others) and (tier == 1 or not (lateral(opts[i, a]) and changing[i] != 0)):
                    return opts[i, a]
        any_free = False
        for a in range(N_OPTS):
            any_free = any_free or (feasible[i, a] and not memo_c[rows[a], i])
        if (feasible[i, N_OPTS - 1] and not memo_c[rows[N_OPTS - 1], i]) or not any_free:
            if emergency:
                return BRAKE_A
            best = 0
            for a in range(1, N_OPTS - 1):
                if memo_m[rows[a], i] > memo_m[rows[best], i]:
                    best = a
            return opts[i, best]
        best, best_m = -1, -np.inf
        for a in range(N_OPTS):
            if feasible[i, a] and not memo_c[rows[a], i] and (best < 0 or memo_m[rows[a], i] > best_m):
                best, best_m = a, memo_m[rows[a], i]
        return opts[i, best]

    for i in order:
        joint[i] = assess(i)
    rf = sim(joint)
    redo = np.zeros(nc, np.bool_)
    for i in order:
        redo[i] = not ok(rf, i) or joint[i] != proposal[i]
    for i in order:  # second pass: every CAV not safe, or not at its proposal, under the first pass's joint
        if redo[i]:
            joint[i] = assess(i)
    r = sim(joint)
    return joint, first, memo_m[r].copy(), memo_c[r].copy(), count[0]
