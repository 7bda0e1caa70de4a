"""Compiled loops of the CPU tree iLQR (:class:`mind.planning.ilqr._NumpyTreeKernel`) and its cost.

The forward rollout and the backward (Riccati) pass are sequential in time: each step needs its
parent's state, each parent its children's value functions. With numpy they are one small array
operation per layer and quantity, so their cost is the ~1 µs overhead of each operation times
the number of layers. These kernels run the same recursions step by step in machine code
(numba, ``cache=True``: compiled once per machine, then loaded from ``__pycache__``; ``error_model="numpy"``:
a division by zero gives inf/NaN, caught by the solver's finiteness tests, instead of raising).

Steps are sorted by time layer, so a step's parent (an index into ``[roots; steps]``) always
comes earlier and its children later: a forward loop over steps is a valid rollout order and a
backward loop a valid Riccati order. Arithmetic is the numpy kernels' (``_NumpyTreeKernel.rollout``,
``.riccati``); only the order of the additions at branch points can differ (≈1e-16 relative).

The cost kernels compute :class:`mind.planning.costs.NumpyMindCost`'s nearest route segment and its
collision term (value, gradient, Gauss-Newton Hessian) per step without the ``[S, C, A]``
intermediate arrays, skipping the (ego circle, agent) pairs whose hinge is zero.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_ACC, _STEER = 4, 5  # state indices of the bicycle's acceleration and steering angle


@njit(cache=True, nogil=True, error_model="numpy")
def rollout_kernel(xs, us, base, k_x, x_par_old, parent, n_trees, closed, dt, inv_l, steer_limit,
                   speed_floor):  # pragma: no cover - compiled
    """In place: ``xs [nA, B+S, 6]`` (roots already set), ``us [nA, S, 2]``.

    ``base [nA, S, 2]``; ``closed``: ``u = base - K (x_parent - x_par_old)`` with ``k_x [S, 2, 6]``,
    ``x_par_old [S, 6]``; else ``u = base``. ``parent [S]`` indexes ``[roots; steps]``.
    """
    n_a, n_steps = base.shape[0], base.shape[1]
    for a in range(n_a):
        for s in range(n_steps):
            p = parent[s]
            u0 = base[a, s, 0]
            u1 = base[a, s, 1]
            if closed:
                f0 = 0.0
                f1 = 0.0
                for j in range(6):
                    dx = xs[a, p, j] - x_par_old[s, j]
                    f0 += k_x[s, 0, j] * dx
                    f1 += k_x[s, 1, j] * dx
                u0 -= f0
                u1 -= f1
            us[a, s, 0] = u0
            us[a, s, 1] = u1
            v = xs[a, p, 2]
            yaw = xs[a, p, 3]
            vdt = v * dt
            r = n_trees + s
            xs[a, r, 0] = xs[a, p, 0] + math.cos(yaw) * vdt
            xs[a, r, 1] = xs[a, p, 1] + math.sin(yaw) * vdt
            v_new = v + dt * xs[a, p, 4]
            if v_new < speed_floor:  # comparisons, not min/max: a NaN stays NaN (divergence test)
                v_new = speed_floor
            xs[a, r, 2] = v_new
            xs[a, r, 3] = yaw + math.tan(xs[a, p, 5]) * vdt * inv_l
            xs[a, r, 4] = xs[a, p, 4] + dt * u0
            steer = xs[a, p, 5] + dt * u1
            if steer > steer_limit:
                steer = steer_limit
            elif steer < -steer_limit:
                steer = -steer_limit
            xs[a, r, 5] = steer


@njit(cache=True, nogil=True, error_model="numpy")
def riccati_kernel(a_hat, m_state, l_ue, r_uu, b_diag, parent, n_trees, gains, quu_all,
                   det_all):  # pragma: no cover - compiled
    """Backward pass of ``_NumpyTreeKernel.riccati``, writing ``gains [S, 2, 7]``, ``quu_all [S, 2, 2]``,
    ``det_all [S]``.

    Per step (last to first): ``P = M + V``, ``PÂ``, ``Q_ue = diag(b) (PÂ)[a, steer] + l_ue``,
    ``Q_uu = diag(b) P[a, steer][:, a, steer] diag(b) + r_uu``, ``K = Q_uu^-1 Q_ue`` (closed form) and
    ``V_parent += Â^T P Â - Q_ue^T K``.
    """
    n_steps = a_hat.shape[0]
    value = np.zeros((n_trees + n_steps, 7, 7))
    p = np.empty((7, 7))
    pa = np.empty((7, 7))
    que = np.empty((2, 7))
    for s in range(n_steps - 1, -1, -1):
        r = n_trees + s
        for i in range(7):
            for j in range(7):
                p[i, j] = m_state[s, i, j] + value[r, i, j]
        for i in range(7):
            for j in range(7):
                acc = 0.0
                for k in range(7):
                    acc += p[i, k] * a_hat[s, k, j]
                pa[i, j] = acc
        b0 = b_diag[s, 0]
        b1 = b_diag[s, 1]
        for j in range(7):
            que[0, j] = pa[_ACC, j] * b0 + l_ue[s, 0, j]
            que[1, j] = pa[_STEER, j] * b1 + l_ue[s, 1, j]
        q00 = p[_ACC, _ACC] * (b0 * b0) + r_uu[s, 0, 0]
        q01 = p[_ACC, _STEER] * (b0 * b1) + r_uu[s, 0, 1]
        q10 = p[_STEER, _ACC] * (b1 * b0) + r_uu[s, 1, 0]
        q11 = p[_STEER, _STEER] * (b1 * b1) + r_uu[s, 1, 1]
        quu_all[s, 0, 0] = q00
        quu_all[s, 0, 1] = q01
        quu_all[s, 1, 0] = q10
        quu_all[s, 1, 1] = q11
        det = q00 * q11 - q01 * q10
        det_all[s] = det
        for j in range(7):
            gains[s, 0, j] = (q11 * que[0, j] - q01 * que[1, j]) / det
            gains[s, 1, j] = (-q10 * que[0, j] + q00 * que[1, j]) / det
        par = parent[s]
        for i in range(7):
            for j in range(7):
                acc = 0.0
                for k in range(7):
                    acc += a_hat[s, k, i] * pa[k, j]
                value[par, i, j] += acc - (que[0, i] * gains[s, 0, j] + que[1, i] * gains[s, 1, j])


# ---------------------------------------------------------------------- MIND cost terms (NumpyMindCost)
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
            cos_y = math.cos(x[n, s, 3])
            sin_y = math.sin(x[n, s, 3])
            acc = 0.0
            for c in range(offsets.shape[0]):
                cx = x[n, s, 0] + offsets[c] * cos_y
                cy = x[n, s, 1] + offsets[c] * sin_y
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
        cos_y = math.cos(x[s, 3])
        sin_y = math.sin(x[s, 3])
        for c in range(offsets.shape[0]):
            d = offsets[c]
            cx = x[s, 0] + d * cos_y
            cy = x[s, 1] + d * sin_y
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
                lx[s, 0] -= hw * g[0]
                lx[s, 1] -= hw * g[1]
                lx[s, 3] -= hw * g[2]
                for i in range(3):
                    ri = i if i < 2 else 3
                    for j in range(3):
                        rj = j if j < 2 else 3
                        lxx[s, ri, rj] += wc * g[i] * g[j]
