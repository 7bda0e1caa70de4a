"""Compiled loops of the numpy MIND cost (:class:`mind.planning.costs.numpy_cost.NumpyMindCost`).

The weighted step cost and its gradient and Gauss-Newton Hessian, each in one pass over the steps:
no ``[N, S]`` temporaries per term and no ``[S, C, A]`` intermediates of the collision term, whose
(ego circle, agent) pairs with a zero hinge are skipped; so are, before any distance is computed, the
route segments and agents that provably cannot matter (:func:`_nearest_segment`, :func:`_near_agents`).
Numba, ``cache=True``, ``error_model="numpy"``: a division by zero gives inf/NaN, caught by the solver's finiteness tests,
instead of raising). Same formulas as the numpy array code, term by term (equal to rounding).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mind.core.state import S


@njit(cache=True, nogil=True, error_model="numpy")
def _segment_residual(px, py, s, k, seg_start, seg_dir, seg_inv_len2):  # pragma: no cover
    """Residual ``(x, y)`` from the nearest point of route segment ``k`` of step ``s`` to ``(px, py)``."""
    rx = px - seg_start[s, k, 0]
    ry = py - seg_start[s, k, 1]
    dx = seg_dir[s, k, 0]
    dy = seg_dir[s, k, 1]
    proj = (rx * dx + ry * dy) * seg_inv_len2[s, k]
    if proj < 0.0:
        proj = 0.0
    elif proj > 1.0:
        proj = 1.0
    return rx - proj * dx, ry - proj * dy


@njit(cache=True, nogil=True, error_model="numpy")
def _nearest_segment(px, py, s, hint, seg_start, seg_dir, seg_inv_len2, seg_mid, seg_half):  # pragma: no cover
    """Nearest route segment of step ``s`` (``seg_* [S, K, ...]``) to ``(px, py)``: squared distance, residual
    ``(x, y)`` and index (the first minimum, as ``argmin``).

    Exact pruning: segment ``hint`` (any index; the previous step's answer) bounds the distance from above,
    and a segment whose midpoint is farther than that bound plus its half length (``seg_mid``, ``seg_half``),
    with a margin far above rounding, cannot be nearest and is skipped. The others are tried in index order
    as without pruning, so the answer is the same to the bit (NaN positions prune nothing)."""
    ex, ey = _segment_residual(px, py, s, hint, seg_start, seg_dir, seg_inv_len2)
    bound = math.sqrt(ex * ex + ey * ey)
    best = 0.0
    bx = 0.0
    by = 0.0
    bi = 0
    first = True
    for k in range(seg_start.shape[1]):
        mx = px - seg_mid[s, k, 0]
        my = py - seg_mid[s, k, 1]
        reach = (bound + seg_half[s, k]) * (1.0 + 1e-9) + 1e-9
        if mx * mx + my * my > reach * reach:
            continue
        ex, ey = _segment_residual(px, py, s, k, seg_start, seg_dir, seg_inv_len2)
        d2 = ex * ex + ey * ey
        if first or d2 < best:
            best = d2
            bx = ex
            by = ey
            bi = k
            first = False
            bound = min(bound, math.sqrt(d2))
    return best, bx, by, bi


@njit(cache=True, nogil=True, error_model="numpy")
def _mahalanobis(cx, cy, s, a, mean, p00, p01, p11, eps):  # pragma: no cover
    """``(P d)_x, (P d)_y`` and ``D = sqrt(d^T P d + eps)`` of ``d = (cx, cy) - mean[s, a]``."""
    dx = cx - mean[s, a, 0]
    dy = cy - mean[s, a, 1]
    pdx = p00[s, a] * dx + p01[s, a] * dy
    pdy = p01[s, a] * dx + p11[s, a] * dy
    return pdx, pdy, math.sqrt(dx * pdx + dy * pdy + eps)


@njit(cache=True, nogil=True, error_model="numpy")
def _near_agents(px, py, yaw, s, mean, active, reach_scale, max_offset, d_bnd, near):  # pragma: no cover
    """Writes into ``near`` the active agents of step ``s`` whose hinge can be non-zero for some ego circle,
    in index order, and returns their count.

    Exact: with ``λ_min`` the smaller eigenvalue of an agent's precision, every circle centre lies within
    ``max_offset`` of ``(px, py)``, so ``D >= sqrt(λ_min) (|p - mean| - max_offset)``; an agent farther than
    ``max_offset + d_bnd / sqrt(λ_min)`` (``reach_scale [S, A] = 1 / sqrt(λ_min)``, slightly enlarged, ``inf``
    where ``λ_min`` is not positive) has ``D >= d_bnd`` at every circle, a zero hinge, and is skipped, as the
    zero hinges are skipped anyway. NaN distances are kept, and with a non-finite ``yaw`` (circle centres
    not finite) every active agent is."""
    count = 0
    keep_all = not math.isfinite(yaw)  # cos / sin of it are not finite either
    for a in range(mean.shape[1]):
        if active[s, a] == 0.0:
            continue
        if keep_all:
            near[count] = a
            count += 1
            continue
        dx = px - mean[s, a, 0]
        dy = py - mean[s, a, 1]
        reach = (max_offset + d_bnd * reach_scale[s, a]) * (1.0 + 1e-9) + 1e-9
        if dx * dx + dy * dy > reach * reach:
            continue
        near[count] = a
        count += 1
    return count


@njit(cache=True, nogil=True, error_model="numpy")
def _collision_sum(px, py, yaw, s, offsets, mean, p00, p01, p11, active, d_bnd, eps, near, n_near):  # pragma: no cover
    """Σ over ego circles and agents of ``hinge^2``, ``hinge = relu(D_bnd - D) * active``, with ``D`` the
    Mahalanobis distance of the circle centre ``(px, py) + offset (cos yaw, sin yaw)`` to the agent
    Gaussian of step ``s`` (``mean [S, A, 2]``, precision entries ``p** [S, A]``); only the agents
    ``near[:n_near]`` (:func:`_near_agents`) can contribute."""
    cos_y = math.cos(yaw)
    sin_y = math.sin(yaw)
    acc = 0.0
    for c in range(offsets.shape[0]):
        cx = px + offsets[c] * cos_y
        cy = py + offsets[c] * sin_y
        for i in range(n_near):
            a = near[i]
            w = active[s, a]
            _, _, dist = _mahalanobis(cx, cy, s, a, mean, p00, p01, p11, eps)
            h = d_bnd - dist
            if not h <= 0.0:  # NaN propagates
                h *= w
                acc += h * h
    return acc


@njit(cache=True, nogil=True, error_model="numpy")
def collision_derivative_kernel(x, offsets, mean, p00, p01, p11, active, reach_scale, d_bnd, eps, wc, lx,
                                lxx):  # pragma: no cover
    """Adds the collision term's gradient and Gauss-Newton Hessian (``wc = 2 w_col``) into ``lx [S, 6]``,
    ``lxx [S, 6, 6]`` for states ``x [S, 6]``: ``-wc h ∇D`` and ``wc ∇D ∇D^T`` over the active hinges, with
    ``∇D`` in ``(x, y, yaw)`` (``dp_c/dyaw = offset (-sin yaw, cos yaw)``); agents that cannot reach the
    bound are skipped (:func:`_near_agents`)."""
    n_steps = x.shape[0]
    g = np.empty(3)
    near = np.empty(mean.shape[1], dtype=np.int64)
    max_offset = np.abs(offsets).max() if offsets.shape[0] else 0.0
    for s in range(n_steps):
        n_near = _near_agents(x[s, S.X], x[s, S.Y], x[s, S.YAW], s, mean, active, reach_scale, max_offset, d_bnd, near)
        if n_near == 0:
            continue
        cos_y = math.cos(x[s, S.YAW])
        sin_y = math.sin(x[s, S.YAW])
        for c in range(offsets.shape[0]):
            d = offsets[c]
            cx = x[s, S.X] + d * cos_y
            cy = x[s, S.Y] + d * sin_y
            for i_near in range(n_near):
                a = near[i_near]
                w = active[s, a]
                pdx, pdy, dist = _mahalanobis(cx, cy, s, a, mean, p00, p01, p11, eps)
                h = d_bnd - dist
                if h <= 0.0:  # NaN goes on, as in the value
                    continue
                h *= w
                g[0] = pdx / dist
                g[1] = pdy / dist
                g[2] = g[0] * (-d * sin_y) + g[1] * (d * cos_y)
                hw = h * wc
                lx[s, S.X] -= hw * g[0]
                lx[s, S.Y] -= hw * g[1]
                lx[s, S.YAW] -= hw * g[2]
                for i in range(3):
                    ri = i if i < 2 else 3
                    for j in range(3):
                        rj = j if j < 2 else 3
                        lxx[s, ri, rj] += wc * g[i] * g[j]


@njit(cache=True, nogil=True, error_model="numpy")
def step_value_kernel(x, u, tan_steer, seg_start, seg_dir, seg_inv_len2, seg_heading, seg_mid, seg_half, target_speed,
                      ego_mean, ego_p00, ego_p01, ego_p11, step_weight, offsets, mean, p00, p01, p11, active,
                      reach_scale, d_bnd, eps, w, lim, wheelbase, out):  # pragma: no cover
    """The whole weighted step cost ``out [N, S]`` of ``x [N, S, 6]``, ``u [N, S, 2]`` in one pass (the
    terms of :meth:`NumpyMindCost.value`, without its ``[N, S]`` temporaries). ``tan_steer [N, S]`` is
    numpy's ``tan`` of the steering angle (``math.tan`` differs from it in the last bit for about 1 in
    150 angles, which would make the solver's iterates differ from the numpy path's).

    ``w``: float64 ``[11]`` weights (route_lateral, route_heading, speed, accel, jerk, steer_rate, steer,
    lateral_accel, limits, decision, collision); ``lim``: float64 ``[5]`` (speed_min, speed_max,
    accel_min, accel_max, steer_max). ``wheelbase`` divides where the numpy value divides (the
    derivatives multiply by its inverse, as the numpy derivatives do): the same rounding."""
    n_rows, n_steps = x.shape[0], x.shape[1]
    v_mid, v_half = 0.5 * (lim[1] + lim[0]), 0.5 * (lim[1] - lim[0])
    a_mid, a_half = 0.5 * (lim[3] + lim[2]), 0.5 * (lim[3] - lim[2])
    two_pi = 2.0 * math.pi
    near = np.empty(mean.shape[1], dtype=np.int64)
    max_offset = np.abs(offsets).max() if offsets.shape[0] else 0.0
    bi = 0
    for n in range(n_rows):
        for s in range(n_steps):
            px = x[n, s, S.X]
            py = x[n, s, S.Y]
            best, _, _, bi = _nearest_segment(px, py, s, bi, seg_start, seg_dir, seg_inv_len2, seg_mid, seg_half)
            v = x[n, s, S.V]
            yaw = x[n, s, S.YAW]
            acc = x[n, s, S.ACC]
            steer = x[n, s, S.STEER]
            head_res = (yaw - seg_heading[s, bi] + math.pi) % two_pi - math.pi
            dv = v - target_speed[s]
            lat = v * v * tan_steer[n, s] / wheelbase
            jerk = u[n, s, 0]
            rate = u[n, s, 1]
            total = (w[0] * best + w[1] * head_res * head_res + w[2] * dv * dv + w[3] * acc * acc
                     + w[4] * jerk * jerk + w[5] * rate * rate + w[6] * steer * steer + w[7] * lat * lat)
            e_v = max(abs(v - v_mid) - v_half, 0.0)
            e_a = max(abs(acc - a_mid) - a_half, 0.0)
            e_s = max(abs(steer) - lim[4], 0.0)
            ex = px - ego_mean[s, 0]
            ey = py - ego_mean[s, 1]
            decision = ego_p00[s] * ex * ex + 2.0 * ego_p01[s] * ex * ey + ego_p11[s] * ey * ey
            n_near = _near_agents(px, py, yaw, s, mean, active, reach_scale, max_offset, d_bnd, near)
            col = _collision_sum(px, py, yaw, s, offsets, mean, p00, p01, p11, active, d_bnd, eps, near, n_near)
            total = total + w[8] * (e_v * e_v + e_a * e_a + e_s * e_s) + w[9] * decision + w[10] * col
            out[n, s] = total * step_weight[s]


@njit(cache=True, nogil=True, error_model="numpy")
def step_derivative_kernel(x, u, tan_steer, seg_normal, seg_start, seg_dir, seg_inv_len2, seg_heading, seg_mid,
                           seg_half, target_speed, ego_mean, ego_p00, ego_p01, ego_p11, step_weight, offsets, mean, p00,
                           p01, p11, active, reach_scale, d_bnd, eps, w, lim, inv_wheelbase, lx, lxx, lu,
                           luu):  # pragma: no cover
    """The weighted gradient and Gauss-Newton Hessian of the step cost at ``x [S, 6]``, ``u [S, 2]`` in one
    pass (the terms of :meth:`NumpyMindCost.derivatives`), written into the zeroed ``lx [S, 6]``,
    ``lxx [S, 6, 6]``, ``lu [S, 2]``, ``luu [S, 2, 2]``; ``tan_steer [S]``, ``w`` and ``lim`` as in
    :func:`step_value_kernel`."""
    n_steps = x.shape[0]
    two_pi = 2.0 * math.pi
    wr, gd, wl, wlim = 2.0 * w[0], 2.0 * w[9], 2.0 * w[7], 2.0 * w[8]
    bi = 0
    for s in range(n_steps):
        px = x[s, S.X]
        py = x[s, S.Y]
        _, bx, by, bi = _nearest_segment(px, py, s, bi, seg_start, seg_dir, seg_inv_len2, seg_mid, seg_half)
        n0 = seg_normal[s, bi, 0]
        n1 = seg_normal[s, bi, 1]
        v = x[s, S.V]
        yaw = x[s, S.YAW]
        acc = x[s, S.ACC]
        steer = x[s, S.STEER]
        head_res = (yaw - seg_heading[s, bi] + math.pi) % two_pi - math.pi
        ex = px - ego_mean[s, 0]
        ey = py - ego_mean[s, 1]
        lx[s, S.X] = wr * bx + gd * (ego_p00[s] * ex + ego_p01[s] * ey)
        lx[s, S.Y] = wr * by + gd * (ego_p01[s] * ex + ego_p11[s] * ey)
        lxx[s, S.X, S.X] = wr * n0 * n0 + gd * ego_p00[s]
        hxy = wr * n0 * n1 + gd * ego_p01[s]
        lxx[s, S.X, S.Y] = hxy
        lxx[s, S.Y, S.X] = hxy
        lxx[s, S.Y, S.Y] = wr * n1 * n1 + gd * ego_p11[s]
        tan_st = tan_steer[s]
        lat = v * v * tan_st * inv_wheelbase
        j_v = 2.0 * v * tan_st * inv_wheelbase
        j_st = v * v * (1.0 + tan_st * tan_st) * inv_wheelbase
        v_hi = max(v - lim[1], 0.0)
        v_lo = max(lim[0] - v, 0.0)
        a_hi = max(acc - lim[3], 0.0)
        a_lo = max(lim[2] - acc, 0.0)
        st_ex = max(abs(steer) - lim[4], 0.0)
        sign = 1.0 if steer > 0.0 else (-1.0 if steer < 0.0 else 0.0)
        lx[s, S.V] = 2.0 * w[2] * (v - target_speed[s]) + wl * lat * j_v + wlim * (v_hi - v_lo)
        lx[s, S.YAW] = 2.0 * w[1] * head_res
        lx[s, S.ACC] = 2.0 * w[3] * acc + wlim * (a_hi - a_lo)
        lx[s, S.STEER] = 2.0 * w[6] * steer + wl * lat * j_st + wlim * st_ex * sign
        lxx[s, S.V, S.V] = 2.0 * w[2] + wl * j_v * j_v + (wlim if (v_hi > 0.0 or v_lo > 0.0) else 0.0)
        cross = wl * j_v * j_st
        lxx[s, S.V, S.STEER] = cross
        lxx[s, S.STEER, S.V] = cross
        lxx[s, S.YAW, S.YAW] = 2.0 * w[1]
        lxx[s, S.ACC, S.ACC] = 2.0 * w[3] + (wlim if (a_hi > 0.0 or a_lo > 0.0) else 0.0)
        lxx[s, S.STEER, S.STEER] = 2.0 * w[6] + wl * j_st * j_st + (wlim if st_ex > 0.0 else 0.0)
        lu[s, 0] = 2.0 * w[4] * u[s, 0]
        lu[s, 1] = 2.0 * w[5] * u[s, 1]
        luu[s, 0, 0] = 2.0 * w[4]
        luu[s, 1, 1] = 2.0 * w[5]
    collision_derivative_kernel(x, offsets, mean, p00, p01, p11, active, reach_scale, d_bnd, eps, 2.0 * w[10], lx, lxx)
    for s in range(n_steps):  # the per-step weight
        ws = step_weight[s]
        for i in range(lx.shape[1]):
            lx[s, i] *= ws
            for j in range(lxx.shape[2]):
                lxx[s, i, j] *= ws
        for i in range(lu.shape[1]):
            lu[s, i] *= ws
            for j in range(luu.shape[2]):
                luu[s, i, j] *= ws
