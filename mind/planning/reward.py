"""Reward of a trajectory tree and policy selection (paper §V eq. Q(tau), §VI-C).

Per step ``s`` with state ``x_s`` and control ``u_s``::

    R_s = lambda_p(w_s) * (lambda_safe F_safe + lambda_eff F_eff + lambda_comf F_comf)

- ``F_safe = -sum_agents relu(1 - D_a / D_safe)^2`` with ``D_a = min_c D(p_c; N_a')`` the Mahalanobis
  distance of the ego footprint's closest circle ``p_c`` to agent ``a``'s footprint-inflated Gaussian
  (the same circles and Gaussians as the collision cost, :mod:`mind.planning.costs`), so each agent
  counts once whichever part of the ego box comes near it;
- ``F_eff = -|v - v_target|``;
- ``F_comf = -(c_acc a^2 + c_jerk jerk^2 + c_steer_rate steer_rate^2 + c_lat (v^2 tan(steer)/L)^2)``;
- ``lambda_p(w) = w ** prob_exponent`` with ``w`` the step's scenario probability (1 = plain
  expectation over scenarios, 0 = every scenario counts fully).

``Q(tau) = sum_s R_s`` per tree; the executed policy is the argmax over trees whose solve did not
fall back to braking (if all fell back, the first tree's braking plan is executed).

**Policy prior** (``policy_log_prior`` ``kappa >= 0``; 0 = the paper's selection): the step
probabilities above are conditioned on each policy, so ``Q`` alone never compares how likely the
policies themselves are, and a policy whose scenario has the other agents behave favourably wins
however unlikely the network finds it. With ``kappa > 0`` the argmax is over
``Q(tau_i) + kappa * log p_i``, ``p_i`` the probability of policy ``i``'s root child in the scenario
tree (a log prior on the policy: MAP rather than best-case selection).

**Risk-aware evaluation** (MARC's CVaR; ``cvar_alpha < 1``): each leaf of a trajectory tree is one
scenario, with the probability of its segment and the reward of its root-to-leaf path
``sum_s (lambda_safe F_safe + lambda_eff F_eff + lambda_comf F_comf)`` (no ``lambda_p``: the
probabilities weight the scenarios instead); ``Q(tau)`` is the mean reward of the worst
``cvar_alpha`` of the probability mass (conditional value at risk). ``cvar_alpha = 1`` is the
plain expectation over scenarios, the same as ``prob_exponent = 1`` above.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import torch

from mind.core.state import S, U
from mind.planning.costs.torch_cost import CostTargets
from mind.planning.ilqr import ILQRConfig, ILQRResult, TreeILQR, WarmStart
from mind.planning.ilqr.reduce import tree_sum
from mind.planning.trajectory_tree import TrajectoryTreeProblem
from mind.utils.validate import check_numeric_fields

log = logging.getLogger(__name__)

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parents[2] / "conf" / "planner" / "optim" / "ilqr.yaml"


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (module docstring).

    ``lambda_safe`` 10: a near-contact step (``F_safe`` -1 per agent) outweighs 2 m/s of lost speed
    (``F_eff`` -0.5 per m/s) tenfold. ``cvar_alpha`` in ``(0, 1]``: the tail mass of the risk-aware
    evaluation (module docstring; 1 = the ``lambda_p``-weighted sum). ``policy_log_prior``: the
    weight ``kappa`` of the policies' log probability in the selection (module docstring; 0 = none).
    """

    lambda_safe: float = 10.0
    lambda_eff: float = 0.5
    lambda_comf: float = 0.1
    prob_exponent: float = 1.0
    safe_mahalanobis: float = 3.0
    comfort_accel: float = 1.0
    comfort_jerk: float = 0.1
    comfort_steer_rate: float = 1.0
    comfort_lateral_accel: float = 0.2
    cvar_alpha: float = 1.0
    policy_log_prior: float = 0.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner reward")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"planner reward.{f.name} must be a finite number >= 0, got {value!r}")
        if self.safe_mahalanobis <= 0:
            raise ValueError(f"planner reward.safe_mahalanobis must be > 0, got {self.safe_mahalanobis}")
        if not 0.0 < self.cvar_alpha <= 1.0:
            raise ValueError(f"planner reward.cvar_alpha must be in (0, 1], got {self.cvar_alpha}")


@dataclass(frozen=True)
class ContingencyPlannerConfig:
    """The whole trajectory optimiser: ``conf/planner/optim/ilqr.yaml``."""

    ilqr: ILQRConfig = field(default_factory=ILQRConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.ilqr, ILQRConfig):
            raise TypeError(f"planner optim.ilqr must be an ILQRConfig node, got {type(self.ilqr).__name__}")
        if not isinstance(self.reward, RewardConfig):
            raise TypeError(f"planner optim.reward must be a RewardConfig node, got {type(self.reward).__name__}")


def load_planner_config(path: str | Path = DEFAULT_CONFIG_PATH, overrides: Sequence[str] = ()) -> ContingencyPlannerConfig:
    """Compose ``ilqr.yaml`` (plus overrides such as ``ilqr.costs.collision=50``) and instantiate it.

    Raises:
        FileNotFoundError: the file is missing.
        ValueError: an unknown key or a bad value (the message names the file and the key).
    """
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    from mind.utils.config_schema import compose_file

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"planner config {path} not found")
    node = compose_file(path, overrides)  # its defaults list brings the dataclass defaults
    try:
        cfg = instantiate(node)
    except InstantiationException as err:
        raise ValueError(f"{path}: {err}") from err
    if not isinstance(cfg, ContingencyPlannerConfig):
        raise ValueError(f"{path}: _target_ must build a ContingencyPlannerConfig, got {type(cfg).__name__}")
    return cfg


@dataclass(frozen=True)
class RewardTerms:
    """Per-tree reward ``[B]`` and its probability-weighted parts (``total = safe + eff + comf``)."""

    total: torch.Tensor
    safe: torch.Tensor
    efficiency: torch.Tensor
    comfort: torch.Tensor


def tree_rewards(
    problem: TrajectoryTreeProblem,
    states: torch.Tensor,
    controls: torch.Tensor,
    reward: RewardConfig,
    solver: TreeILQR,
    targets: CostTargets | None = None,
) -> RewardTerms:
    """``Q(tau)`` of every tree for ``states [S, 6]``, ``controls [S, 2]``; ``targets``: the problem's
    ``solver.cost.prepare(problem)`` when the solve already made it."""
    targets = solver.cost.prepare(problem) if targets is None else targets
    centres = solver.cost.circle_centres(states)  # [S, C, 2]
    diff = centres[:, :, None, :] - targets.agent_mean[:, None]  # [S, C, A, 2]
    q = (diff * (targets.agent_prec[:, None] @ diff[..., None]).squeeze(-1)).sum(-1)
    dist = torch.sqrt(q + solver.config.costs.distance_eps).amin(1)  # closest circle [S, A]
    f_safe = -((torch.relu(1.0 - dist / reward.safe_mahalanobis) ** 2) * targets.agent_active).sum(-1)
    v = states[:, S.V]
    f_eff = -(v - targets.target_speed).abs()
    lat = v * v * torch.tan(states[:, S.STEER]) / solver.config.dynamics.wheelbase_m
    f_comf = -(
        reward.comfort_accel * states[:, S.ACC] ** 2
        + reward.comfort_jerk * controls[:, U.JERK] ** 2
        + reward.comfort_steer_rate * controls[:, U.STEER_RATE] ** 2
        + reward.comfort_lateral_accel * lat * lat
    )
    steps = [lam * f for lam, f in ((reward.lambda_safe, f_safe), (reward.lambda_eff, f_eff), (reward.lambda_comf, f_comf))]
    n = problem.num_trees
    if reward.cvar_alpha < 1.0:
        weights = scenario_tail_weights(problem, sum(steps), reward.cvar_alpha)  # [S]
    else:
        weights = targets.weight.clamp_min(0.0) ** reward.prob_exponent
    parts = [torch.nan_to_num(tree_sum(weights * f, problem.step_tree, n), nan=-math.inf) for f in steps]
    return RewardTerms(total=parts[0] + parts[1] + parts[2], safe=parts[0], efficiency=parts[1], comfort=parts[2])


def leaf_path_sums(problem: TrajectoryTreeProblem, values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per segment: ``values [S]`` summed over the root-to-segment path ``[N]``, and whether it is a leaf ``[N]``."""
    n_seg = problem.num_segments
    own = torch.zeros(n_seg, dtype=values.dtype, device=values.device).index_add_(0, problem.step_segment, values)
    path = own.clone()
    up = problem.seg_parent.clone()
    while bool((up >= 0).any()):  # one pass per tree level
        has = up >= 0
        path = path + torch.where(has, own[up.clamp_min(0)], torch.zeros_like(own))
        up = torch.where(has, problem.seg_parent[up.clamp_min(0)], up)
    is_parent = torch.zeros(n_seg, dtype=torch.bool, device=values.device)
    is_parent[problem.seg_parent[problem.seg_parent >= 0]] = True
    return path, ~is_parent


def scenario_tail_weights(problem: TrajectoryTreeProblem, step_reward: torch.Tensor, alpha: float) -> torch.Tensor:
    """Step weights ``[S]`` with which ``sum_s w_s R_s`` per tree is the CVaR at ``alpha`` of its
    scenarios' path rewards (module docstring): each leaf gets its share of the worst ``alpha`` of
    the tree's probability mass, divided by ``alpha``, and every step the sum of its descendant
    leaves' weights. Non-finite path rewards count as the worst."""
    path, leaf = leaf_path_sums(problem, torch.nan_to_num(step_reward, nan=-math.inf))
    n_seg, n_tree = problem.num_segments, problem.num_trees
    dtype, dev = step_reward.dtype, step_reward.device
    p = torch.where(leaf, problem.seg_prob.to(dtype).clamp_min(0.0), torch.zeros(n_seg, dtype=dtype, device=dev))
    total = torch.zeros(n_tree, dtype=dtype, device=dev).index_add_(0, problem.seg_tree, p)
    p = p / total.clamp_min(1e-12)[problem.seg_tree]
    key = torch.where(leaf, path, torch.full_like(path, math.inf))
    order = torch.argsort(key, stable=True)
    order = order[torch.argsort(problem.seg_tree[order], stable=True)]  # by tree, worst first within each
    tree_sorted = problem.seg_tree[order]
    mass = (total > 0).to(dtype)  # each tree's leaf mass after the normalisation: 1 (0: none)
    before_tree = torch.cumsum(mass, 0) - mass  # mass of the trees sorted before
    cum = torch.zeros(n_seg, dtype=dtype, device=dev)
    cum[order] = torch.cumsum(p[order], 0) - before_tree[tree_sorted]  # mass up to and including each leaf, in its tree
    seg_w = torch.clamp(torch.clamp(cum, max=alpha) - (cum - p), min=0.0) / alpha  # 0 off the leaves (p = 0)
    # a segment weighs the sum of its descendant leaves: each leaf's weight is added up its ancestors
    acc = seg_w.clone()
    up = problem.seg_parent.clone()
    while bool((up >= 0).any()):
        has = up >= 0
        acc.index_add_(0, up[has], seg_w[has])
        up = torch.where(has, problem.seg_parent[up.clamp_min(0)], up)
    return acc[problem.step_segment]


@dataclass(frozen=True)
class PolicySelection:
    """Outcome of one planning cycle.

    Attributes:
        best_tree: index of the executed policy (tree): the argmax of ``score``.
        first_control: ``[2]`` its first control (jerk m/s³, steer rate rad/s).
        rewards: :class:`RewardTerms` of every tree (as computed; fallbacks not masked).
        score: ``[B]`` what the policies were ranked by: ``rewards.total`` plus the policy prior
            (module docstring), ``-inf`` for trees whose solve fell back.
        problem, result: all trees and their solutions, for inspection.
        solve_ms, reward_ms, total_ms: wall times.
    """

    best_tree: int
    first_control: torch.Tensor
    rewards: RewardTerms
    score: torch.Tensor
    problem: TrajectoryTreeProblem
    result: ILQRResult
    solve_ms: float
    reward_ms: float
    total_ms: float

    def warm_start(self, shift_steps: int = 1) -> WarmStart:
        """Shifted plans of all trees, to seed the next cycle."""
        return WarmStart.from_result(self.problem, self.result, shift_steps)


class ContingencyPlanner:
    """Solve every policy's trajectory tree in one batched iLQR call and pick the best policy."""

    def __init__(self, config: ContingencyPlannerConfig) -> None:
        self.config = config
        self.solver = TreeILQR(config.ilqr)

    def plan(
        self, problem: TrajectoryTreeProblem, warm_start: WarmStart | None = None,
        policy_prob: torch.Tensor | None = None,
    ) -> PolicySelection:
        """Solve, score and select (module docstring). ``policy_prob``: ``[B]`` probability of each
        policy, read only when ``reward.policy_log_prior > 0`` (then required; at 0 it is ignored)."""
        kappa = self.config.reward.policy_log_prior
        if kappa > 0:
            if policy_prob is None:
                raise ValueError("planner reward.policy_log_prior > 0 needs the policies' probabilities (policy_prob)")
            policy_prob = torch.as_tensor(policy_prob, dtype=torch.float64).reshape(-1)
            if policy_prob.shape[0] != problem.num_trees:
                raise ValueError(f"policy_prob has {policy_prob.shape[0]} entries for {problem.num_trees} policies")
        t0 = time.perf_counter()
        result = self.solver.solve(problem, warm_start=warm_start)
        t1 = time.perf_counter()
        terms = tree_rewards(problem, result.states, result.controls, self.config.reward, self.solver, result.targets)
        score = terms.total
        if kappa > 0:
            prior = kappa * torch.log(policy_prob.to(score.dtype).clamp_min(1e-12))
            score = score + prior.to(score.device)
        score = torch.where(result.fallback, torch.full_like(score, -math.inf), score)
        best = int(torch.argmax(score)) if bool(torch.isfinite(score).any()) else 0
        first = result.first_controls(problem)[best]
        t2 = time.perf_counter()
        return PolicySelection(
            best_tree=best,
            first_control=first,
            rewards=terms,
            score=score,
            problem=problem,
            result=result,
            solve_ms=(t1 - t0) * 1e3,
            reward_ms=(t2 - t1) * 1e3,
            total_ms=(t2 - t0) * 1e3,
        )
