"""The shield's geometry and margin inside the twin kernel (numba): whole-body contact and the
stopping-distance margin of ``world.shield``, per CAV and step.  Called by ``world.twin_kernel``."""

from __future__ import annotations

import numpy as np
from numba import njit

KIND_HDV, KIND_CAV, KIND_STATIC, KIND_BROKEN, KIND_GHOST = 0, 1, 2, 3, 4
BIG = 1e9
# order of the shield parameters (world.shield.ShieldConfig.kernel_params)
P_DMIN, P_RHO_HDV, P_RHO_MATE, P_B_HDV, P_B_CAV, P_B_REAR, P_RHO_REAR, P_LC_DONE, P_STOPPING, P_RECT = range(10)
J = dict(cache=True, error_model="numpy", fastmath=True)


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
def _collide(i, j, x, y, ch, sh, length, width, rect=True):
    """Oriented rectangles overlap (separating-axis test on the four edge normals)."""
    dx, dy = x[j] - x[i], y[j] - y[i]
    reach = 0.5 * (np.sqrt(length[i] ** 2 + width[i] ** 2) + np.sqrt(length[j] ** 2 + width[j] ** 2))
    if abs(dx) > reach or abs(dy) > reach:
        return False
    if not rect:
        return _collide_circles(i, j, x, y, ch, sh, length, width)
    for a in range(4):
        if a == 0:
            ux, uy = ch[i], sh[i]
        elif a == 1:
            ux, uy = -sh[i], ch[i]
        elif a == 2:
            ux, uy = ch[j], sh[j]
        else:
            ux, uy = -sh[j], ch[j]
        r = (_half_extent(ux, uy, ch[i], sh[i], length[i], width[i])
             + _half_extent(ux, uy, ch[j], sh[j], length[j], width[j]))
        if abs(dx * ux + dy * uy) >= r:
            return False
    return True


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
    best = 0.0
    for c in range(4):
        if c == 0:
            t = rho
        elif c == 1:
            t = t_f
        elif c == 2:
            t = t_l
        else:
            if b_f <= b_l:
                continue
            t = (v_f - v_l + b_f * rho) / (b_f - b_l)
            if t < rho or t > min(t_f, t_l):
                continue
        s_f = v_f * min(t, rho)
        if t > rho:
            s_f += _braked(v_f, b_f, t - rho)
        best = max(best, s_f - _braked(v_l, b_l, t))
    return best


@njit(inline="always", **J)
def _lead_margin(i, f, x, v, kind, crashed, length, brake_dec, sp):
    """Gap from CAV i to the entity f ahead minus the gap i needs to stop if f brakes its hardest."""
    gap = x[f] - x[i] - (length[f] + length[i]) / 2
    k = kind[f]
    if k == KIND_STATIC or crashed[f]:
        need = _closing(v[i], 0.0, sp[P_RHO_HDV], sp[P_B_CAV], 1.0)
    elif k == KIND_CAV:
        need = _closing(v[i], v[f], sp[P_RHO_MATE], sp[P_B_CAV], sp[P_B_CAV])
    elif k == KIND_BROKEN:  # brakes at its known breakdown deceleration
        b_l = brake_dec[f] if brake_dec[f] > 0 else sp[P_B_CAV]
        need = _closing(v[i], v[f], sp[P_RHO_MATE], sp[P_B_CAV], b_l)
    else:
        need = _closing(v[i], v[f], sp[P_RHO_HDV], sp[P_B_CAV], sp[P_B_HDV])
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
def _cav_margin(i, x, y, v, ch, sh, kind, crashed, length, width, brake_dec, tl, n_lanes, lane_w,
                members, count, sp):
    """The shield's margin of CAV i now: the worst over the lanes its body overlaps and its target lane."""
    ext = _half_extent(0.0, 1.0, ch[i], sh[i], length[i], width[i])
    lo = max(int(np.ceil((y[i] - ext) / lane_w - 0.5)), 0)
    hi = min(int(np.floor((y[i] + ext) / lane_w + 0.5)), n_lanes - 1)
    d = BIG
    for ln in range(min(lo, tl[i]), max(hi, tl[i]) + 1):
        if ln != tl[i] and (ln < lo or ln > hi):
            continue
        f, _r = _neighbours(i, ln, x, members, count)
        if f >= 0:
            d = min(d, _lead_margin(i, f, x, v, kind, crashed, length, brake_dec, sp))
    if abs(y[i] - tl[i] * lane_w) > sp[P_LC_DONE]:
        _f, r = _neighbours(i, tl[i], x, members, count)
        if r >= 0:
            d = min(d, _rear_margin(i, r, x, v, kind, length, sp))
    return d
