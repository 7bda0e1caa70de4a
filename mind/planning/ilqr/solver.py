"""The tree-iLQR solver (:class:`TreeILQR`; algorithm: :mod:`mind.planning.ilqr`).

:meth:`TreeILQR.solve` prepares the costs, flags trees with bad inputs, picks each tree's cheaper
start (the given guess or zero controls) and runs the iteration loop either in torch (here, with
:mod:`~mind.planning.ilqr.riccati` and :mod:`~mind.planning.ilqr.rollout`) or in numpy float64
(:mod:`~mind.planning.ilqr.numpy_kernel`, the default on the CPU); :meth:`TreeILQR._finalize`
then reports the applied steer rates, replaces rejected trees by the braking plan
(:mod:`~mind.planning.ilqr.fallback`) and times the stages.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from mind.core.state import S, U
from mind.planning.costs.numpy_cost import NumpyCostTargets, NumpyMindCost
from mind.planning.costs.torch_cost import CostTargets, MindCost
from mind.planning.dynamics import Dynamics, KinematicBicycle
from mind.planning.ilqr.config import ILQRConfig
from mind.planning.ilqr.fallback import braking_plan, invalid_inputs, unsane_trees
from mind.planning.ilqr.numpy_kernel import NumpyTreeKernel
from mind.planning.ilqr.reduce import tree_any, tree_sum
from mind.planning.ilqr.result import ILQRResult, SolveTimings
from mind.planning.ilqr.riccati import backward_pass
from mind.planning.ilqr.rollout import forward_rollout
from mind.planning.ilqr.warm_start import WarmStart
from mind.planning.trajectory_tree import TrajectoryTreeProblem

log = logging.getLogger(__name__)


@dataclass
class _Iterate:
    """The torch loop's current iterate and per-tree bookkeeping (``B`` trees, ``S`` steps)."""

    x: torch.Tensor  # [B+S, n] roots, then the states of the steps
    u: torch.Tensor  # [S, m]
    cost: torch.Tensor  # [B]
    mu: torch.Tensor  # [B] Levenberg-Marquardt regularisation
    active: torch.Tensor  # [B] bool
    converged: torch.Tensor  # [B] bool
    iterations: torch.Tensor  # [B] int64


@dataclass(frozen=True)
class _Model:
    """Buffers of the augmented local model, refilled every iteration: ``f_aug [S, n+1, n+1+m]``,
    ``m_state [S, n+1, n+1]``, ``m_control [S, n+1+m, n+1+m]`` and ``eye_u [m, m]``."""

    f_aug: torch.Tensor
    m_state: torch.Tensor
    m_control: torch.Tensor
    eye_u: torch.Tensor


class TreeILQR:
    """Batched tree iLQR (:mod:`mind.planning.ilqr`).

    Args:
        config: :class:`ILQRConfig`.
        dynamics: optional custom dynamics (default: the kinematic bicycle of ``config.dynamics``).
        cost: optional custom cost (default: :class:`MindCost` from ``config``).
    """

    def __init__(self, config: ILQRConfig, dynamics: Dynamics | None = None, cost: MindCost | None = None) -> None:
        self.config = config
        if dynamics is None:
            hard = config.solver.hard_limits
            dynamics = KinematicBicycle(config.dynamics,
                                        steer_limit_rad=config.limits.steer_max_rad if hard else math.inf,
                                        speed_floor_mps=config.limits.speed_min_mps if hard else -math.inf)
        self.dynamics: Dynamics = dynamics
        self.cost = cost if cost is not None else MindCost(config.costs, config.limits, config.dynamics.wheelbase_m)

    def braking_plan(self, problem: TrajectoryTreeProblem) -> tuple[torch.Tensor, torch.Tensor]:
        """Braking fallback for every tree (:func:`~mind.planning.ilqr.fallback.braking_plan`):
        ``(states [S, 6], controls [S, 2])``, always finite."""
        return braking_plan(problem, self.config.fallback)

    def rollout(self, problem: TrajectoryTreeProblem, controls: torch.Tensor) -> torch.Tensor:
        """Open-loop states ``[S, n]`` of ``controls [S, m]`` from the roots of ``problem``."""
        controls = torch.as_tensor(controls, dtype=problem.dtype, device=problem.device)
        xs, _ = forward_rollout(self.dynamics, problem.x0, controls, None, None,
                                torch.zeros(1, dtype=problem.dtype, device=problem.device),
                                list(problem.layer_offsets), problem.parent_aug)
        return xs[0, problem.num_trees :]

    # ------------------------------------------------------------------ solve
    def _numpy_backend(self, problem: TrajectoryTreeProblem) -> bool:
        """Whether :meth:`solve` runs the numpy float64 kernel (``SolverConfig.backend``)."""
        return (
            self.config.solver.backend == "auto"
            and problem.device.type == "cpu"
            and problem.dtype == torch.float64
            and type(self.dynamics) is KinematicBicycle
            and type(self.cost) is MindCost
        )

    def solve(
        self,
        problem: TrajectoryTreeProblem,
        initial_controls: torch.Tensor | None = None,
        warm_start: WarmStart | None = None,
    ) -> ILQRResult:
        """Optimise every tree of ``problem``.

        Args:
            problem: the batch of trajectory trees.
            initial_controls: optional ``[S, 2]`` initial guess (default: zeros, or the warm start).
            warm_start: optional shifted previous plan (ignored when ``initial_controls`` is given).
        Returns:
            :class:`ILQRResult`; never contains non-finite values for the default dynamics.
        """
        if problem.device.type == "cuda":
            torch.cuda.synchronize(problem.device)
        t_start = time.perf_counter()
        if abs(problem.dt_s - self.dynamics.dt_s) > 1e-9:
            raise ValueError(f"problem dt_s={problem.dt_s} differs from planner dynamics.dt_s={self.dynamics.dt_s}")
        nx = self.dynamics.state_dim
        if problem.x0.shape[-1] != nx:
            raise ValueError(f"problem x0 has state dim {problem.x0.shape[-1]}, dynamics expects {nx}")
        targets: CostTargets = self.cost.prepare(problem)
        bad = invalid_inputs(problem, self.config.fallback, nx)
        x0 = torch.where(bad[:, None], torch.zeros_like(problem.x0), problem.x0)
        cands = self._candidates(problem, initial_controls, warm_start)
        if self._numpy_backend(problem):
            return self._solve_numpy(problem, targets, x0, cands, bad, t_start)
        return self._solve_torch(problem, targets, x0, cands, bad, t_start)

    def _candidates(self, problem: TrajectoryTreeProblem, initial_controls: torch.Tensor | None,
                    warm_start: WarmStart | None) -> torch.Tensor:
        """Initial guesses ``[nC, S, m]``: the given guess (non-finite entries zeroed) and zero controls
        (with the bicycle's symmetry-breaking steer rate); each tree starts from its cheaper rollout."""
        n_steps, nu = problem.num_steps, self.dynamics.control_dim
        dtype, dev = problem.dtype, problem.device
        zeros = torch.zeros(n_steps, nu, dtype=dtype, device=dev)
        if isinstance(self.dynamics, KinematicBicycle):
            zeros[:, U.STEER_RATE] = self.config.solver.seed_steer_rate  # default start: symmetry-breaking steer rate
        if initial_controls is not None:
            guess = torch.as_tensor(initial_controls, dtype=dtype, device=dev)
            if guess.shape != (n_steps, nu):
                raise ValueError(f"initial_controls must be [{n_steps}, {nu}], got {tuple(guess.shape)}")
        elif warm_start is not None:
            guess = warm_start.initial_controls(problem)
        else:
            guess = None
        return zeros[None] if guess is None else torch.stack((torch.nan_to_num(guess, nan=0.0, posinf=0.0, neginf=0.0),
                                                              zeros))

    def _solve_numpy(self, problem: TrajectoryTreeProblem, targets: CostTargets, x0: torch.Tensor, cands: torch.Tensor,
                     bad: torch.Tensor, t_start: float) -> ILQRResult:
        """:meth:`solve` through :class:`NumpyTreeKernel` (same algorithm, numpy float64 arrays)."""
        t_prep = time.perf_counter()
        dyn = self.dynamics
        compiled = self.config.solver.compiled
        kernel = NumpyTreeKernel(problem, dyn.dt_s, dyn.wheelbase_m, dyn.steer_limit_rad, dyn.speed_floor_mps,
                                 compiled=compiled)
        np_cost, np_targets = NumpyMindCost(self.cost, compiled=compiled), NumpyCostTargets.from_targets(targets)
        with np.errstate(all="ignore"):
            out = kernel.solve(np_cost, np_targets, x0.numpy(), cands.numpy(), bad.numpy(), self.config.solver)
        t_setup, t_deriv, t_back, t_fwd, t_ls = out.times

        def step_cost(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
            with np.errstate(all="ignore"):
                return torch.from_numpy(np_cost.value(np_targets, x.numpy(), u.numpy()))

        return self._finalize(
            problem, targets, torch.from_numpy(out.states), torch.from_numpy(out.controls),
            torch.from_numpy(out.cost), torch.from_numpy(out.initial_cost), torch.from_numpy(out.iterations),
            torch.from_numpy(out.converged), torch.from_numpy(out.bad), out.n_iter, t_start,
            ((t_prep - t_start) + t_setup, t_deriv, t_back, t_fwd, t_ls), step_cost,
        )

    def _solve_torch(self, problem: TrajectoryTreeProblem, targets: CostTargets, x0: torch.Tensor, cands: torch.Tensor,
                     bad: torch.Tensor, t_start: float) -> ILQRResult:
        """:meth:`solve` in torch: the iteration loop over :meth:`_iterate`."""
        cfg = self.config.solver
        sync = problem.device.type == "cuda"
        it, initial_cost, bad = self._start(problem, targets, x0, cands, bad)
        alphas = torch.tensor(cfg.line_search_steps, dtype=problem.dtype, device=problem.device)
        model = self._model_buffers(problem)
        times = [0.0, 0.0, 0.0, 0.0]  # derivatives, backward, forward, line-search (s)
        n_iter = 0
        if sync:
            torch.cuda.synchronize(problem.device)
        t_setup = time.perf_counter() - t_start
        for _ in range(cfg.max_iterations):
            if not bool(it.active.any()):
                break
            n_iter += 1
            if not self._iterate(problem, targets, x0, it, model, alphas, times):
                break
        return self._finalize(problem, targets, it.x[problem.num_trees :], it.u, it.cost, initial_cost, it.iterations,
                              it.converged, bad, n_iter, t_start, (t_setup, *times))

    def _start(self, problem: TrajectoryTreeProblem, targets: CostTargets, x0: torch.Tensor, cands: torch.Tensor,
               bad: torch.Tensor) -> tuple[_Iterate, torch.Tensor, torch.Tensor]:
        """Each tree's cheapest candidate rollout: the first iterate, the initial cost ``[B]`` and the
        rejected trees ``[B]`` (``bad`` or a non-finite initial cost)."""
        n_trees, n_steps = problem.num_trees, problem.num_steps
        dtype, dev, tree = problem.dtype, problem.device, problem.step_tree
        xs, _ = forward_rollout(self.dynamics, x0, cands, None, None, torch.zeros(cands.shape[0], dtype=dtype, device=dev),
                                list(problem.layer_offsets), problem.parent_aug)
        cand_cost = tree_sum(self.cost.value(targets, xs[:, n_trees:], cands), tree, n_trees)
        cand_cost = torch.where(torch.isfinite(cand_cost), cand_cost, torch.full_like(cand_cost, math.inf))
        cost, pick = cand_cost.min(0)
        step_idx = torch.arange(n_steps, device=dev)
        u = cands[pick[tree], step_idx]
        x = torch.cat((xs[0, :n_trees], xs[pick[tree], n_trees + step_idx]), dim=0)
        initial_cost = cost.clone()
        bad = bad | ~torch.isfinite(cost)
        cost = torch.where(bad, torch.zeros_like(cost), cost)
        it = _Iterate(x=x, u=u, cost=cost, mu=torch.full((n_trees,), self.config.solver.reg_init, dtype=dtype, device=dev),
                      active=~bad, converged=torch.zeros(n_trees, dtype=torch.bool, device=dev),
                      iterations=torch.zeros(n_trees, dtype=torch.int64, device=dev))
        return it, initial_cost, bad

    def _model_buffers(self, problem: TrajectoryTreeProblem) -> _Model:
        """Zeroed :class:`_Model` buffers (the constant 1 of the augmented state set)."""
        nx, nu, n_steps = self.dynamics.state_dim, self.dynamics.control_dim, problem.num_steps
        dtype, dev = problem.dtype, problem.device
        f_aug = torch.zeros(n_steps, nx + 1, nx + 1 + nu, dtype=dtype, device=dev)
        f_aug[:, nx, nx] = 1.0
        return _Model(f_aug=f_aug, m_state=torch.zeros(n_steps, nx + 1, nx + 1, dtype=dtype, device=dev),
                      m_control=torch.zeros(n_steps, nx + 1 + nu, nx + 1 + nu, dtype=dtype, device=dev),
                      eye_u=torch.eye(nu, dtype=dtype, device=dev))

    def _linearise(self, problem: TrajectoryTreeProblem, targets: CostTargets, it: _Iterate, model: _Model
                   ) -> torch.Tensor:
        """Fill ``model`` at the iterate (dynamics Jacobians, cost gradient and Gauss-Newton Hessian,
        ``mu`` on ``Q_uu``); returns the parents' states ``[S, n]``."""
        nx = self.dynamics.state_dim
        d = self.cost.derivatives(targets, it.x[problem.num_trees :], it.u)
        x_par = it.x[problem.parent_aug]
        a_mat, b_mat = self.dynamics.jacobians(x_par, it.u)
        model.f_aug[:, :nx, :nx] = a_mat
        model.f_aug[:, :nx, nx + 1 :] = b_mat
        model.m_state[:, :nx, :nx] = d.lxx
        model.m_state[:, :nx, nx] = d.lx
        model.m_state[:, nx, :nx] = d.lx
        model.m_control[:, nx + 1 :, nx + 1 :] = torch.addcmul(d.luu, it.mu[problem.step_tree][:, None, None], model.eye_u)
        model.m_control[:, nx + 1 :, nx] = d.lu
        model.m_control[:, nx, nx + 1 :] = d.lu
        return x_par

    def _iterate(self, problem: TrajectoryTreeProblem, targets: CostTargets, x0: torch.Tensor, it: _Iterate,
                 model: _Model, alphas: torch.Tensor, times: list[float]) -> bool:
        """One iteration in place on ``it`` (``times`` accumulates the stage times); ``False`` when every
        active tree sits at a stationary point (they converge and the loop ends)."""
        cfg = self.config.solver
        nx, tree, n_trees = self.dynamics.state_dim, problem.step_tree, problem.num_trees
        t0 = time.perf_counter()
        x_par = self._linearise(problem, targets, it, model)
        t1 = time.perf_counter()
        gains, quu, pd = backward_pass(model.f_aug, model.m_state, model.m_control, n_trees, list(problem.layer_offsets),
                                       problem.parent_aug)
        t2 = time.perf_counter()
        tree_pd = ~tree_any(~pd | ~torch.isfinite(gains).flatten(1).all(-1), tree, n_trees)
        gains = torch.where(tree_pd[tree][:, None, None], gains, torch.zeros_like(gains))
        # predicted decrease of a step alpha: alpha k'Q_uu k - alpha^2/2 k'Q_uu k (k = -G[:, :, n])
        k_vec = gains[:, :, nx]
        kqk = tree_sum((k_vec * (quu @ k_vec[..., None]).squeeze(-1)).sum(-1), tree, n_trees)
        predicted = (alphas - 0.5 * alphas * alphas)[:, None] * kqk  # [nA, B], >= 0
        small_pred = tree_pd & (predicted[0] <= cfg.rel_tolerance * it.cost.abs().clamp_min(1e-12))
        times[0] += t1 - t0
        times[1] += t2 - t1
        if not bool((it.active & ~small_pred).any()):  # every active tree is at a stationary point
            it.converged |= it.active
            it.iterations += it.active.to(torch.int64)
            return False
        searching = it.active & tree_pd & ~small_pred
        best_cost, u_new, x_new, t_f = self._line_search(problem, targets, x0, it, gains, x_par, alphas, predicted,
                                                         searching)
        t3 = t2 + t_f
        # a tree at a stationary point (small_pred) stops where it is, as in the all-trees return above,
        # so a tree's iterates never depend on how long the other trees of the batch keep iterating
        self._accept(problem, it, best_cost, u_new, x_new, tree_pd & ~small_pred, small_pred)
        times[2] += t3 - t2
        times[3] += time.perf_counter() - t3
        return True

    def _line_search(self, problem: TrajectoryTreeProblem, targets: CostTargets, x0: torch.Tensor, it: _Iterate,
                     gains: torch.Tensor, x_par: torch.Tensor, alphas: torch.Tensor, predicted: torch.Tensor,
                     searching: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, float]:
        """Armijo line search of the searching trees: best passing cost ``[B]`` (``inf``: none), the
        controls ``[S, m]`` and states ``[S, n]`` of the passing steps and the rollout time (s)."""
        cfg = self.config.solver
        tree, n_trees = problem.step_tree, problem.num_trees
        step_idx = torch.arange(problem.num_steps, device=problem.device)
        n_alpha = alphas.shape[0]
        groups = [slice(0, n_alpha)] if cfg.line_search == "parallel" else [slice(i, i + 1) for i in range(n_alpha)]
        best_cost = torch.full_like(it.cost, math.inf)
        u_new, x_new = it.u, it.x[n_trees:]
        t_f = 0.0
        for group in groups:  # backtracking: one step size per rollout until every searching tree passed
            ta = time.perf_counter()
            xs_new, us_new = forward_rollout(self.dynamics, x0, it.u, gains, x_par, alphas[group],
                                             list(problem.layer_offsets), problem.parent_aug)
            t_f += time.perf_counter() - ta
            cost_new = tree_sum(self.cost.value(targets, xs_new[:, n_trees:], us_new), tree, n_trees)
            cost_new = torch.where(torch.isfinite(cost_new), cost_new, torch.full_like(cost_new, math.inf))
            decrease = it.cost[None] - cost_new
            ok = (decrease > cfg.armijo * predicted[group].clamp_min(0.0)) & (decrease > 0)
            masked, pick = torch.where(ok, cost_new, torch.full_like(cost_new, math.inf)).min(0)
            found = searching & torch.isfinite(masked)
            best_cost = torch.where(found, masked, best_cost)
            step_found = found[tree][:, None]
            u_new = torch.where(step_found, us_new[pick[tree], step_idx], u_new)
            x_new = torch.where(step_found, xs_new[pick[tree], n_trees + step_idx], x_new)
            searching = searching & ~found
            if not bool(searching.any()):
                break
        return best_cost, u_new, x_new, t_f

    def _accept(self, problem: TrajectoryTreeProblem, it: _Iterate, best_cost: torch.Tensor, u_new: torch.Tensor,
                x_new: torch.Tensor, descending: torch.Tensor, small_pred: torch.Tensor) -> None:
        """Take the passing steps, update ``mu`` and the convergence flags.

        ``descending [B]``: trees with a positive-definite model that are not at a stationary point.
        """
        cfg = self.config.solver
        n_trees = problem.num_trees
        mu_bump = cfg.reg_init if cfg.reg_init > 0 else 1e-6
        accept = it.active & descending & torch.isfinite(best_cost)
        step_accept = accept[problem.step_tree]
        it.u = torch.where(step_accept[:, None], u_new, it.u)
        x_steps = torch.where(step_accept[:, None], x_new, it.x[n_trees:])
        it.x = torch.cat((it.x[:n_trees], x_steps), dim=0)
        rel = (it.cost - best_cost) / it.cost.abs().clamp_min(1e-12)
        it.cost = torch.where(accept, best_cost, it.cost)
        mu = torch.where(accept, it.mu / cfg.reg_factor, torch.maximum(it.mu * cfg.reg_factor, torch.full_like(it.mu, mu_bump)))
        it.mu = torch.where(mu < cfg.reg_min, torch.zeros_like(mu), mu)
        it.iterations += it.active.to(torch.int64)
        done = it.active & ((accept & (rel < cfg.rel_tolerance)) | small_pred)
        stalled = it.active & ~accept & (it.mu > cfg.reg_max)
        it.converged |= done
        it.active = it.active & ~done & ~stalled

    # ------------------------------------------------------------------ result
    def _effective_controls(
        self, problem: TrajectoryTreeProblem, targets: CostTargets, states: torch.Tensor, controls: torch.Tensor,
        cost: torch.Tensor, step_cost: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Steer rates of steps whose steering hit the hard limit replaced by the applied ones
        ``(steer' - steer) / dt`` (what the vehicle should execute); those trees' costs recomputed, by
        ``step_cost(states, controls) -> [S]`` (the solve's own cost backend) or ``self.cost.value``."""
        dyn = self.dynamics
        if not isinstance(dyn, KinematicBicycle) or not math.isfinite(dyn.steer_limit_rad):
            return states, controls, cost
        x_par = torch.cat((problem.x0, states), dim=0)[problem.parent_aug]
        _, st_free = dyn.free_rows(x_par, controls)
        hit = (st_free == 0) & torch.isfinite(states[:, S.STEER])
        if not bool(hit.any()):
            return states, controls, cost
        applied = (states[:, S.STEER] - x_par[:, S.STEER]) / dyn.dt_s
        controls = controls.clone()
        controls[:, U.STEER_RATE] = torch.where(hit, applied, controls[:, U.STEER_RATE])
        n_trees = problem.num_trees
        step = self.cost.value(targets, states, controls) if step_cost is None else step_cost(states, controls)
        new_cost = tree_sum(step, problem.step_tree, n_trees)
        changed = tree_any(hit, problem.step_tree, n_trees)
        return states, controls, torch.where(changed, new_cost, cost)

    def _finalize(
        self,
        problem: TrajectoryTreeProblem,
        targets: CostTargets,
        states: torch.Tensor,
        controls: torch.Tensor,
        cost: torch.Tensor,
        initial_cost: torch.Tensor,
        iterations: torch.Tensor,
        converged: torch.Tensor,
        bad: torch.Tensor,
        n_iter: int,
        t_start: float,
        stage_s: tuple[float, float, float, float, float],
        step_cost: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
    ) -> ILQRResult:
        """Sanity check, braking fallback of rejected trees, timings -> :class:`ILQRResult`.

        ``stage_s``: setup, derivatives, backward, forward and line-search times (s); ``step_cost``: as in
        :meth:`_effective_controls`.
        """
        tree, n_trees, dev = problem.step_tree, problem.num_trees, problem.device
        t5 = time.perf_counter()
        states, controls, cost = self._effective_controls(problem, targets, states, controls, cost, step_cost)
        fallback = bad | unsane_trees(problem, states, controls, self.config.fallback, self.dynamics.state_dim)
        fallback = fallback | ~torch.isfinite(cost)
        if bool(fallback.any()):
            brake_x, brake_u = self.braking_plan(problem)
            step_fb = fallback[tree][:, None]
            states = torch.where(step_fb, brake_x, states)
            controls = torch.where(step_fb, brake_u, controls)
            fb_cost = tree_sum(self.cost.value(targets, brake_x, brake_u), tree, n_trees)
            cost = torch.where(fallback, torch.nan_to_num(fb_cost, nan=math.inf), cost)
            converged = converged & ~fallback
            log.warning("tree iLQR: %d of %d trees fell back to the braking plan", int(fallback.sum()), n_trees)
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)
        t_end = time.perf_counter()
        t_setup, t_deriv, t_back, t_fwd, t_ls = stage_s
        timings = SolveTimings(
            total_ms=(t_end - t_start) * 1e3,
            setup_ms=t_setup * 1e3,
            derivatives_ms=t_deriv * 1e3,
            backward_ms=t_back * 1e3,
            forward_ms=t_fwd * 1e3,
            line_search_cost_ms=t_ls * 1e3,
            finalize_ms=(t_end - t5) * 1e3,
            iterations=n_iter,
        )
        return ILQRResult(
            states=states,
            controls=controls,
            cost=cost,
            initial_cost=torch.nan_to_num(initial_cost, nan=math.inf),
            iterations=iterations,
            converged=converged,
            fallback=fallback,
            timings=timings,
            targets=targets if isinstance(targets, CostTargets) else None,
        )
