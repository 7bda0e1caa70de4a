"""Batched tree iLQR for MIND contingency planning (DESIGN §6, paper §V and §VI-B).

The problem (:class:`~mind.planning.trajectory_tree.TrajectoryTreeProblem`) is a forest of
trajectory trees stored as a step graph sorted by time. One iteration:

1. costs' gradients / Gauss–Newton Hessians and the dynamics' Jacobians at every step at once;
2. backward pass over time layers ``T .. 1``: for all steps of one layer (every segment of every
   tree) the augmented Q-function ``Q = F^T (l_x + V) F + l_u`` is formed with batched matrix
   products, the 2x2 ``Q_uu`` is inverted in closed form and each step's value function is
   added into its parent's with ``index_add_`` (this is where children's value functions are
   summed at branch points);
3. forward rollout over layers ``1 .. T`` with the feedback law for several line-search step
   sizes in parallel; each tree picks its own best step size (Armijo test on the predicted
   decrease), its own Levenberg–Marquardt regularisation (``Q_uu + mu I``: increased on a
   non-positive-definite ``Q_uu`` or a failed line search, decreased on success) and converges
   on its own (relative cost decrease below the tolerance).

On the CPU (float64, kinematic bicycle, :class:`MindCost`; ``SolverConfig.backend = auto``) the
loop runs as numpy float64 kernels (:class:`_NumpyTreeKernel`, :class:`~mind.planning.costs.NumpyMindCost`):
same algorithm and iterates as the torch path, about 1 µs per array operation instead of 5–10 µs;
the backward pass folds the bicycle's constant ``B`` into the Q-function (``Q_ue``, ``Q_uu`` are
slices of ``P Â``), and layers without a branch point use views instead of gathers. With
``SolverConfig.compiled`` (default) the two time recursions (rollout, backward pass) and the cost's
nearest-route-segment search and collision term run as compiled loops (:mod:`mind.planning._jit`,
numba): same arithmetic, without one array operation per layer, and the collision loop skips the
(ego circle, agent) pairs outside ``D_bnd``.

The only Python loops run over time layers and iterations. A tree whose inputs are not finite,
whose start state is outside the sanity bounds, or whose solution is not finite / leaves the
sanity bounds is replaced by a braking plan (constant comfortable deceleration along the
current heading to standstill, steering returned to zero) and flagged in ``fallback``.

Augmented notation: per step, ``e = [dx; 1]`` (7) and ``z = [dx_parent; 1; du]`` (9), with
``e_s = F_s z``, ``F_s = [[A, 0, B], [0, 1, 0]]``; quadratic models are ``0.5 e^T M e``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from mind.core.state import S, U
from mind.planning._jit import riccati_kernel, rollout_kernel
from mind.planning.costs import (
    CostTargets,
    CostWeights,
    KinematicLimits,
    MindCost,
    NumpyCostTargets,
    NumpyMindCost,
)
from mind.planning.dynamics import BicycleConfig, Dynamics, KinematicBicycle, LinearDynamics
from mind.planning.trajectory_tree import TrajectoryTreeProblem

log = logging.getLogger(__name__)

_DTYPES = {"float64": torch.float64, "float32": torch.float32}


@dataclass(frozen=True)
class SolverConfig:
    """iLQR settings.

    Attributes:
        max_iterations: iteration cap per solve.
        rel_tolerance: converged when the relative cost decrease of an accepted step (or the
            predicted decrease of a full step) falls below this.
        line_search_steps: step sizes, largest first.
        line_search: ``backtracking`` (default: the steps are tried one after the other and each
            tree takes the first that passes the Armijo test, so a full step costs one rollout) or
            ``parallel`` (all steps rolled out together and each tree takes the lowest passing cost;
            more work per iteration but no sequential dependence, for wide GPU batches).
        armijo: accepted if actual decrease > armijo * predicted decrease.
        reg_init, reg_min, reg_max, reg_factor: Levenberg–Marquardt ``mu`` on ``Q_uu``.
        dtype: ``float64`` (default) or ``float32``.
        backend: ``auto`` (default: the numpy float64 kernel for float64 problems on the CPU with
            the kinematic bicycle and :class:`MindCost`, torch otherwise) or ``torch`` (always torch).
        compiled: in the numpy kernel, run the rollout and the backward pass as compiled step loops
            (:mod:`mind.planning._jit`, numba) instead of one numpy operation per time layer; same
            arithmetic, a fraction of the per-layer overhead.
        seed_steer_rate: steer rate (rad/s) of the default start (otherwise zero controls). A
            zero-steer start on a mirror-symmetric problem (an agent straight ahead on the route) sits
            on a stationary point of the steering that the Gauss-Newton model cannot leave; a tiny
            constant steer rate breaks the symmetry (0 disables it).
        hard_limits: the default kinematic bicycle clamps its steering angle to
            ``±limits.steer_max_rad`` and floors its speed at ``limits.speed_min_mps`` in every
            rollout (box-constrained iLQR: clamped rows get zero Jacobians), so no solution can leave
            them whatever the other costs ask; the squared-hinge barriers still shape the approach.
    """

    max_iterations: int = 30
    rel_tolerance: float = 1e-4
    line_search_steps: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1, 0.03)
    line_search: str = "backtracking"
    armijo: float = 1e-4
    reg_init: float = 1e-6
    reg_min: float = 1e-9
    reg_max: float = 1e8
    reg_factor: float = 10.0
    dtype: str = "float64"
    backend: str = "auto"
    compiled: bool = True
    seed_steer_rate: float = 1e-3
    hard_limits: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.compiled, bool):
            raise ValueError(f"planner solver.compiled must be a bool, got {self.compiled!r}")
        if not isinstance(self.hard_limits, bool):
            raise ValueError(f"planner solver.hard_limits must be a bool, got {self.hard_limits!r}")
        object.__setattr__(self, "line_search_steps", tuple(float(a) for a in self.line_search_steps))
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise ValueError(f"planner solver.max_iterations must be an int >= 1, got {self.max_iterations!r}")
        if not self.line_search_steps or any(not (0 < a <= 1) for a in self.line_search_steps):
            raise ValueError(f"planner solver.line_search_steps must be non-empty values in (0, 1], got {self.line_search_steps}")
        if not isinstance(self.seed_steer_rate, (int, float)) or not math.isfinite(self.seed_steer_rate) \
                or abs(self.seed_steer_rate) > 0.1:
            raise ValueError(f"planner solver.seed_steer_rate must be a finite number in [-0.1, 0.1] rad/s, "
                             f"got {self.seed_steer_rate!r}")
        for key in ("rel_tolerance", "armijo", "reg_init", "reg_min", "reg_max"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"planner solver.{key} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.reg_factor, (int, float)) and self.reg_factor > 1):
            raise ValueError(f"planner solver.reg_factor must be > 1, got {self.reg_factor!r}")
        if self.dtype not in _DTYPES:
            raise ValueError(f"planner solver.dtype must be one of {sorted(_DTYPES)}, got {self.dtype!r}")
        if self.line_search not in ("backtracking", "parallel"):
            raise ValueError(f"planner solver.line_search must be 'backtracking' or 'parallel', got {self.line_search!r}")
        if self.backend not in ("auto", "torch"):
            raise ValueError(f"planner solver.backend must be 'auto' or 'torch', got {self.backend!r}")

    @property
    def torch_dtype(self) -> torch.dtype:
        return _DTYPES[self.dtype]


@dataclass(frozen=True)
class FallbackConfig:
    """Braking fallback and sanity bounds (a start or a solution outside them is rejected).

    Attributes:
        brake_decel_mps2: comfortable deceleration of the braking plan (> 0).
        max_speed_mps: |speed| bound on start and solution states.
        max_abs_accel_mps2: |acceleration| bound on start and solution states.
        max_abs_steer_rad: |steering angle| bound on start and solution states.
    """

    brake_decel_mps2: float = 3.0
    max_speed_mps: float = 40.0
    max_abs_accel_mps2: float = 15.0
    max_abs_steer_rad: float = 0.8

    def __post_init__(self) -> None:
        for key in ("brake_decel_mps2", "max_speed_mps", "max_abs_accel_mps2", "max_abs_steer_rad"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"planner fallback.{key} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class ILQRConfig:
    """Everything the tree iLQR needs (``conf/planner/optim/ilqr.yaml``: ``ilqr`` node)."""

    dynamics: BicycleConfig = field(default_factory=BicycleConfig)
    limits: KinematicLimits = field(default_factory=KinematicLimits)
    costs: CostWeights = field(default_factory=CostWeights)
    solver: SolverConfig = field(default_factory=SolverConfig)
    fallback: FallbackConfig = field(default_factory=FallbackConfig)

    def __post_init__(self) -> None:
        for key, kind in (("dynamics", BicycleConfig), ("limits", KinematicLimits), ("costs", CostWeights),
                          ("solver", SolverConfig), ("fallback", FallbackConfig)):
            if not isinstance(getattr(self, key), kind):
                raise TypeError(f"planner ilqr.{key} must be a {kind.__name__} (a `_target_` node), "
                                f"got {type(getattr(self, key)).__name__}")


@dataclass(frozen=True)
class SolveTimings:
    """Wall times of one solve in milliseconds."""

    total_ms: float
    setup_ms: float
    derivatives_ms: float
    backward_ms: float
    forward_ms: float
    line_search_cost_ms: float
    finalize_ms: float
    iterations: int


@dataclass(frozen=True)
class ILQRResult:
    """Solution of a batch of trajectory trees.

    Attributes:
        states: ``[S, 6]`` state after each step; controls: ``[S, 2]`` control of each step.
        cost: ``[B]`` final cost per tree; initial_cost: ``[B]`` cost of the initial guess.
        iterations: int64 ``[B]``; converged: bool ``[B]``; fallback: bool ``[B]`` (braking plan).
        timings: :class:`SolveTimings`.
    """

    states: torch.Tensor
    controls: torch.Tensor
    cost: torch.Tensor
    initial_cost: torch.Tensor
    iterations: torch.Tensor
    converged: torch.Tensor
    fallback: torch.Tensor
    timings: SolveTimings

    def first_controls(self, problem: TrajectoryTreeProblem) -> torch.Tensor:
        """``[B, 2]`` control of each tree's first step (shared by all its branches)."""
        out = torch.zeros(problem.num_trees, self.controls.shape[-1], dtype=self.controls.dtype, device=self.controls.device)
        first = problem.layer(1)
        out[problem.step_tree[first]] = self.controls[first]
        return out


@dataclass(frozen=True)
class WarmStart:
    """Controls per tree and time index used as the initial guess of the next solve.

    Attributes:
        controls: ``[B, T, 2]`` (row ``t - 1`` is the control of time index ``t``); ``B = 1``
            is broadcast to every tree.
    """

    controls: torch.Tensor

    @classmethod
    def from_result(cls, problem: TrajectoryTreeProblem, result: ILQRResult, shift_steps: int = 1) -> WarmStart:
        """Shift the previous plan by ``shift_steps`` along each tree's most probable path.

        The path starts at the root and follows the most probable child at every branch point; its
        controls shifted by ``shift_steps`` (the last one held) seed the next solve.
        """
        if shift_steps < 0:
            raise ValueError(f"WarmStart.from_result: shift_steps must be >= 0, got {shift_steps}")
        n_trees, n_layers = problem.num_trees, problem.num_layers
        dev = problem.device
        controls = torch.zeros(n_trees, n_layers, result.controls.shape[-1], dtype=result.controls.dtype, device=dev)
        current = torch.full((n_trees,), -1, dtype=torch.int64, device=dev)
        big = problem.num_steps + 1
        for t in range(1, n_layers + 1):
            sl = problem.layer(t)
            idx = torch.arange(sl.start, sl.stop, device=dev)
            tree = problem.step_tree[sl]
            cand = problem.step_parent[sl] == current[tree]
            score = torch.where(cand, problem.step_weight[sl], torch.full_like(problem.step_weight[sl], -1.0))
            best = torch.full((n_trees,), -1.0, dtype=score.dtype, device=dev).scatter_reduce(0, tree, score, "amax")
            chosen = cand & (score == best[tree])
            pick = torch.full((n_trees,), big, dtype=torch.int64, device=dev).scatter_reduce(
                0, tree, torch.where(chosen, idx, torch.full_like(idx, big)), "amin"
            )
            has = pick < big
            current = torch.where(has, pick, current)
            prev = controls[:, t - 2] if t > 1 else torch.zeros_like(controls[:, 0])
            controls[:, t - 1] = torch.where(has[:, None], result.controls[pick.clamp(max=problem.num_steps - 1)], prev)
        if shift_steps > 0:
            tail = controls[:, -1:].expand(n_trees, min(shift_steps, n_layers), controls.shape[-1])
            controls = torch.cat((controls[:, shift_steps:], tail), dim=1)[:, :n_layers]
        return cls(controls=controls)

    def initial_controls(self, problem: TrajectoryTreeProblem) -> torch.Tensor:
        """``[S, 2]`` initial guess for ``problem`` (times beyond the warm start hold its last control)."""
        ctrl = self.controls.to(dtype=problem.dtype, device=problem.device)
        if ctrl.ndim != 3 or ctrl.shape[0] not in (1, problem.num_trees) or ctrl.shape[1] < 1:
            raise ValueError(f"WarmStart.controls must be [1 or {problem.num_trees}, T, 2], got {tuple(ctrl.shape)}")
        tree = problem.step_tree if ctrl.shape[0] > 1 else torch.zeros_like(problem.step_tree)
        t_idx = (problem.step_time - 1).clamp(max=ctrl.shape[1] - 1)
        return ctrl[tree, t_idx]


_EMPTY = torch.empty(0)


@torch.jit.script
def _riccati(
    f_aug: torch.Tensor,
    f_t: torch.Tensor,
    m_state: torch.Tensor,
    m_control: torch.Tensor,
    n_trees: int,
    offsets: list[int],
    parent_aug: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Backward pass over time layers (latest first); value functions summed into parents.

    ``f_aug [S, n+1, n+1+m]``, ``m_state [S, n+1, n+1]``, ``m_control [S, n+1+m, n+1+m]``.
    Returns gains ``G [S, m, n+1]`` and ``Q_uu [S, m, m]``.
    """
    n_steps = f_aug.shape[0]
    ne = f_aug.shape[1]
    m = f_aug.shape[2] - ne
    value = torch.zeros(n_trees + n_steps, ne, ne, dtype=f_aug.dtype, device=f_aug.device)
    gains = torch.empty(n_steps, m, ne, dtype=f_aug.dtype, device=f_aug.device)
    quu_all = torch.empty(n_steps, m, m, dtype=f_aug.dtype, device=f_aug.device)
    for i in range(len(offsets) - 2, -1, -1):
        lo = offsets[i]
        hi = offsets[i + 1]
        p = m_state[lo:hi] + value[n_trees + lo : n_trees + hi]
        q = torch.baddbmm(m_control[lo:hi], f_t[lo:hi], torch.bmm(p, f_aug[lo:hi]))
        quu = q[:, ne:, ne:]
        g = torch.linalg.solve_ex(quu, q[:, ne:, :ne])[0]
        value.index_add_(0, parent_aug[lo:hi], torch.baddbmm(q[:, :ne, :ne], q[:, :ne, ne:], g, beta=1.0, alpha=-1.0))
        gains[lo:hi] = g
        quu_all[lo:hi] = quu
    return gains, quu_all


@torch.jit.script
def _rollout(
    xs: torch.Tensor,
    us: torch.Tensor,
    base: torch.Tensor,
    k_x: torch.Tensor,
    parent_old: torch.Tensor,
    offsets: list[int],
    parent_aug: torch.Tensor,
    n_trees: int,
    closed: bool,
    mode: int,
    dt: float,
    inv_wheelbase: float,
    a_t: torch.Tensor,
    b_t: torch.Tensor,
    phase: torch.Tensor,
    steer_limit: float,
    speed_floor: float,
) -> None:
    """Forward pass over time layers, in place into ``xs [nA, B+S, n]`` and ``us [nA, S, m]``.

    ``mode`` 0: kinematic bicycle (``dt``, ``inv_wheelbase``); 1: linear ``x A^T + u B^T``.
    ``closed``: apply the feedback ``-K (x_parent - parent_old)`` to ``base``. ``phase = (0, pi/2)``
    gives ``(cos(yaw), sin(yaw))`` as ``cos(yaw - phase)``; the bicycle's new speed is floored at
    ``speed_floor`` and its new steering angle clamped to ``±steer_limit`` (``inf``: no limit).
    """
    for i in range(len(offsets) - 1):
        lo = offsets[i]
        hi = offsets[i + 1]
        xp = xs.index_select(1, parent_aug[lo:hi])
        if closed:
            u = base[:, lo:hi] - (k_x[lo:hi] * (xp - parent_old[lo:hi]).unsqueeze(-2)).sum(-1)
            us[:, lo:hi] = u
        else:
            u = base[:, lo:hi]
        if mode == 0:
            v = xp[:, :, 2:3]
            heading = torch.cos(xp[:, :, 3:4] - phase)
            yaw_rate = torch.tan(xp[:, :, 5:6]) * v * inv_wheelbase
            rate = torch.cat((heading * v, xp[:, :, 4:5], yaw_rate, u), dim=-1)
            new = torch.add(xp, rate, alpha=dt)
            new[:, :, 2] = new[:, :, 2].clamp_min(speed_floor)
            new[:, :, 5] = new[:, :, 5].clamp(-steer_limit, steer_limit)
            xs[:, n_trees + lo : n_trees + hi] = new
        else:
            xs[:, n_trees + lo : n_trees + hi] = torch.matmul(xp, a_t) + torch.matmul(u, b_t)


# ---------------------------------------------------------------------- CPU kernel (numpy float64)
_ADJ_SIGN = np.array([[1.0, -1.0], [-1.0, 1.0]])
_EMPTY2, _EMPTY3 = np.zeros((0, 6)), np.zeros((0, 2, 6))  # typed placeholders of an open-loop compiled rollout


@dataclass(frozen=True)
class _NumpyLoopResult:
    states: np.ndarray  # [S, 6]
    controls: np.ndarray  # [S, 2]
    cost: np.ndarray  # [B]
    initial_cost: np.ndarray  # [B]
    bad: np.ndarray  # [B] bool (input flags or non-finite initial cost)
    iterations: np.ndarray  # [B] int64
    converged: np.ndarray  # [B] bool
    n_iter: int
    times: tuple[float, float, float, float, float]  # setup, derivatives, backward, forward, line-search (s)


class _NumpyTreeKernel:
    """The solver loop of :class:`TreeILQR` for the kinematic bicycle and :class:`MindCost` on the CPU.

    Same algorithm and arithmetic as the torch path (``_riccati``, ``_rollout`` and the loop in
    :meth:`TreeILQR.solve`), written with numpy float64 arrays: on these small problems the
    cost of one array operation (about 1 µs in numpy, 5–10 µs in torch) dominates, and a solve
    is a few thousand of them. Loops run over time layers and iterations only.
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
        xs = np.empty((n_a, nb + self.n_steps, 6))
        xs[:, :nb] = x0
        if self.compiled:
            us = np.empty_like(base)
            closed = k_x is not None
            rollout_kernel(xs, us, np.ascontiguousarray(base), np.ascontiguousarray(k_x) if closed else _EMPTY3,
                           np.ascontiguousarray(x_par_old) if closed else _EMPTY2,
                           self.parent_aug, nb, closed, self.dt, self.inv_l, float(self.steer_limit), float(self.speed_floor))
            return xs, us
        us = base if k_x is None else np.empty_like(base)
        dt, inv_l = self.dt, self.inv_l
        for lo, hi, par, _ in self.layers:
            xp = xs[:, par]
            if k_x is None:
                u = base[:, lo:hi]
            else:
                u = us[:, lo:hi]
                np.subtract(base[:, lo:hi], (k_x[lo:hi] @ (xp - x_par_old[lo:hi])[..., None])[..., 0], out=u)
            vdt = xp[..., 2] * dt
            yaw = xp[..., 3]
            out = xs[:, nb + lo : nb + hi]
            out[..., 0] = xp[..., 0] + np.cos(yaw) * vdt
            out[..., 1] = xp[..., 1] + np.sin(yaw) * vdt
            np.maximum(xp[..., 2] + dt * xp[..., 4], self.speed_floor, out=out[..., 2])
            out[..., 3] = yaw + np.tan(xp[..., 5]) * vdt * inv_l
            out[..., 4:] = xp[..., 4:] + dt * u
            steer = out[..., 5]
            np.minimum(steer, self.steer_limit, out=steer)  # two ufuncs: cheaper than np.clip's wrapper
            np.maximum(steer, -self.steer_limit, out=steer)
        return xs, us

    def riccati(self, a_hat: np.ndarray, m_state: np.ndarray, l_ue: np.ndarray, r_uu: np.ndarray,
                b_diag: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Backward pass (see ``_riccati``) with the bicycle's diagonal ``B`` (``b_diag [S, 2]``: ``dt`` on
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

    def solve(self, cost: NumpyMindCost, targets: NumpyCostTargets, x0: np.ndarray, cands: np.ndarray,
              bad: np.ndarray, cfg: SolverConfig) -> _NumpyLoopResult:
        """The iteration loop of :meth:`TreeILQR.solve` (same acceptance, regularisation and stopping)."""
        t_start = time.perf_counter()
        nb, n_steps = self.n_trees, self.n_steps
        nx, nu = 6, 2
        tree = self.tree
        xs, _ = self.rollout(x0, cands, None, None)
        cand_cost = self.tree_sum(cost.value(targets, xs[:, nb:], cands))
        cand_cost = np.where(np.isfinite(cand_cost), cand_cost, math.inf)
        pick = cand_cost.argmin(0)
        cost_now = cand_cost[pick, np.arange(nb)]
        step_idx = np.arange(n_steps)
        step_pick = pick[tree]
        u = cands[step_pick, step_idx]
        x = np.concatenate((xs[0, :nb], xs[step_pick, nb + step_idx]), axis=0)
        initial_cost = cost_now.copy()
        bad = bad | ~np.isfinite(cost_now)
        cost_now = np.where(bad, 0.0, cost_now)

        alphas = np.asarray(cfg.line_search_steps, dtype=np.float64)
        mu = np.full(nb, cfg.reg_init)
        mu_bump = cfg.reg_init if cfg.reg_init > 0 else 1e-6
        active = ~bad
        converged = np.zeros(nb, dtype=bool)
        iterations = np.zeros(nb, dtype=np.int64)
        dt = self.dt
        f_aug = np.zeros((n_steps, nx + 1, nx + 1))  # Â = [[A, 0], [0, 1]]
        f_aug[:, np.arange(nx + 1), np.arange(nx + 1)] = 1.0
        f_aug[:, S.V, S.ACC] = dt
        m_state = np.zeros((n_steps, nx + 1, nx + 1))
        l_ue = np.zeros((n_steps, nu, nx + 1))
        r_uu = np.zeros((n_steps, nu, nu))
        b_diag = np.full((n_steps, nu), dt)
        t_deriv = t_back = t_fwd = t_ls = 0.0
        n_iter = 0
        t_setup = time.perf_counter() - t_start
        for _ in range(cfg.max_iterations):
            if not active.any():
                break
            n_iter += 1
            t0 = time.perf_counter()
            d = cost.derivatives(targets, x[nb:], u)
            x_par = x[self.parent_aug]
            v, yaw, tan_st = x_par[:, S.V], x_par[:, S.YAW], np.tan(x_par[:, S.STEER])
            cos_yaw, sin_yaw = np.cos(yaw), np.sin(yaw)
            f_aug[:, S.X, S.V] = dt * cos_yaw
            f_aug[:, S.X, S.YAW] = -dt * v * sin_yaw
            f_aug[:, S.Y, S.V] = dt * sin_yaw
            f_aug[:, S.Y, S.YAW] = dt * v * cos_yaw
            f_aug[:, S.YAW, S.V] = dt * tan_st * self.inv_l
            f_aug[:, S.YAW, S.STEER] = dt * v * (1.0 + tan_st * tan_st) * self.inv_l
            # hard limits: a clamped row depends on neither the state nor the control
            v_free = (v + dt * x_par[:, S.ACC] >= self.speed_floor).astype(np.float64)
            st_free = (np.abs(x_par[:, S.STEER] + dt * u[:, U.STEER_RATE]) <= self.steer_limit).astype(np.float64)
            f_aug[:, S.V, S.V] = v_free
            f_aug[:, S.V, S.ACC] = dt * v_free
            f_aug[:, S.STEER, S.STEER] = st_free
            b_diag[:, U.STEER_RATE] = dt * st_free
            m_state[:, :nx, :nx] = d.lxx
            m_state[:, :nx, nx] = d.lx
            m_state[:, nx, :nx] = d.lx
            mu_s = mu[tree]
            r_uu[:] = d.luu
            r_uu[:, U.JERK, U.JERK] += mu_s
            r_uu[:, U.STEER_RATE, U.STEER_RATE] += mu_s
            l_ue[:, :, nx] = d.lu
            t1 = time.perf_counter()
            gains, quu, det = self.riccati(f_aug, m_state, l_ue, r_uu, b_diag)
            t2 = time.perf_counter()
            step_bad = ~((quu[:, 0, 0] > 0) & (det > 0)) | ~np.isfinite(gains).all((1, 2))
            tree_pd = self.tree_sum(step_bad.astype(np.float64)) == 0
            if not tree_pd.all():
                gains = np.where(tree_pd[tree][:, None, None], gains, 0.0)
            k_vec = gains[:, :, nx]
            kqk = self.tree_sum((k_vec * (quu @ k_vec[..., None])[..., 0]).sum(-1))
            predicted = (alphas - 0.5 * alphas * alphas)[:, None] * kqk
            small_pred = tree_pd & (predicted[0] <= cfg.rel_tolerance * np.maximum(np.abs(cost_now), 1e-12))
            if not (active & ~small_pred).any():
                converged |= active
                iterations += active
                t_deriv += t1 - t0
                t_back += t2 - t1
                break
            searching = active & tree_pd & ~small_pred
            groups = [np.arange(len(alphas))] if cfg.line_search == "parallel" else [[i] for i in range(len(alphas))]
            best_cost = np.full(nb, math.inf)
            u_new, x_new = u.copy(), x[nb:].copy()
            t_f = t_c = 0.0
            for group in groups:  # backtracking: one step size per rollout until every searching tree passed
                ta = time.perf_counter()
                base = u[None] - alphas[group, None, None] * gains[None, :, :, nx]
                xs_new, us_new = self.rollout(x0, base, gains[:, :, :nx], x_par)
                tb = time.perf_counter()
                cost_new = self.tree_sum(cost.value(targets, xs_new[:, nb:], us_new))
                cost_new = np.where(np.isfinite(cost_new), cost_new, math.inf)
                decrease = cost_now[None] - cost_new
                ok = (decrease > cfg.armijo * np.maximum(predicted[group], 0.0)) & (decrease > 0)
                masked = np.where(ok, cost_new, math.inf)
                pick = masked.argmin(0)
                found = searching & np.isfinite(masked[pick, np.arange(nb)])
                best_cost = np.where(found, masked[pick, np.arange(nb)], best_cost)
                step_found = found[tree]
                sel = pick[tree]
                u_new = np.where(step_found[:, None], us_new[sel, step_idx], u_new)
                x_new = np.where(step_found[:, None], xs_new[sel, nb + step_idx], x_new)
                searching = searching & ~found
                t_f += tb - ta
                t_c += time.perf_counter() - tb
                if not searching.any():
                    break
            t3 = t2 + t_f
            accept = active & tree_pd & ~small_pred & np.isfinite(best_cost)  # as in TreeILQR.solve
            step_accept = accept[tree]
            u = np.where(step_accept[:, None], u_new, u)
            x[nb:] = np.where(step_accept[:, None], x_new, x[nb:])
            rel = (cost_now - best_cost) / np.maximum(np.abs(cost_now), 1e-12)
            cost_now = np.where(accept, best_cost, cost_now)
            mu = np.where(accept, mu / cfg.reg_factor, np.maximum(mu * cfg.reg_factor, mu_bump))
            mu = np.where(mu < cfg.reg_min, 0.0, mu)
            iterations += active
            done = active & ((accept & (rel < cfg.rel_tolerance)) | small_pred)
            stalled = active & ~accept & (mu > cfg.reg_max)
            converged |= done
            active = active & ~done & ~stalled
            t_deriv += t1 - t0
            t_back += t2 - t1
            t_fwd += t_f
            t_ls += time.perf_counter() - t3
        return _NumpyLoopResult(
            states=x[nb:], controls=u, cost=cost_now, initial_cost=initial_cost, bad=bad, iterations=iterations,
            converged=converged, n_iter=n_iter, times=(t_setup, t_deriv, t_back, t_fwd, t_ls),
        )


class TreeILQR:
    """Batched tree iLQR (module docstring).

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

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _tree_sum(values: torch.Tensor, step_tree: torch.Tensor, n_trees: int) -> torch.Tensor:
        """Sum ``[..., S]`` per tree -> ``[..., B]``."""
        out = torch.zeros(*values.shape[:-1], n_trees, dtype=values.dtype, device=values.device)
        return out.index_add_(-1, step_tree, values)

    def _tree_any(self, flags: torch.Tensor, step_tree: torch.Tensor, n_trees: int) -> torch.Tensor:
        """``flags [S]`` bool -> ``[B]`` whether any step of the tree is flagged."""
        return self._tree_sum(flags.to(torch.float64 if flags.device.type == "cpu" else torch.float32), step_tree, n_trees) > 0

    def _invalid_inputs(self, problem: TrajectoryTreeProblem) -> torch.Tensor:
        """``[B]`` trees with non-finite inputs or a start state outside the sanity bounds."""
        fb = self.config.fallback
        x0 = problem.x0
        bad = ~torch.isfinite(x0).all(-1)
        if self.dynamics.state_dim == len(S):
            bad |= (x0[:, S.V].abs() > fb.max_speed_mps) | (x0[:, S.ACC].abs() > fb.max_abs_accel_mps2)
            bad |= x0[:, S.STEER].abs() > fb.max_abs_steer_rad
        step_bad = ~torch.isfinite(problem.ego_mean).all(-1) | ~torch.isfinite(problem.ego_cov).flatten(-2).all(-1)
        agent_bad = (~torch.isfinite(problem.agent_mean).all(-1)) | (~torch.isfinite(problem.agent_cov).flatten(-2).all(-1))
        step_bad |= (agent_bad & problem.agent_valid).any(-1)
        step_bad |= ~torch.isfinite(problem.target_speed) | ~torch.isfinite(problem.step_weight)
        bad |= self._tree_any(step_bad, problem.step_tree, problem.num_trees)
        bad |= ~torch.isfinite(problem.route).flatten(1).all(-1)
        return bad

    def _unsane(self, problem: TrajectoryTreeProblem, states: torch.Tensor, controls: torch.Tensor) -> torch.Tensor:
        """``[B]`` trees whose solution is not finite or leaves the sanity bounds."""
        fb = self.config.fallback
        step_bad = ~torch.isfinite(states).all(-1) | ~torch.isfinite(controls).all(-1)
        if self.dynamics.state_dim == len(S):
            step_bad |= (states[:, S.V] < -1.0) | (states[:, S.V] > fb.max_speed_mps)
            step_bad |= states[:, S.ACC].abs() > fb.max_abs_accel_mps2
            step_bad |= states[:, S.STEER].abs() > fb.max_abs_steer_rad
        return self._tree_any(step_bad, problem.step_tree, problem.num_trees)

    def braking_plan(self, problem: TrajectoryTreeProblem) -> tuple[torch.Tensor, torch.Tensor]:
        """Braking fallback for every tree: ``(states [S, 6], controls [S, 2])``, always finite.

        Constant deceleration ``brake_decel_mps2`` along the start heading until standstill (then
        ``a = 0``); steering returned to zero in the first step. The start state is sanitised
        (non-finite -> 0, speed clipped to ``[0, max_speed_mps]``).
        """
        fb = self.config.fallback
        dt = problem.dt_s
        x0 = torch.nan_to_num(problem.x0, nan=0.0, posinf=0.0, neginf=0.0)
        x0 = torch.where(x0.abs() > 1e9, torch.zeros_like(x0), x0)
        start = x0[problem.step_tree]  # [S, 6]
        v0 = start[:, S.V].clamp(0.0, fb.max_speed_mps)
        b = fb.brake_decel_mps2
        tau = problem.step_time.to(x0.dtype) * dt
        tau_prev = tau - dt
        t_stop = v0 / b
        tm = torch.minimum(tau, t_stop)
        dist = v0 * tm - 0.5 * b * tm * tm
        yaw = torch.remainder(start[:, S.YAW] + math.pi, 2 * math.pi) - math.pi
        states = torch.zeros_like(start)
        states[:, S.X] = start[:, S.X] + dist * torch.cos(yaw)
        states[:, S.Y] = start[:, S.Y] + dist * torch.sin(yaw)
        states[:, S.V] = (v0 - b * tau).clamp_min(0.0)
        states[:, S.YAW] = yaw
        acc = torch.where(v0 - b * tau > 0, torch.full_like(tau, -b), torch.zeros_like(tau))
        acc_prev = torch.where(v0 - b * tau_prev > 0, torch.full_like(tau, -b), torch.zeros_like(tau))
        acc_prev = torch.where(problem.step_time == 1, start[:, S.ACC].clamp(-fb.max_abs_accel_mps2, fb.max_abs_accel_mps2), acc_prev)
        states[:, S.ACC] = acc
        controls = torch.zeros(problem.num_steps, 2, dtype=x0.dtype, device=x0.device)
        controls[:, U.JERK] = (acc - acc_prev) / dt
        first_steer = start[:, S.STEER].clamp(-fb.max_abs_steer_rad, fb.max_abs_steer_rad)
        controls[:, U.STEER_RATE] = torch.where(problem.step_time == 1, -first_steer / dt, torch.zeros_like(tau))
        return states, controls

    def rollout(self, problem: TrajectoryTreeProblem, controls: torch.Tensor) -> torch.Tensor:
        """Open-loop states ``[S, n]`` of ``controls [S, m]`` from the roots of ``problem``."""
        controls = torch.as_tensor(controls, dtype=problem.dtype, device=problem.device)
        xs, _ = self._forward(problem.x0, controls, None, None, torch.zeros(1, dtype=problem.dtype, device=problem.device),
                              list(problem.layer_offsets), problem.parent_aug)
        return xs[0, problem.num_trees :]

    # ------------------------------------------------------------------ passes
    def _forward(
        self,
        x0: torch.Tensor,
        controls: torch.Tensor,
        gains: torch.Tensor | None,
        parent_old: torch.Tensor | None,
        alphas: torch.Tensor,
        offsets: list[int],
        parent_aug: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Roll out ``len(alphas)`` candidates ``u = u_old - alpha k - K (x_parent - x_parent_old)``.

        Returns ``states [nA, B+S, n]`` (rows ``:B`` are the roots) and ``controls [nA, S, m]``.
        """
        n_alpha = alphas.shape[0]
        n_trees = x0.shape[0]
        xs = x0.new_empty(n_alpha, n_trees + controls.shape[-2], x0.shape[-1])
        xs[:, :n_trees] = x0
        if gains is None or parent_old is None:
            base = controls if controls.ndim == 3 else controls.expand(n_alpha, *controls.shape)
            base = base.contiguous()
            k_x = torch.empty(0, dtype=x0.dtype, device=x0.device)
            parent_old = torch.empty(0, dtype=x0.dtype, device=x0.device)
            closed = False
        else:
            nx = x0.shape[-1]
            base = controls[None] - alphas[:, None, None] * gains[None, :, :, nx]
            k_x = gains[:, :, :nx].contiguous()
            closed = True
        us = base.clone()
        dyn = self.dynamics
        if isinstance(dyn, KinematicBicycle):
            _rollout(xs, us, base, k_x, parent_old, offsets, parent_aug, n_trees, closed, 0,
                     float(dyn.dt_s), 1.0 / dyn.wheelbase_m, _EMPTY, _EMPTY,
                     torch.tensor([0.0, 0.5 * math.pi], dtype=x0.dtype, device=x0.device),
                     dyn.steer_limit_rad, dyn.speed_floor_mps)
        elif isinstance(dyn, LinearDynamics):
            a_t = dyn.a_matrix.to(dtype=x0.dtype, device=x0.device).T.contiguous()
            b_t = dyn.b_matrix.to(dtype=x0.dtype, device=x0.device).T.contiguous()
            _rollout(xs, us, base, k_x, parent_old, offsets, parent_aug, n_trees, closed, 1, 0.0, 0.0, a_t, b_t, _EMPTY,
                     math.inf, -math.inf)
        else:
            for i in range(len(offsets) - 1):
                lo, hi = offsets[i], offsets[i + 1]
                xp = xs.index_select(1, parent_aug[lo:hi])
                if closed:
                    us[:, lo:hi] = base[:, lo:hi] - (k_x[lo:hi] * (xp - parent_old[lo:hi]).unsqueeze(-2)).sum(-1)
                xs[:, n_trees + lo : n_trees + hi] = dyn.step(xp, us[:, lo:hi])
        return xs, us

    @staticmethod
    def _backward(
        f_aug: torch.Tensor,
        m_state: torch.Tensor,
        m_control: torch.Tensor,
        n_trees: int,
        offsets: list[int],
        parent_aug: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Returns gains ``G [S, m, n+1]`` (``du = -G [dx; alpha]``), ``Q_uu [S, m, m]`` and PD flags ``[S]``."""
        gains, quu = _riccati(f_aug, f_aug.transpose(1, 2).contiguous(), m_state, m_control, n_trees, offsets, parent_aug)
        if quu.shape[-1] == 2:
            det = quu[:, 0, 0] * quu[:, 1, 1] - quu[:, 0, 1] * quu[:, 1, 0]
            pd = (quu[:, 0, 0] > 0) & (det > 0)
        else:
            pd = torch.linalg.cholesky_ex(quu).info == 0
        return gains, quu, pd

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

    def _solve_numpy(
        self,
        problem: TrajectoryTreeProblem,
        targets: CostTargets,
        x0: torch.Tensor,
        cands: torch.Tensor,
        bad: torch.Tensor,
        t_start: float,
    ) -> ILQRResult:
        """:meth:`solve` through :class:`_NumpyTreeKernel` (same algorithm, numpy float64 arrays)."""
        t_prep = time.perf_counter()
        dyn = self.dynamics
        kernel = _NumpyTreeKernel(problem, dyn.dt_s, dyn.wheelbase_m, dyn.steer_limit_rad, dyn.speed_floor_mps,
                                  compiled=self.config.solver.compiled)
        with np.errstate(all="ignore"):
            out = kernel.solve(NumpyMindCost(self.cost, compiled=self.config.solver.compiled), NumpyCostTargets.from_targets(targets), x0.numpy(),
                               cands.numpy(), bad.numpy(), self.config.solver)
        t_setup, t_deriv, t_back, t_fwd, t_ls = out.times
        return self._finalize(
            problem, targets, torch.from_numpy(out.states), torch.from_numpy(out.controls),
            torch.from_numpy(out.cost), torch.from_numpy(out.initial_cost), torch.from_numpy(out.iterations),
            torch.from_numpy(out.converged), torch.from_numpy(out.bad), out.n_iter, t_start,
            (t_prep - t_start) + t_setup, t_deriv, t_back, t_fwd, t_ls,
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
        cfg = self.config.solver
        sync = problem.device.type == "cuda"
        if sync:
            torch.cuda.synchronize(problem.device)
        t_start = time.perf_counter()
        if abs(problem.dt_s - self.dynamics.dt_s) > 1e-9:
            raise ValueError(f"problem dt_s={problem.dt_s} differs from planner dynamics.dt_s={self.dynamics.dt_s}")
        n_trees, n_steps = problem.num_trees, problem.num_steps
        nx, nu = self.dynamics.state_dim, self.dynamics.control_dim
        if problem.x0.shape[-1] != nx:
            raise ValueError(f"problem x0 has state dim {problem.x0.shape[-1]}, dynamics expects {nx}")
        dtype, dev = problem.dtype, problem.device
        tree = problem.step_tree
        targets: CostTargets = self.cost.prepare(problem)
        bad = self._invalid_inputs(problem)
        x0 = torch.where(bad[:, None], torch.zeros_like(problem.x0), problem.x0)
        parent_aug = problem.parent_aug
        offsets = list(problem.layer_offsets)

        zeros = torch.zeros(n_steps, nu, dtype=dtype, device=dev)
        if isinstance(self.dynamics, KinematicBicycle):
            zeros[:, U.STEER_RATE] = cfg.seed_steer_rate  # default start: symmetry-breaking steer rate
        if initial_controls is not None:
            guess = torch.as_tensor(initial_controls, dtype=dtype, device=dev)
            if guess.shape != (n_steps, nu):
                raise ValueError(f"initial_controls must be [{n_steps}, {nu}], got {tuple(guess.shape)}")
        elif warm_start is not None:
            guess = warm_start.initial_controls(problem)
        else:
            guess = None
        # candidates: the given guess and zero controls; each tree starts from its cheaper rollout
        cands = zeros[None] if guess is None else torch.stack((torch.nan_to_num(guess, nan=0.0, posinf=0.0, neginf=0.0), zeros))
        if self._numpy_backend(problem):
            return self._solve_numpy(problem, targets, x0, cands, bad, t_start)
        xs, _ = self._forward(x0, cands, None, None, torch.zeros(cands.shape[0], dtype=dtype, device=dev), offsets, parent_aug)
        cand_cost = self._tree_sum(self.cost.value(targets, xs[:, n_trees:], cands), tree, n_trees)
        cand_cost = torch.where(torch.isfinite(cand_cost), cand_cost, torch.full_like(cand_cost, math.inf))
        cost, pick = cand_cost.min(0)
        step_idx = torch.arange(n_steps, device=dev)
        u = cands[pick[tree], step_idx]
        x = torch.cat((xs[0, :n_trees], xs[pick[tree], n_trees + step_idx]), dim=0)
        initial_cost = cost.clone()
        bad |= ~torch.isfinite(cost)
        cost = torch.where(bad, torch.zeros_like(cost), cost)

        alphas = torch.tensor(cfg.line_search_steps, dtype=dtype, device=dev)
        mu = torch.full((n_trees,), cfg.reg_init, dtype=dtype, device=dev)
        mu_bump = cfg.reg_init if cfg.reg_init > 0 else 1e-6
        active = ~bad
        converged = torch.zeros(n_trees, dtype=torch.bool, device=dev)
        iterations = torch.zeros(n_trees, dtype=torch.int64, device=dev)
        eye_u = torch.eye(nu, dtype=dtype, device=dev)
        f_aug = torch.zeros(n_steps, nx + 1, nx + 1 + nu, dtype=dtype, device=dev)
        f_aug[:, nx, nx] = 1.0
        m_state = torch.zeros(n_steps, nx + 1, nx + 1, dtype=dtype, device=dev)
        m_control = torch.zeros(n_steps, nx + 1 + nu, nx + 1 + nu, dtype=dtype, device=dev)
        t_deriv = t_back = t_fwd = t_ls = 0.0
        n_iter = 0
        if sync:
            torch.cuda.synchronize(dev)
        t_setup = time.perf_counter() - t_start

        for _ in range(cfg.max_iterations):
            if not bool(active.any()):
                break
            n_iter += 1
            t0 = time.perf_counter()
            d = self.cost.derivatives(targets, x[n_trees:], u)
            x_par = x[parent_aug]
            a_mat, b_mat = self.dynamics.jacobians(x_par, u)
            f_aug[:, :nx, :nx] = a_mat
            f_aug[:, :nx, nx + 1 :] = b_mat
            m_state[:, :nx, :nx] = d.lxx
            m_state[:, :nx, nx] = d.lx
            m_state[:, nx, :nx] = d.lx
            m_control[:, nx + 1 :, nx + 1 :] = torch.addcmul(d.luu, mu[tree][:, None, None], eye_u)
            m_control[:, nx + 1 :, nx] = d.lu
            m_control[:, nx, nx + 1 :] = d.lu
            t1 = time.perf_counter()
            gains, quu, pd = self._backward(f_aug, m_state, m_control, n_trees, offsets, parent_aug)
            t2 = time.perf_counter()
            tree_pd = ~self._tree_any(~pd | ~torch.isfinite(gains).flatten(1).all(-1), tree, n_trees)
            gains = torch.where(tree_pd[tree][:, None, None], gains, torch.zeros_like(gains))
            # predicted decrease of a step alpha: alpha k'Q_uu k - alpha^2/2 k'Q_uu k (k = -G[:, :, n])
            k_vec = gains[:, :, nx]
            kqk = self._tree_sum((k_vec * (quu @ k_vec[..., None]).squeeze(-1)).sum(-1), tree, n_trees)
            predicted = (alphas - 0.5 * alphas * alphas)[:, None] * kqk  # [nA, B], >= 0
            small_pred = tree_pd & (predicted[0] <= cfg.rel_tolerance * cost.abs().clamp_min(1e-12))
            if not bool((active & ~small_pred).any()):  # every active tree is at a stationary point
                converged |= active
                iterations += active.to(torch.int64)
                t_deriv += t1 - t0
                t_back += t2 - t1
                break
            searching = active & tree_pd & ~small_pred
            n_alpha = alphas.shape[0]
            groups = [slice(0, n_alpha)] if cfg.line_search == "parallel" else [slice(i, i + 1) for i in range(n_alpha)]
            best_cost = torch.full_like(cost, math.inf)
            u_new, x_new = u, x[n_trees:]
            t_f = 0.0
            for group in groups:  # backtracking: one step size per rollout until every searching tree passed
                ta = time.perf_counter()
                xs_new, us_new = self._forward(x0, u, gains, x_par, alphas[group], offsets, parent_aug)
                t_f += time.perf_counter() - ta
                cost_new = self._tree_sum(self.cost.value(targets, xs_new[:, n_trees:], us_new), tree, n_trees)
                cost_new = torch.where(torch.isfinite(cost_new), cost_new, torch.full_like(cost_new, math.inf))
                decrease = cost[None] - cost_new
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
            t3 = t2 + t_f
            # a tree at a stationary point (small_pred) stops where it is, as in the all-trees break above,
            # so a tree's iterates never depend on how long the other trees of the batch keep iterating
            accept = active & tree_pd & ~small_pred & torch.isfinite(best_cost)
            step_accept = accept[tree]
            u = torch.where(step_accept[:, None], u_new, u)
            x_steps = torch.where(step_accept[:, None], x_new, x[n_trees:])
            x = torch.cat((x[:n_trees], x_steps), dim=0)
            rel = (cost - best_cost) / cost.abs().clamp_min(1e-12)
            cost = torch.where(accept, best_cost, cost)
            mu = torch.where(accept, mu / cfg.reg_factor, torch.maximum(mu * cfg.reg_factor, torch.full_like(mu, mu_bump)))
            mu = torch.where(mu < cfg.reg_min, torch.zeros_like(mu), mu)
            iterations += active.to(torch.int64)
            done = active & ((accept & (rel < cfg.rel_tolerance)) | small_pred)
            stalled = active & ~accept & (mu > cfg.reg_max)
            converged |= done
            active = active & ~done & ~stalled
            t4 = time.perf_counter()
            t_deriv += t1 - t0
            t_back += t2 - t1
            t_fwd += t3 - t2
            t_ls += t4 - t3

        return self._finalize(problem, targets, x[n_trees:], u, cost, initial_cost, iterations, converged, bad,
                              n_iter, t_start, t_setup, t_deriv, t_back, t_fwd, t_ls)

    def _effective_controls(
        self, problem: TrajectoryTreeProblem, targets: CostTargets, states: torch.Tensor, controls: torch.Tensor,
        cost: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Steer rates of steps whose steering hit the hard limit replaced by the applied ones
        ``(steer' - steer) / dt`` (what the vehicle should execute); those trees' costs recomputed."""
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
        new_cost = self._tree_sum(self.cost.value(targets, states, controls), problem.step_tree, n_trees)
        changed = self._tree_any(hit, problem.step_tree, n_trees)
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
        t_setup: float,
        t_deriv: float,
        t_back: float,
        t_fwd: float,
        t_ls: float,
    ) -> ILQRResult:
        """Sanity check, braking fallback of rejected trees, timings -> :class:`ILQRResult`."""
        tree, n_trees, dev = problem.step_tree, problem.num_trees, problem.device
        sync = dev.type == "cuda"
        t5 = time.perf_counter()
        states, controls, cost = self._effective_controls(problem, targets, states, controls, cost)
        fallback = bad | self._unsane(problem, states, controls) | ~torch.isfinite(cost)
        if bool(fallback.any()):
            brake_x, brake_u = self.braking_plan(problem)
            step_fb = fallback[tree][:, None]
            states = torch.where(step_fb, brake_x, states)
            controls = torch.where(step_fb, brake_u, controls)
            fb_cost = self._tree_sum(self.cost.value(targets, brake_x, brake_u), tree, n_trees)
            cost = torch.where(fallback, torch.nan_to_num(fb_cost, nan=math.inf), cost)
            converged = converged & ~fallback
            log.warning("tree iLQR: %d of %d trees fell back to the braking plan", int(fallback.sum()), n_trees)
        if sync:
            torch.cuda.synchronize(dev)
        t_end = time.perf_counter()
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
        )
