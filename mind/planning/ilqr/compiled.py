"""Compiled loops of the CPU tree iLQR (:class:`mind.planning.ilqr.numpy_kernel.NumpyTreeKernel`).

The forward rollout and the backward (Riccati) pass are sequential in time: each step needs its
parent's state, each parent its children's value functions. With numpy they are one small array
operation per layer and quantity, so their cost is the ~1 µs overhead of each operation times
the number of layers. These kernels run the same recursions step by step in machine code
(numba, ``cache=True``: compiled once per machine, then loaded from ``__pycache__``; ``error_model="numpy"``:
a division by zero gives inf/NaN, caught by the solver's finiteness tests, instead of raising).

Steps are sorted by time layer, so a step's parent (an index into ``[roots; steps]``) always
comes earlier and its children later: a forward loop over steps is a valid rollout order and a
backward loop a valid Riccati order. Arithmetic is the numpy kernels' (``NumpyTreeKernel.rollout``,
``.riccati``; the bicycle step is :func:`mind.planning.dynamics.bicycle_step_compiled`, the
arithmetic of :func:`~mind.planning.dynamics.bicycle_step_numpy`); only the order of the additions
at branch points can differ (≈1e-16 relative).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mind.core.state import S, U
from mind.planning.dynamics import bicycle_step_compiled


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
            u0 = base[a, s, U.JERK]
            u1 = base[a, s, U.STEER_RATE]
            if closed:
                f0 = 0.0
                f1 = 0.0
                for j in range(6):
                    dx = xs[a, p, j] - x_par_old[s, j]
                    f0 += k_x[s, U.JERK, j] * dx
                    f1 += k_x[s, U.STEER_RATE, j] * dx
                u0 -= f0
                u1 -= f1
            us[a, s, U.JERK] = u0
            us[a, s, U.STEER_RATE] = u1
            r = n_trees + s
            (xs[a, r, S.X], xs[a, r, S.Y], xs[a, r, S.V], xs[a, r, S.YAW], xs[a, r, S.ACC],
             xs[a, r, S.STEER]) = bicycle_step_compiled(
                xs[a, p, S.X], xs[a, p, S.Y], xs[a, p, S.V], xs[a, p, S.YAW], xs[a, p, S.ACC], xs[a, p, S.STEER],
                u0, u1, dt, inv_l, steer_limit, speed_floor)


@njit(cache=True, nogil=True, error_model="numpy")
def riccati_kernel(a_hat, m_state, l_ue, r_uu, b_diag, parent, n_trees, gains, quu_all,
                   det_all):  # pragma: no cover - compiled
    """Backward pass of ``NumpyTreeKernel.riccati``, writing ``gains [S, 2, 7]``, ``quu_all [S, 2, 2]``,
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
            que[0, j] = pa[S.ACC, j] * b0 + l_ue[s, 0, j]
            que[1, j] = pa[S.STEER, j] * b1 + l_ue[s, 1, j]
        q00 = p[S.ACC, S.ACC] * (b0 * b0) + r_uu[s, 0, 0]
        q01 = p[S.ACC, S.STEER] * (b0 * b1) + r_uu[s, 0, 1]
        q10 = p[S.STEER, S.ACC] * (b1 * b0) + r_uu[s, 1, 0]
        q11 = p[S.STEER, S.STEER] * (b1 * b1) + r_uu[s, 1, 1]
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
