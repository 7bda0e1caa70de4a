"""The tree-iLQR loop on the CPU in numpy float64 (``SolverConfig.backend = auto``).

Same algorithm and iterates as the torch path (:mod:`mind.planning.ilqr.solver`), about 1 µs per
array operation instead of 5–10 µs. The backward pass folds the bicycle's constant ``B`` into the
Q-function (``Q_ue``, ``Q_uu`` are slices of ``P Â``), and layers without a branch point use views
instead of gathers. With ``SolverConfig.compiled`` (default) the two time recursions (rollout,
backward pass) run as compiled loops (:mod:`mind.planning.ilqr.compiled`): same arithmetic,
without one array operation per layer.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from mind.core.state import CONTROL_DIM, STATE_DIM, S, U
from mind.planning.costs.numpy_cost import NumpyCostTargets, NumpyMindCost
from mind.planning.dynamics import bicycle_jacobians_numpy, bicycle_step_numpy
from mind.planning.ilqr.compiled import riccati_kernel, rollout_kernel
from mind.planning.ilqr.config import SolverConfig
from mind.planning.trajectory_tree import TrajectoryTreeProblem

_ADJ_SIGN = np.array([[1.0, -1.0], [-1.0, 1.0]])
_EMPTY2, _EMPTY3 = np.zeros((0, 6)), np.zeros((0, 2, 6))  # typed placeholders of an open-loop compiled rollout


@dataclass(frozen=True)
class NumpyLoopResult:
    """What :meth:`NumpyTreeKernel.solve` returns (numpy arrays; ``B`` trees, ``S`` steps)."""

    states: np.ndarray  # [S, 6]
    controls: np.ndarray  # [S, 2]
    cost: np.ndarray  # [B]
    initial_cost: np.ndarray  # [B]
    bad: np.ndarray  # [B] bool (input flags or non-finite initial cost)
    iterations: np.ndarray  # [B] int64
    converged: np.ndarray  # [B] bool
    n_iter: int
    times: tuple[float, float, float, float, float]  # setup, derivatives, backward, forward, line-search (s)


@dataclass
class _Iterate:
    """The loop's current iterate and per-tree bookkeeping (``B`` trees, ``S`` steps), updated in place."""

    x: np.ndarray  # [B+S, 6] roots, then the states of the steps
    u: np.ndarray  # [S, 2]
    cost: np.ndarray  # [B]
    mu: np.ndarray  # [B] Levenberg-Marquardt regularisation
    active: np.ndarray  # [B] bool
    converged: np.ndarray  # [B] bool
    iterations: np.ndarray  # [B] int64


@dataclass(frozen=True)
class _Model:
    """Buffers of the local model, allocated once per solve and refilled every iteration.

    ``f_aug [S, 7, 7]`` is ``Â = [[A, 0], [0, 1]]``; ``m_state [S, 7, 7]`` the state cost model;
    ``l_ue [S, 2, 7]`` (``l_u`` in column 6); ``r_uu [S, 2, 2]`` (``l_uu + mu I``); ``b_diag [S, 2]``
    the bicycle's diagonal ``B``.
    """

    f_aug: np.ndarray
    m_state: np.ndarray
    l_ue: np.ndarray
    r_uu: np.ndarray
    b_diag: np.ndarray


class NumpyTreeKernel:
    """The solver loop of :class:`~mind.planning.ilqr.solver.TreeILQR` for the kinematic bicycle and
    :class:`~mind.planning.costs.MindCost` on the CPU.

    Same algorithm and arithmetic as the torch path (:mod:`~mind.planning.ilqr.riccati`,
    :mod:`~mind.planning.ilqr.rollout` and the loop in :meth:`TreeILQR.solve`), written with numpy
    float64 arrays: on these small problems the cost of one array operation (about 1 µs in numpy,
    5–10 µs in torch) dominates, and a solve is a few thousand of them. Loops run over time layers
    and iterations only.
    """

    def __init__(self, problem: TrajectoryTreeProblem, dt: float, wheelbase_m: float,
                 steer_limit_rad: float = math.inf, speed_floor_mps: float = -math.inf,
                 compiled: bool = False) -> None:
        self.compiled = compiled
        self.n_trees = problem.num_trees
        self.n_steps = problem.num_steps
        self.offsets = list(problem.layer_offsets)
        self.parent_aug = problem.parent_aug.cpu().numpy()
        self.tree = problem.step_tree.cpu().numpy()
        self.onehot = np.zeros((self.n_steps, self.n_trees))
        self.onehot[np.arange(self.n_steps), self.tree] = 1.0
        self.dt = dt
        self.inv_l = 1.0 / wheelbase_m
        self.steer_limit = steer_limit_rad
        self.speed_floor = speed_floor_mps
        # per layer: parents (into [roots; steps]) as a slice when they are one increasing run (no branch
        # point: plain views instead of gathers), and whether they are distinct (no summation needed)
        self.layers: list[tuple[int, int, np.ndarray | slice, bool]] = []
        for i in range(len(self.offsets) - 1):
            lo, hi = self.offsets[i], self.offsets[i + 1]
            par = self.parent_aug[lo:hi]
            run = bool(np.all(par == par[0] + np.arange(hi - lo)))
            self.layers.append((lo, hi, slice(int(par[0]), int(par[0]) + hi - lo) if run else par,
                                run or np.unique(par).shape[0] == par.shape[0]))

    def tree_sum(self, values: np.ndarray) -> np.ndarray:
        """``[..., S]`` -> ``[..., B]``."""
        return values @ self.onehot

    def rollout(self, x0: np.ndarray, base: np.ndarray, k_x: np.ndarray | None, x_par_old: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray]:
        """``base [nA, S, 2]``; with ``k_x [S, 2, 6]``: ``u = base - K (x_parent - x_par_old)``.

        Returns states ``[nA, B+S, 6]`` (rows ``:B`` are the roots) and controls ``[nA, S, 2]``.
        """
        n_a, nb = base.shape[0], self.n_trees
        xs = np.empty((n_a, nb + self.n_steps, STATE_DIM))
        xs[:, :nb] = x0
        if self.compiled:
            us = np.empty_like(base)
            closed = k_x is not None
            rollout_kernel(xs, us, np.ascontiguousarray(base), np.ascontiguousarray(k_x) if closed else _EMPTY3,
                           np.ascontiguousarray(x_par_old) if closed else _EMPTY2,
                           self.parent_aug, nb, closed, self.dt, self.inv_l, float(self.steer_limit), float(self.speed_floor))
            return xs, us
        us = base if k_x is None else np.empty_like(base)
        for lo, hi, par, _ in self.layers:
            xp = xs[:, par]
            if k_x is None:
                u = base[:, lo:hi]
            else:
                u = us[:, lo:hi]
                np.subtract(base[:, lo:hi], (k_x[lo:hi] @ (xp - x_par_old[lo:hi])[..., None])[..., 0], out=u)
            bicycle_step_numpy(xp, u, self.dt, self.inv_l, self.steer_limit, self.speed_floor, xs[:, nb + lo : nb + hi])
        return xs, us

    def riccati(self, a_hat: np.ndarray, m_state: np.ndarray, l_ue: np.ndarray, r_uu: np.ndarray,
                b_diag: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Backward pass (see :mod:`~mind.planning.ilqr.riccati`) with the bicycle's diagonal ``B`` (``b_diag [S, 2]``: ``dt`` on
        jerk -> a and steer rate -> steer, 0 where a hard limit is active) folded in: ``Q_ee = Â^T P Â``,
        ``Q_ue = diag(b) (P Â)[a, steer] + l_ue``, ``Q_uu = diag(b) P[a, steer][:, a, steer] diag(b) + r_uu``
        with ``Â = [[A, 0], [0, 1]]``.

        ``a_hat [S, 7, 7]``, ``m_state [S, 7, 7]``, ``l_ue [S, 2, 7]`` (``l_u`` in column 6),
        ``r_uu [S, 2, 2]`` (``l_uu + mu I``). Returns gains ``[S, 2, 7]``, ``Q_uu [S, 2, 2]``, ``det(Q_uu) [S]``.
        """
        nb, ne = self.n_trees, 7
        if self.compiled:
            gains = np.empty((self.n_steps, 2, ne))
            quu_all = np.empty((self.n_steps, 2, 2))
            det_all = np.empty(self.n_steps)
            riccati_kernel(a_hat, m_state, l_ue, r_uu, np.ascontiguousarray(b_diag), self.parent_aug, nb, gains, quu_all, det_all)
            return gains, quu_all, det_all
        b_outer = b_diag[:, :, None] * b_diag[:, None, :]
        a_hat_t = np.ascontiguousarray(a_hat.transpose(0, 2, 1))
        value = np.zeros((nb + self.n_steps, ne, ne))
        gains = np.empty((self.n_steps, 2, ne))
        quu_all = np.empty((self.n_steps, 2, 2))
        det_all = np.empty(self.n_steps)
        ctrl = slice(S.ACC, S.STEER + 1)
        for lo, hi, par, distinct in reversed(self.layers):
            p = m_state[lo:hi] + value[nb + lo : nb + hi]
            pa = p @ a_hat[lo:hi]
            que = pa[:, ctrl] * b_diag[lo:hi, :, None] + l_ue[lo:hi]
            quu = quu_all[lo:hi]
            np.add(p[:, ctrl, ctrl] * b_outer[lo:hi], r_uu[lo:hi], out=quu)
            det = quu[:, 0, 0] * quu[:, 1, 1] - quu[:, 0, 1] * quu[:, 1, 0]
            g = gains[lo:hi]
            np.divide(quu[:, ::-1, ::-1].transpose(0, 2, 1) * _ADJ_SIGN @ que, det[:, None, None], out=g)
            v_new = a_hat_t[lo:hi] @ pa - que.transpose(0, 2, 1) @ g
            if distinct:
                value[par] += v_new
            else:
                np.add.at(value, par, v_new)
            det_all[lo:hi] = det
        return gains, quu_all, det_all

    # ------------------------------------------------------------------ the loop
    def solve(self, cost: NumpyMindCost, targets: NumpyCostTargets, x0: np.ndarray, cands: np.ndarray,
              bad: np.ndarray, cfg: SolverConfig) -> NumpyLoopResult:
        """The iteration loop of :meth:`TreeILQR.solve` (same acceptance, regularisation and stopping).

        Args:
            cost, targets: the numpy cost and its per-step data.
            x0: ``[B, 6]`` root states; cands: ``[nC, S, 2]`` candidate initial controls (each tree
                starts from its cheapest rollout); bad: ``[B]`` trees already rejected.
            cfg: iterations, line search, regularisation and tolerances.
        """
        t_start = time.perf_counter()
        it, initial_cost, bad = self._start(cost, targets, x0, cands, bad, cfg)
        alphas = np.asarray(cfg.line_search_steps, dtype=np.float64)
        model = self._model_buffers()
        times = np.zeros(4)  # derivatives, backward, forward, line-search (s)
        n_iter = 0
        t_setup = time.perf_counter() - t_start
        for _ in range(cfg.max_iterations):
            if not it.active.any():
                break
            n_iter += 1
            if not self._iterate(cost, targets, x0, it, model, alphas, cfg, times):
                break
        return NumpyLoopResult(
            states=it.x[self.n_trees :], controls=it.u, cost=it.cost, initial_cost=initial_cost, bad=bad,
            iterations=it.iterations, converged=it.converged, n_iter=n_iter, times=(t_setup, *map(float, times)),
        )

    def _start(self, cost: NumpyMindCost, targets: NumpyCostTargets, x0: np.ndarray, cands: np.ndarray,
               bad: np.ndarray, cfg: SolverConfig) -> tuple[_Iterate, np.ndarray, np.ndarray]:
        """Each tree's cheapest candidate rollout: the first iterate, the initial cost ``[B]`` and the
        rejected trees ``[B]`` (``bad`` or a non-finite initial cost)."""
        nb = self.n_trees
        xs, _ = self.rollout(x0, cands, None, None)
        cand_cost = self.tree_sum(cost.value(targets, xs[:, nb:], cands))
        cand_cost = np.where(np.isfinite(cand_cost), cand_cost, math.inf)
        pick = cand_cost.argmin(0)
        cost_now = cand_cost[pick, np.arange(nb)]
        step_idx = np.arange(self.n_steps)
        step_pick = pick[self.tree]
        u = cands[step_pick, step_idx]
        x = np.concatenate((xs[0, :nb], xs[step_pick, nb + step_idx]), axis=0)
        initial_cost = cost_now.copy()
        bad = bad | ~np.isfinite(cost_now)
        cost_now = np.where(bad, 0.0, cost_now)
        it = _Iterate(x=x, u=u, cost=cost_now, mu=np.full(nb, cfg.reg_init), active=~bad,
                      converged=np.zeros(nb, dtype=bool), iterations=np.zeros(nb, dtype=np.int64))
        return it, initial_cost, bad

    def _model_buffers(self) -> _Model:
        """Buffers of :class:`_Model` with the constant entries of ``Â`` and ``B`` set."""
        n_steps, nx, nu = self.n_steps, STATE_DIM, CONTROL_DIM
        f_aug = np.zeros((n_steps, nx + 1, nx + 1))  # Â = [[A, 0], [0, 1]]
        f_aug[:, np.arange(nx + 1), np.arange(nx + 1)] = 1.0
        f_aug[:, S.V, S.ACC] = self.dt
        return _Model(f_aug=f_aug, m_state=np.zeros((n_steps, nx + 1, nx + 1)), l_ue=np.zeros((n_steps, nu, nx + 1)),
                      r_uu=np.zeros((n_steps, nu, nu)), b_diag=np.full((n_steps, nu), self.dt))

    def _linearise(self, cost: NumpyMindCost, targets: NumpyCostTargets, it: _Iterate, model: _Model) -> np.ndarray:
        """Fill ``model`` at the iterate (dynamics Jacobians, cost gradient and Gauss-Newton Hessian,
        ``mu`` on ``Q_uu``); returns the parents' states ``[S, 6]``."""
        nx = STATE_DIM
        d = cost.derivatives(targets, it.x[self.n_trees :], it.u)
        x_par = it.x[self.parent_aug]
        bicycle_jacobians_numpy(x_par, it.u, self.dt, self.inv_l, self.steer_limit, self.speed_floor, model.f_aug,
                                model.b_diag)
        model.m_state[:, :nx, :nx] = d.lxx
        model.m_state[:, :nx, nx] = d.lx
        model.m_state[:, nx, :nx] = d.lx
        mu_s = it.mu[self.tree]
        model.r_uu[:] = d.luu
        model.r_uu[:, U.JERK, U.JERK] += mu_s
        model.r_uu[:, U.STEER_RATE, U.STEER_RATE] += mu_s
        model.l_ue[:, :, nx] = d.lu
        return x_par

    def _iterate(self, cost: NumpyMindCost, targets: NumpyCostTargets, x0: np.ndarray, it: _Iterate, model: _Model,
                 alphas: np.ndarray, cfg: SolverConfig, times: np.ndarray) -> bool:
        """One iteration in place on ``it`` (``times`` accumulates the stage times); ``False`` when every
        active tree sits at a stationary point (they converge and the loop ends)."""
        nx, tree = STATE_DIM, self.tree
        t0 = time.perf_counter()
        x_par = self._linearise(cost, targets, it, model)
        t1 = time.perf_counter()
        gains, quu, det = self.riccati(model.f_aug, model.m_state, model.l_ue, model.r_uu, model.b_diag)
        t2 = time.perf_counter()
        step_bad = ~((quu[:, 0, 0] > 0) & (det > 0)) | ~np.isfinite(gains).all((1, 2))
        tree_pd = self.tree_sum(step_bad.astype(np.float64)) == 0
        if not tree_pd.all():
            gains = np.where(tree_pd[tree][:, None, None], gains, 0.0)
        k_vec = gains[:, :, nx]
        kqk = self.tree_sum((k_vec * (quu @ k_vec[..., None])[..., 0]).sum(-1))
        predicted = (alphas - 0.5 * alphas * alphas)[:, None] * kqk
        small_pred = tree_pd & (predicted[0] <= cfg.rel_tolerance * np.maximum(np.abs(it.cost), 1e-12))
        times[0] += t1 - t0
        times[1] += t2 - t1
        if not (it.active & ~small_pred).any():
            it.converged |= it.active
            it.iterations += it.active
            return False
        searching = it.active & tree_pd & ~small_pred
        best_cost, u_new, x_new, t_f = self._line_search(cost, targets, x0, it, gains, x_par, alphas, predicted,
                                                         searching, cfg)
        t3 = t2 + t_f
        self._accept(it, best_cost, u_new, x_new, tree_pd & ~small_pred, small_pred, cfg)
        times[2] += t_f
        times[3] += time.perf_counter() - t3
        return True

    def _line_search(self, cost: NumpyMindCost, targets: NumpyCostTargets, x0: np.ndarray, it: _Iterate,
                     gains: np.ndarray, x_par: np.ndarray, alphas: np.ndarray, predicted: np.ndarray,
                     searching: np.ndarray, cfg: SolverConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Armijo line search of the searching trees: best passing cost ``[B]`` (``inf``: none), the
        controls ``[S, 2]`` and states ``[S, 6]`` of the passing steps and the rollout time (s)."""
        nb, nx, tree = self.n_trees, STATE_DIM, self.tree
        step_idx = np.arange(self.n_steps)
        parallel = cfg.line_search == "parallel"
        n_alpha = len(alphas)
        # backtracking: the full step first, then every shorter one in one batched rollout, where each tree
        # takes its first passing step: the step that trying them one by one would take (trees are
        # independent), for at most two rollouts per iteration
        groups = [np.arange(n_alpha)] if parallel else [np.arange(1), np.arange(1, n_alpha)][: min(n_alpha, 2)]
        best_cost = np.full(nb, math.inf)
        u_new, x_new = it.u.copy(), it.x[nb:].copy()
        t_f = 0.0
        trees = np.arange(nb)
        for group in groups:  # until every searching tree passed
            ta = time.perf_counter()
            base = it.u[None] - alphas[group, None, None] * gains[None, :, :, nx]
            xs_new, us_new = self.rollout(x0, base, gains[:, :, :nx], x_par)
            tb = time.perf_counter()
            cost_new = self.tree_sum(cost.value(targets, xs_new[:, nb:], us_new))
            cost_new = np.where(np.isfinite(cost_new), cost_new, math.inf)
            decrease = it.cost[None] - cost_new
            ok = (decrease > cfg.armijo * np.maximum(predicted[group], 0.0)) & (decrease > 0)
            pick = np.where(ok, cost_new, math.inf).argmin(0) if parallel else ok.argmax(0)  # lowest / first passing
            found = searching & ok[pick, trees]
            best_cost = np.where(found, cost_new[pick, trees], best_cost)
            step_found = found[tree]
            sel = pick[tree]
            u_new = np.where(step_found[:, None], us_new[sel, step_idx], u_new)
            x_new = np.where(step_found[:, None], xs_new[sel, nb + step_idx], x_new)
            searching = searching & ~found
            t_f += tb - ta
            if not searching.any():
                break
        return best_cost, u_new, x_new, t_f

    def _accept(self, it: _Iterate, best_cost: np.ndarray, u_new: np.ndarray, x_new: np.ndarray,
                descending: np.ndarray, small_pred: np.ndarray, cfg: SolverConfig) -> None:
        """Take the passing steps, update ``mu`` and the convergence flags (as in :meth:`TreeILQR.solve`).

        ``descending [B]``: trees with a positive-definite model that are not at a stationary point.
        """
        nb = self.n_trees
        mu_bump = cfg.reg_init if cfg.reg_init > 0 else 1e-6
        accept = it.active & descending & np.isfinite(best_cost)
        step_accept = accept[self.tree]
        it.u = np.where(step_accept[:, None], u_new, it.u)
        it.x[nb:] = np.where(step_accept[:, None], x_new, it.x[nb:])
        rel = (it.cost - best_cost) / np.maximum(np.abs(it.cost), 1e-12)
        it.cost = np.where(accept, best_cost, it.cost)
        mu = np.where(accept, it.mu / cfg.reg_factor, np.maximum(it.mu * cfg.reg_factor, mu_bump))
        it.mu = np.where(mu < cfg.reg_min, 0.0, mu)
        it.iterations += it.active
        done = it.active & ((accept & (rel < cfg.rel_tolerance)) | small_pred)
        stalled = it.active & ~accept & (it.mu > cfg.reg_max)
        it.converged |= done
        it.active = it.active & ~done & ~stalled
