"""Compiled loops of the numpy MIND cost (:class:`mind.planning.costs.numpy_cost.NumpyMindCost`).

The nearest route segment and the collision term (value, gradient, Gauss-Newton Hessian) per step
without the ``[S, C, A]`` intermediate arrays, skipping the (ego circle, agent) pairs whose hinge
is zero (numba, ``cache=True``, ``error_model="numpy"``: a division by zero gives inf/NaN, caught
by the solver's finiteness tests, instead of raising). Same arithmetic as the numpy array code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mind.core.state import S


@njit(cache=True, nogil=True, error_model="numpy")
def route_nearest_kernel(pos, seg_start, seg_dir, seg_inv_len2, res_out, d2_out, idx_out):  # pragma: no cover
    """Nearest route segment of ``pos [N, S, 2]`` among ``seg_* [S, K, ...]``: residual ``res_out [N, S, 2]``,
    squared distance ``d2_out [N, S]``, index ``idx_out [N, S]`` (first minimum, as ``argmin``)."""
    n_rows, n_steps, n_seg = pos.shape[0], pos.shape[1], seg_start.shape[1]
    for n in range(n_rows):
        for s in range(n_steps):
            px = pos[n, s, 0]
            py = pos[n, s, 1]
            best = 0.0
            bx = 0.0
            by = 0.0
            bi = 0
            for k in range(n_seg):
                rx = px - seg_start[s, k, 0]
                ry = py - seg_start[s, k, 1]
                dx = seg_dir[s, k, 0]
                dy = seg_dir[s, k, 1]
                proj = (rx * dx + ry * dy) * seg_inv_len2[s, k]
                if proj < 0.0:
                    proj = 0.0
                elif proj > 1.0:
                    proj = 1.0
                ex = rx - proj * dx
                ey = ry - proj * dy
                d2 = ex * ex + ey * ey
                if k == 0 or d2 < best:
                    best = d2
                    bx = ex
                    by = ey
                    bi = k
            res_out[n, s, 0] = bx
            res_out[n, s, 1] = by
            d2_out[n, s] = best
            idx_out[n, s] = bi


@njit(cache=True, nogil=True, error_model="numpy")
def _mahalanobis(cx, cy, s, a, mean, p00, p01, p11, eps):  # pragma: no cover
    """``(P d)_x, (P d)_y`` and ``D = sqrt(d^T P d + eps)`` of ``d = (cx, cy) - mean[s, a]``."""
    dx = cx - mean[s, a, 0]
    dy = cy - mean[s, a, 1]
    pdx = p00[s, a] * dx + p01[s, a] * dy
    pdy = p01[s, a] * dx + p11[s, a] * dy
    return pdx, pdy, math.sqrt(dx * pdx + dy * pdy + eps)


@njit(cache=True, nogil=True, error_model="numpy")
def collision_value_kernel(x, offsets, mean, p00, p01, p11, active, d_bnd, eps, out):  # pragma: no cover
    """``out [N, S]`` = Σ over ego circles and agents of ``hinge^2``, ``hinge = relu(D_bnd - D) * active``,
    with ``D`` the Mahalanobis distance of the circle centre ``p + offset (cos yaw, sin yaw)`` of
    ``x [N, S, 6]`` to the agent Gaussian (``mean [S, A, 2]``, precision entries ``p** [S, A]``)."""
    n_rows, n_steps, n_agents = x.shape[0], x.shape[1], mean.shape[1]
    for n in range(n_rows):
        for s in range(n_steps):
            cos_y = math.cos(x[n, s, S.YAW])
            sin_y = math.sin(x[n, s, S.YAW])
            acc = 0.0
            for c in range(offsets.shape[0]):
                cx = x[n, s, S.X] + offsets[c] * cos_y
                cy = x[n, s, S.Y] + offsets[c] * sin_y
                for a in range(n_agents):
                    w = active[s, a]
                    if w == 0.0:
                        continue
                    _, _, dist = _mahalanobis(cx, cy, s, a, mean, p00, p01, p11, eps)
                    h = d_bnd - dist
                    if not h <= 0.0:  # NaN propagates
                        h *= w
                        acc += h * h
            out[n, s] = acc


@njit(cache=True, nogil=True, error_model="numpy")
def collision_derivative_kernel(x, offsets, mean, p00, p01, p11, active, d_bnd, eps, wc, lx, lxx):  # pragma: no cover
    """Adds the collision term's gradient and Gauss-Newton Hessian (``wc = 2 w_col``) into ``lx [S, 6]``,
    ``lxx [S, 6, 6]`` for states ``x [S, 6]``: ``-wc h ∇D`` and ``wc ∇D ∇D^T`` over the active hinges, with
    ``∇D`` in ``(x, y, yaw)`` (``dp_c/dyaw = offset (-sin yaw, cos yaw)``)."""
    n_steps, n_agents = x.shape[0], mean.shape[1]
    g = np.empty(3)
    for s in range(n_steps):
        cos_y = math.cos(x[s, S.YAW])
        sin_y = math.sin(x[s, S.YAW])
        for c in range(offsets.shape[0]):
            d = offsets[c]
            cx = x[s, S.X] + d * cos_y
            cy = x[s, S.Y] + d * sin_y
            for a in range(n_agents):
                w = active[s, a]
                if w == 0.0:
                    continue
                pdx, pdy, dist = _mahalanobis(cx, cy, s, a, mean, p00, p01, p11, eps)
                h = (d_bnd - dist) * w
                if h <= 0.0:
                    continue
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
