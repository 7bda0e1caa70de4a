"""Planners behind the simulator's :class:`~mind.sim.env.Planner` protocol (paper §V–VII, DESIGN §6).

Every planner here is one :class:`ContingencyTreePlanner`: a *scenario-tree source* (what the
world may do, with the ego's decision in every scenario) feeding the same contingency planner
(batched tree iLQR + reward selection, :class:`mind.planning.reward.ContingencyPlanner`):

========== ============================================ ===============================
planner    scenario-tree source                          config
========== ============================================ ===============================
``aime``   AIME tree of the scene network (MIND)         ``conf/planner/aime.yaml``
``nn_cp``  single-shot tree of the same network          ``conf/planner/nn_cp.yaml``
``ss``     same as ``nn_cp`` (Table II naming)           ``conf/planner/ss.yaml``
``bf_srch`` brute-force tree of the same network (slow)  ``conf/planner/bf_srch.yaml``
``mb_cp``  model-based lane-following hypotheses (MARC) ``conf/planner/mb_cp.yaml``
========== ============================================ ===============================

One planning cycle (:meth:`ContingencyTreePlanner.plan`):

1. **tree building**: the source builds a :class:`~mind.tree.ScenarioTree` in the root scene
   frame (the ego's pose at the planning time), horizon ``bridge.horizon_steps`` = 50 steps of
   0.1 s (5 s). Each child of the root is one *policy*.
2. **trajectory-tree optimisation**: :func:`tree_to_problem` turns the whole tree into one batch
   of trajectory trees, one per policy (a segment per tree node: parent, steps, probability
   conditioned on the policy, the node's ego Gaussian per step as the decision target, the
   agents' Gaussians and footprints per step, the route polyline and target speed), solved
   together in ONE batched iLQR call, warm-started from the previous cycle's plan.
3. **selection**: reward ``Q(tau)`` of every policy, argmax (fallback trees ranked last), first
   control of the winner.

Time resolution: the tree is predicted at 10 Hz, while the iLQR runs at ``optim.ilqr.dynamics.dt_s``
(0.2 s upstream, 25 steps over 5 s). Plan step ``j`` (ending at ``j * dt_plan``) takes the node's
Gaussians at tree step ``j * r`` (``r = dt_plan / 0.1``), i.e. the Gaussians are *subsampled*, not
averaged. A node's plan steps end at ``ceil(t_end / r)`` (at least one step after its parent's end,
so a one-step node keeps one plan step); AIME checks its branching times every 2 steps, so at
``r = 2`` the branch points are exact.

Warm start: the planner keeps an explicit :class:`PlannerMemory` (no other state between cycles):
the controls of the executed policy along its most probable path, which the next cycle shifts by
the elapsed time (linear interpolation between plan steps) and offers to the iLQR as an initial
guess for every policy (the solver keeps, per tree, the cheaper of that guess and zero controls).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
import torch

from mind.core.geometry import Route, from_frame, rotate_covs, state_from_frame, state_to_frame, to_frame
from mind.core.interfaces import Observation, PlanOutput, PlanOverlay, StageTiming
from mind.core.state import S
from mind.data.features import FeatureConfig, MapTokens, build_map_tokens
from mind.planning.ilqr import WarmStart
from mind.planning.reward import ContingencyPlanner, ContingencyPlannerConfig, PolicySelection
from mind.planning.sanitize import agents_in_contact, clip_control, sanitize_observation
from mind.planning.trajectory_tree import TrajectoryTreeProblem
from mind.tree.builder import Predictor, build_tree
from mind.tree.config import TreeConfig
from mind.tree.observation import root_observation_from_scenario
from mind.tree.scenario_tree import ROOT, ScenarioTree
from mind.types import DT_S, MAX_JERK_MPS3, MAX_STEER_RATE_RADPS, box_sizes

logger = logging.getLogger(__name__)

#: Stage names of :attr:`PlanOutput.timings` (benchmarks and metrics read them).
STAGE_TREE = "tree_building"
STAGE_OPTIM = "trajectory_tree_optimisation"
STAGE_SELECT = "selection"
STAGES = (STAGE_TREE, STAGE_OPTIM, STAGE_SELECT)


# ------------------------------------------------------------------------------------------------
# settings and memory
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BridgeConfig:
    """How a scenario tree becomes a batch of trajectory-tree problems (``planner.bridge``).

    Attributes:
        horizon_steps: tree steps (0.1 s) planned over; 50 = 5 s.
        max_agents: most agents handed to the iLQR (the nearest to the ego-decision means).
        agent_radius_m: agents whose predicted means never come closer than this to the
            ego-decision means (over all steps of all scenarios) are left out of the problem.
        route_behind_m / route_ahead_m: part of the route polyline around the ego given to the
            iLQR (metres behind / ahead of the ego's projection).
        route_points: the route part is resampled to this many points.
        cov_floor_m2: added to the diagonal of every Gaussian (keeps precisions finite).
        warm_start: seed the iLQR with the previous cycle's plan.
        overlay: return drawing data (:class:`~mind.sim.env.PlanOverlay`) with each plan.
        overlay_ellipse_every_steps: plan steps between drawn 2-sigma ellipses.
        device: torch device of the iLQR problem.
        max_jerk_mps3 / max_steer_rate_radps: actuation bounds of the returned control (the
            closed-loop task sets them to its simulator's); a plan outside them is clipped and flagged.
    """

    horizon_steps: int = 50
    max_agents: int = 24
    agent_radius_m: float = 40.0
    route_behind_m: float = 10.0
    route_ahead_m: float = 120.0
    route_points: int = 48
    cov_floor_m2: float = 1e-4
    warm_start: bool = True
    overlay: bool = True
    overlay_ellipse_every_steps: int = 5
    device: str = "cpu"
    max_jerk_mps3: float = MAX_JERK_MPS3
    max_steer_rate_radps: float = MAX_STEER_RATE_RADPS

    def __post_init__(self) -> None:
        for key in ("horizon_steps", "max_agents", "route_points", "overlay_ellipse_every_steps"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < (0 if key == "max_agents" else 1):
                raise ValueError(f"planner bridge.{key} must be an integer >= {0 if key == 'max_agents' else 1}, got {value!r}")
        if self.route_points < 2:
            raise ValueError(f"planner bridge.route_points must be >= 2, got {self.route_points}")
        for key in ("agent_radius_m", "route_behind_m", "route_ahead_m", "cov_floor_m2"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"planner bridge.{key} must be a finite number >= 0, got {value!r}")
        if self.route_ahead_m <= 0:
            raise ValueError(f"planner bridge.route_ahead_m must be > 0, got {self.route_ahead_m}")
        for key in ("max_jerk_mps3", "max_steer_rate_radps"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"planner bridge.{key} must be a finite number > 0, got {value!r}")
        for key in ("warm_start", "overlay"):
            if not isinstance(getattr(self, key), bool):
                raise ValueError(f"planner bridge.{key} must be a bool, got {getattr(self, key)!r}")
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError) as err:
            raise ValueError(f"planner bridge.device={self.device!r} is not a torch device: {err}") from err


@dataclass(frozen=True)
class PlannerMemory:
    """Everything a planner carries from one cycle to the next.

    Attributes:
        map_key: identity of the map the cached tokens belong to (``None``: nothing cached).
        map_tokens: cached map tokens of that map (network planners).
        lane_paths: cached lane paths of that map (:class:`mind.planning.model_based.LanePaths`, MB+CP).
        warm_controls: float64 ``[T, 2]`` controls of the executed policy along its most probable
            path at the plan step, or ``None``.
        warm_time_s: scenario time at which ``warm_controls`` start.
        cycles: planning cycles so far.
    """

    map_key: int | None = None
    map_tokens: MapTokens | None = None
    lane_paths: Any = None
    warm_controls: np.ndarray | None = None
    warm_time_s: float = math.nan
    cycles: int = 0


@dataclass(frozen=True)
class PlanContext:
    """What a tree source gets besides the observation.

    Attributes:
        route_xy: float64 ``[P, 2]`` the ego route polyline, map frame.
        horizon_steps: tree horizon (0.1 s steps).
        memory: the planner's memory (sources may read / update the cached map part).
    """

    route_xy: np.ndarray
    horizon_steps: int
    memory: PlannerMemory


class TreeSource(Protocol):
    """Builds the scenario tree of one cycle (root scene frame = ego pose at the planning time)."""

    name: str

    def __call__(self, obs: Observation, ctx: PlanContext) -> tuple[ScenarioTree, PlannerMemory]: ...


def tree_is_finite(tree: ScenarioTree) -> bool:
    """Whether every real agent's predicted Gaussian on every real step, and every node
    probability, is finite (padding entries are not looked at)."""
    if not np.all(np.isfinite(tree.prob)):
        return False
    real = tree.span_mask[:, None, :] & tree.agent_mask[None, :, None]  # [N, A, S]
    return bool(np.isfinite(tree.means[real]).all() and np.isfinite(tree.covs[real]).all())


def route_window(route: Route, xy: np.ndarray, behind_m: float, ahead_m: float, num_points: int) -> np.ndarray:
    """The route part ``[xy's projection - behind_m, + ahead_m]`` resampled to ``num_points`` points
    (continued straight past either end). Map frame, float64 ``[num_points, 2]``."""
    s0, _ = route.project(np.asarray(xy, dtype=np.float64)[None])
    s = float(s0[0]) + np.linspace(-behind_m, ahead_m, num_points)
    arc, pts = route.arc_length, route.points
    out = np.stack([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])], -1)
    d_end = (pts[-1] - pts[-2]) / max(float(np.linalg.norm(pts[-1] - pts[-2])), 1e-12)
    d_start = (pts[1] - pts[0]) / max(float(np.linalg.norm(pts[1] - pts[0])), 1e-12)
    out += np.maximum(s - arc[-1], 0.0)[:, None] * d_end
    out -= np.maximum(arc[0] - s, 0.0)[:, None] * d_start
    return out


# ------------------------------------------------------------------------------------------------
# the bridge: scenario tree -> trajectory-tree problems
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PolicyProblems:
    """The batch of trajectory trees of one scenario tree (one tree per policy).

    Attributes:
        problem: the :class:`TrajectoryTreeProblem` (``B`` policies, ``N`` segments, ``R`` rows).
        policy_nodes: int64 ``[B]`` scenario-tree node that starts each policy.
        segment_node: int64 ``[N]`` scenario-tree node of each segment.
        agent_columns: int64 ``[A']`` scenario-tree agent columns given to the iLQR.
        row_segment: int64 ``[R]`` segment of each segment-major input row.
        row_tree_step: int64 ``[R]`` absolute tree step (0.1 s) each row's Gaussians come from.
        plan_ratio: tree steps per plan step.
    """

    problem: TrajectoryTreeProblem
    policy_nodes: np.ndarray
    segment_node: np.ndarray
    agent_columns: np.ndarray
    row_segment: np.ndarray
    row_tree_step: np.ndarray
    plan_ratio: int


def plan_ratio(plan_dt_s: float, tree_dt_s: float) -> int:
    """Tree steps per plan step; the plan step must be a multiple of the tree step."""
    ratio = plan_dt_s / tree_dt_s
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ValueError(
            f"planner optim.ilqr.dynamics.dt_s={plan_dt_s} must be a positive multiple of the tree step {tree_dt_s} s"
        )
    return int(round(ratio))


MOVING_SPEED_MPS = 0.5  # slower predicted motion keeps the agent's current heading


def _predicted_headings(tree: ScenarioTree, node_r: np.ndarray, cols: np.ndarray, offset: np.ndarray,
                        t_end: np.ndarray) -> np.ndarray:
    """Box heading ``[R, C]`` of agents ``cols`` at the sampled tree steps: the direction of the
    predicted mean motion around the step (central difference inside the node), the agent's
    current heading where it moves slower than :data:`MOVING_SPEED_MPS`."""
    span = np.maximum(t_end[node_r] - tree.t_start[node_r], 1)
    prev = np.maximum(offset - 1, 0)
    nxt = np.minimum(offset + 1, span - 1)
    d = tree.means[node_r[:, None], cols[None, :], nxt[:, None]] - tree.means[node_r[:, None], cols[None, :], prev[:, None]]
    dt = np.maximum(nxt - prev, 1)[:, None] * tree.dt_s
    moving = np.linalg.norm(d, axis=-1) > MOVING_SPEED_MPS * dt
    current = np.broadcast_to(tree.root_pose[cols, 2][None], moving.shape)
    return np.where(moving, np.arctan2(d[..., 1], d[..., 0]), current).astype(np.float64)


def tree_to_problem(
    tree: ScenarioTree,
    x0: np.ndarray,
    route_xy: np.ndarray,
    target_speed_mps: float,
    agent_sizes: np.ndarray,
    plan_dt_s: float,
    cfg: BridgeConfig,
    dtype: torch.dtype = torch.float64,
) -> tuple[PolicyProblems, ScenarioTree]:
    """Turn every policy's sub-tree into one trajectory tree, all in one problem (module docstring).

    Args:
        tree: the scenario tree (root scene frame; column 0 = ego); must have at least one policy.
        x0: float ``[6]`` ego state in the root scene frame.
        route_xy: float ``[P, 2]`` reference route, root scene frame.
        target_speed_mps: ego target speed.
        agent_sizes: float ``[A, 2]`` (length, width) per tree agent column.
        plan_dt_s: iLQR step (s).
        cfg: :class:`BridgeConfig`.
    Returns:
        :class:`PolicyProblems` and the tree cut to the horizon (node indices refer to it).
    Raises:
        ValueError: the tree has no policy, or the plan step is not a multiple of the tree step.
    """
    r = plan_ratio(plan_dt_s, tree.dt_s)
    horizon = min(cfg.horizon_steps, tree.horizon_steps)
    keep = tree.t_start < horizon
    keep[ROOT] = True
    if not np.all(keep):  # children start where parents end: the kept set is closed under parents
        tree = tree.select(keep)
    n = tree.num_nodes
    if n < 2:
        raise ValueError("tree_to_problem: the scenario tree has no policy (the root has no child)")
    t_end = np.minimum(tree.t_end, horizon)
    # plan-step end of every node: ceil(t_end / r), strictly after its parent's (loop over depths)
    p_end = np.zeros(n, dtype=np.int64)
    raw = -(-t_end // r)
    for d in range(1, tree.max_depth + 1):
        at = np.flatnonzero(tree.depth == d)
        p_end[at] = np.maximum(raw[at], p_end[tree.parent[at]] + 1)
    nodes = np.arange(1, n)
    parent_node = tree.parent[nodes]
    seg_parent = np.where(parent_node == ROOT, -1, parent_node - 1)
    num_steps = p_end[nodes] - p_end[parent_node]
    anc = tree.ancestors()
    policy_of = anc[nodes, tree.depth[nodes] - 1]  # the depth-1 ancestor of each node
    prob = np.clip(tree.prob[nodes] / np.maximum(tree.prob[policy_of], 1e-300), 0.0, 1.0)
    # rows (segment-major) and the tree step each one samples
    seg = np.arange(len(nodes))
    row_seg = np.repeat(seg, num_steps)
    first = np.cumsum(num_steps) - num_steps
    local = np.arange(int(num_steps.sum())) - first[row_seg]
    node_r = nodes[row_seg]
    plan_step = p_end[parent_node][row_seg] + local + 1
    tree_step = np.clip(plan_step * r, tree.t_start[node_r] + 1, t_end[node_r])
    offset = tree_step - tree.t_start[node_r] - 1
    eye = np.eye(2) * cfg.cov_floor_m2
    ego_mean = tree.means[node_r, 0, offset].astype(np.float64)
    ego_cov = tree.covs[node_r, 0, offset].astype(np.float64) + eye
    # agents: real columns whose means come within agent_radius_m of the ego-decision means
    cols = np.flatnonzero(tree.agent_mask & (np.arange(tree.num_agents) > 0))
    agent_mean = agent_cov = None
    if len(cols) and cfg.max_agents > 0:
        am = tree.means[node_r[:, None], cols[None, :], offset[:, None]]  # [R, C, 2]
        dist = np.linalg.norm(am - ego_mean[:, None], axis=-1).min(axis=0)  # [C]
        near = dist <= cfg.agent_radius_m
        order = np.argsort(dist[near], kind="stable")[: cfg.max_agents]
        cols = cols[near][order]
        if len(cols):
            agent_mean = tree.means[node_r[:, None], cols[None, :], offset[:, None]].astype(np.float64)
            agent_cov = tree.covs[node_r[:, None], cols[None, :], offset[:, None]].astype(np.float64) + eye
            agent_heading = _predicted_headings(tree, node_r, cols, offset, t_end)
    if agent_mean is None:
        cols = cols[:0]
        agent_heading = None
    n_policy = int((tree.parent == ROOT).sum())
    problem = TrajectoryTreeProblem.from_segments(
        x0=np.tile(np.asarray(x0, dtype=np.float64), (n_policy, 1)),
        parent=seg_parent,
        num_steps=num_steps,
        prob=prob,
        ego_mean=ego_mean,
        ego_cov=ego_cov,
        route=np.asarray(route_xy, dtype=np.float64),
        target_speed=float(target_speed_mps),
        agent_mean=agent_mean,
        agent_cov=agent_cov,
        agent_size=None if agent_mean is None else np.asarray(agent_sizes, dtype=np.float64)[cols],
        agent_heading=agent_heading,
        dt_s=plan_dt_s,
        dtype=dtype,
        device=cfg.device,
    )
    return PolicyProblems(
        problem=problem,
        policy_nodes=tree.policies(),
        segment_node=nodes,
        agent_columns=cols.astype(np.int64),
        row_segment=row_seg,
        row_tree_step=tree_step,
        plan_ratio=r,
    ), tree


def leaf_step_paths(problem: TrajectoryTreeProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Root-to-leaf step paths of every tree (pointer jumping over the step graph).

    Returns:
        ``paths`` int64 ``[L, T]`` step indices (time order, ``-1`` where a path is shorter),
        ``leaf_tree`` int64 ``[L]`` and ``leaf_weight`` float ``[L]`` (the leaf's probability).
    """
    parent = problem.step_parent.cpu().numpy()
    n = problem.num_steps
    has_child = np.zeros(n, dtype=bool)
    has_child[parent[parent >= 0]] = True
    leaves = np.flatnonzero(~has_child)
    t_layers = problem.num_layers
    paths = np.full((len(leaves), t_layers), -1, dtype=np.int64)
    time_of = problem.step_time.cpu().numpy()
    cur = leaves.copy()
    for _ in range(t_layers):  # one hop per time layer, vectorised over leaves
        ok = cur >= 0
        paths[np.flatnonzero(ok), time_of[cur[ok]] - 1] = cur[ok]
        cur = np.where(ok, parent[np.maximum(cur, 0)], -1)
    return paths, problem.step_tree.cpu().numpy()[leaves], problem.step_weight.cpu().numpy()[leaves]


def most_probable_path(problem: TrajectoryTreeProblem, tree_index: int) -> np.ndarray:
    """Step indices ``[T']`` of the most probable root-to-leaf path of one tree."""
    paths, leaf_tree, weight = leaf_step_paths(problem)
    mine = np.flatnonzero(leaf_tree == tree_index)
    best = mine[np.argmax(weight[mine])]
    p = paths[best]
    return p[p >= 0]


# ------------------------------------------------------------------------------------------------
# the planner
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlanDiagnostics:
    """The last cycle in full (for tests, benchmarks and rendering).

    Attributes:
        tree: the scenario tree (horizon-cut); policies: :class:`PolicyProblems`;
        selection: :class:`PolicySelection`; origin: root scene frame in the map frame.
    """

    tree: ScenarioTree
    policies: PolicyProblems
    selection: PolicySelection
    origin: np.ndarray


class ContingencyTreePlanner:
    """Scenario-tree source + batched contingency planning + reward selection (module docstring).

    Args:
        source: a :class:`TreeSource`.
        optim: :class:`~mind.planning.reward.ContingencyPlannerConfig`.
        bridge: :class:`BridgeConfig`.
        name: label in records and logs.
    """

    def __init__(self, source: TreeSource, optim: ContingencyPlannerConfig, bridge: BridgeConfig | None = None,
                 name: str | None = None) -> None:
        if not isinstance(optim, ContingencyPlannerConfig):
            raise TypeError(f"planner optim must be a ContingencyPlannerConfig node, got {type(optim).__name__}")
        self.source = source
        self.optim = optim
        self.bridge = bridge if bridge is not None else BridgeConfig()
        if not isinstance(self.bridge, BridgeConfig):
            raise TypeError(f"planner bridge must be a BridgeConfig node, got {type(self.bridge).__name__}")
        self.name = name or source.name
        self.contingency = ContingencyPlanner(optim)
        self.plan_dt_s = float(optim.ilqr.dynamics.dt_s)
        self.dtype = optim.ilqr.solver.torch_dtype
        self.memory = PlannerMemory()
        self.last: PlanDiagnostics | None = None

    def reset(self) -> None:
        """Forget everything carried between cycles (a new episode)."""
        self.memory = PlannerMemory()
        self.last = None

    # -- warm start --------------------------------------------------------------------------
    def _warm_start(self, time_s: float) -> WarmStart | None:
        mem = self.memory
        if not self.bridge.warm_start or mem.warm_controls is None or not math.isfinite(mem.warm_time_s):
            return None
        shift = (time_s - mem.warm_time_s) / self.plan_dt_s
        ctrl = mem.warm_controls
        if shift < 0 or shift >= len(ctrl):
            return None
        grid = np.arange(len(ctrl), dtype=np.float64)
        q = np.minimum(grid + shift, len(ctrl) - 1)
        shifted = np.stack([np.interp(q, grid, ctrl[:, k]) for k in range(ctrl.shape[1])], -1)
        return WarmStart(controls=torch.as_tensor(shifted[None], dtype=self.dtype))

    # -- one cycle ---------------------------------------------------------------------------
    def plan(self, obs: Observation) -> PlanOutput:
        """One planning cycle (module docstring). Deterministic for a deterministic source.

        Agents with non-finite states are masked or dropped before the source sees them, and a tree
        with non-finite predictions gives the braking fallback (:mod:`mind.planning.sanitize`); both,
        and an agent box already touching the ego, are reported in :attr:`PlanOutput.warnings`. The
        control is clipped to the actuation bounds (``bridge.max_jerk_mps3`` / ``max_steer_rate_radps``).
        """
        t0 = time.perf_counter()
        ego = np.asarray(obs.ego_state, dtype=np.float64)
        if ego.shape != (len(S),) or not np.all(np.isfinite(ego)):
            raise ValueError(f"{self.name}: observation ego_state must be 6 finite numbers, got {obs.ego_state!r}")
        obs, report = sanitize_observation(obs)
        warnings = list(report.messages())
        costs = self.optim.ilqr.costs
        contact = agents_in_contact(obs, costs.ego_length_m, costs.ego_width_m, costs.ego_offset_m)
        if len(contact):
            ids = ", ".join(str(i) for i in obs.scenario.tracks.track_ids[contact[:5]])
            warnings.append(f"{len(contact)} agent box(es) overlap the ego box now ({ids})")
        route_xy = route_window(obs.route, ego[[S.X, S.Y]], self.bridge.route_behind_m, self.bridge.route_ahead_m,
                                self.bridge.route_points)
        ctx = PlanContext(route_xy=route_xy, horizon_steps=self.bridge.horizon_steps, memory=self.memory)
        tree, memory = self.source(obs, ctx)
        t1 = time.perf_counter()
        if not tree_is_finite(tree):
            return self._braking(ego, memory, (*warnings, "non-finite scenario tree: braking fallback"), t0, t1)
        origin = np.asarray(tree.origin, dtype=np.float64)
        x0 = state_to_frame(ego, origin)
        tracks = obs.scenario.tracks
        cols_track = tree.agent_track_index
        sizes = box_sizes(tracks.object_types[np.maximum(cols_track, 0)])
        policies, tree = tree_to_problem(
            tree, x0, to_frame(route_xy, origin), obs.target_speed_mps, sizes, self.plan_dt_s, self.bridge, self.dtype
        )
        warm = self._warm_start(obs.time_s)
        sel = self.contingency.plan(policies.problem, warm_start=warm)
        t2 = time.perf_counter()
        problem, result = policies.problem, sel.result
        best = sel.best_tree
        path = most_probable_path(problem, best)
        states = result.states.detach().cpu().numpy()
        controls = result.controls.detach().cpu().numpy()
        traj_root = np.concatenate([x0[None], states[path]], axis=0)
        trajectory = state_from_frame(traj_root, origin)
        control = sel.first_control.detach().cpu().numpy().astype(np.float64)
        fallback = bool(result.fallback[best])
        if not np.all(np.isfinite(control)):  # the solver guarantees finite plans; keep the contract anyway
            control, fallback = np.zeros(2), True
            warnings.append("non-finite control replaced by zeros")
        # the actuation bounds are the vehicle's (the simulator applies the same): not a degraded plan
        control, _ = clip_control(control, self.bridge.max_jerk_mps3, self.bridge.max_steer_rate_radps)
        overlay = self._overlay(tree, policies, states, origin, best) if self.bridge.overlay else None
        self.memory = replace(
            memory,
            warm_controls=controls[path].astype(np.float64),
            warm_time_s=float(obs.time_s),
            cycles=memory.cycles + 1,
        )
        self.last = PlanDiagnostics(tree=tree, policies=policies, selection=sel, origin=origin)
        t3 = time.perf_counter()
        return PlanOutput(
            control=control,
            trajectory=trajectory,
            fallback=fallback,
            timings=(StageTiming(STAGE_TREE, t1 - t0), StageTiming(STAGE_OPTIM, t2 - t1), StageTiming(STAGE_SELECT, t3 - t2)),
            overlay=overlay,
            warnings=tuple(warnings),
        )

    def _braking(self, ego: np.ndarray, memory: PlannerMemory, warnings: tuple[str, ...], t0: float,
                 t1: float) -> PlanOutput:
        """The solver's braking fallback (:meth:`TreeILQR.braking_plan`) over the plan horizon from
        ``ego`` (map frame), flagged; the warm start is dropped."""
        n_steps = max(self.bridge.horizon_steps // plan_ratio(self.plan_dt_s, DT_S), 1)
        origin = ego[[S.X, S.Y, S.YAW]]
        x0 = state_to_frame(ego, origin)
        problem = TrajectoryTreeProblem.from_segments(
            x0=x0[None], parent=[-1], num_steps=[n_steps], prob=[1.0], ego_mean=np.zeros((n_steps, 2)),
            ego_cov=np.tile(np.eye(2), (n_steps, 1, 1)), route=np.array([[0.0, 0.0], [1.0, 0.0]]),
            target_speed=0.0, dt_s=self.plan_dt_s, dtype=self.dtype, device=self.bridge.device,
        )
        states, controls = self.contingency.solver.braking_plan(problem)
        order = torch.argsort(problem.step_time).cpu().numpy()
        states = states.detach().cpu().numpy()[order]
        trajectory = state_from_frame(np.concatenate([x0[None], states], axis=0), origin)
        control, _ = clip_control(controls[order[0]].detach().cpu().numpy(), self.bridge.max_jerk_mps3,
                                  self.bridge.max_steer_rate_radps)
        self.memory = replace(memory, warm_controls=None, warm_time_s=math.nan, cycles=memory.cycles + 1)
        self.last = None
        logger.warning("%s: %s", self.name, "; ".join(warnings))
        t2 = time.perf_counter()
        return PlanOutput(
            control=control,
            trajectory=trajectory,
            fallback=True,
            timings=(StageTiming(STAGE_TREE, t1 - t0), StageTiming(STAGE_OPTIM, t2 - t1), StageTiming(STAGE_SELECT, 0.0)),
            warnings=warnings,
        )

    # -- drawing -----------------------------------------------------------------------------
    def _overlay(self, tree: ScenarioTree, policies: PolicyProblems, states: np.ndarray, origin: np.ndarray,
                 best: int) -> PlanOverlay:
        """Trajectory trees of every policy, the chosen policy's predicted agent means per leaf and
        2-sigma ellipses (ego decision + agents) of its most probable scenario. Map frame."""
        problem = policies.problem
        paths, leaf_tree, weight = leaf_step_paths(problem)
        xy = from_frame(states[:, [S.X, S.Y]], origin)
        x0 = from_frame(problem.x0[0, [S.X, S.Y]].cpu().numpy(), origin)
        lines: list[np.ndarray] = []
        weights: list[float] = []
        for k in range(len(paths)):  # drawing only: one polyline per leaf
            p = paths[k][paths[k] >= 0]
            lines.append(np.concatenate([x0[None], xy[p]], 0))
            weights.append(float(weight[k]) * (1.0 if leaf_tree[k] == best else 0.3))
        cols = policies.agent_columns
        node = int(policies.policy_nodes[best])
        sub = tree.ancestors()
        mine = np.flatnonzero((sub == node).any(axis=1))
        leaves = np.intersect1d(mine, tree.leaves())
        centres = np.zeros((0, 2))
        covs = np.zeros((0, 2, 2))
        if len(leaves):
            tr = tree.trajectories(leaves)
            steps = tr.valid.sum(axis=1)
            show = np.concatenate([[0], cols]).astype(np.int64)
            for k in range(len(leaves)):  # drawing only
                for a in cols:
                    lines.append(from_frame(tr.means[k, a, : steps[k]], origin))
                    weights.append(float(tree.prob[leaves[k]]))
            top = int(np.argmax(tree.prob[leaves]))
            every = self.bridge.overlay_ellipse_every_steps * policies.plan_ratio
            ts = np.arange(every - 1, steps[top], every)
            centres = from_frame(tr.means[top][show][:, ts].reshape(-1, 2), origin)
            covs = rotate_covs(tr.covs[top][show][:, ts].reshape(-1, 2, 2).astype(np.float64), float(origin[2]))
        return PlanOverlay(
            polylines=tuple(lines),
            polyline_weights=np.clip(np.asarray(weights, dtype=np.float64), 0.0, 1.0),
            ellipse_centres=centres,
            ellipse_covs=covs,
        )


# ------------------------------------------------------------------------------------------------
# network tree sources (aime, nn_cp / ss, bf_srch)
# ------------------------------------------------------------------------------------------------


@dataclass
class NetworkTreeSource:
    """Scenario trees from the scene network with :func:`mind.tree.builder.build_tree`.

    Attributes:
        predictor: ``forward(SceneInputs, use_route) -> JointPrediction`` (eval mode).
        tree: :class:`~mind.tree.config.TreeConfig` (branching rule decides AIME / SS / BF-SRCH).
        features: the network's :class:`~mind.data.features.FeatureConfig`.
    """

    predictor: Predictor
    tree: TreeConfig
    features: FeatureConfig = field(default_factory=FeatureConfig)

    @property
    def name(self) -> str:
        return self.tree.name

    def __call__(self, obs: Observation, ctx: PlanContext) -> tuple[ScenarioTree, PlannerMemory]:
        mem = ctx.memory
        key = id(obs.scenario.map)
        if mem.map_key != key or mem.map_tokens is None:
            mem = replace(mem, map_key=key, map_tokens=build_map_tokens(obs.scenario.map, self.features))
        root = root_observation_from_scenario(obs.scenario, self.features, route=ctx.route_xy, map_tokens=mem.map_tokens)
        cfg = self.tree if self.tree.horizon_steps >= ctx.horizon_steps else replace(self.tree, horizon_steps=ctx.horizon_steps)
        with torch.no_grad():
            result = build_tree(self.predictor, root, cfg)
        logger.debug("%s tree: %d nodes, %d leaves, %d network calls", cfg.name, result.tree.num_nodes,
                     result.tree.num_leaves, result.stats.total_network_calls)
        return result.tree, mem


@dataclass(frozen=True)
class InputBudget:
    """Caps on the network input of a planning cycle, applied over the network's feature settings.

    The network was trained with ``data.features``; a closed-loop planner may read a smaller
    neighbourhood (the nearest agents and map tokens are kept) because one scene evaluation costs
    about linearly in its tokens and a tree evaluates many. ``None`` keeps the network's value.

    Attributes:
        max_agents: most agents (ego included), nearest first.
        max_lanes: most map tokens, nearest first.
    """

    max_agents: int | None = None
    max_lanes: int | None = None

    def __post_init__(self) -> None:
        for key in ("max_agents", "max_lanes"):
            value = getattr(self, key)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 2):
                raise ValueError(f"planner inputs.{key} must be an integer >= 2 or null, got {value!r}")

    def apply(self, features: FeatureConfig) -> FeatureConfig:
        """``features`` with these caps (never raised above the network's own)."""
        caps = {k: min(v, getattr(features, k)) for k in ("max_agents", "max_lanes")
                if (v := getattr(self, k)) is not None}
        return replace(features, **caps)


class NetworkTreePlanner(ContingencyTreePlanner):
    """MIND (``tree=aime``), NN+CP (``tree=ss``) or BF-SRCH planning with the scene network.

    Args:
        predictor: the loaded scene predictor (``conf/predictor``), put in eval mode.
        tree: :class:`TreeConfig` (``conf/planner/tree``).
        optim: :class:`ContingencyPlannerConfig` (``conf/planner/optim``).
        bridge: :class:`BridgeConfig`.
        features: the network's feature settings (``data.features``).
        name: planner label.
        inputs: :class:`InputBudget` applied over ``features`` (none: the network's settings).
    """

    def __init__(self, predictor: Predictor, tree: TreeConfig, optim: ContingencyPlannerConfig,
                 bridge: BridgeConfig | None = None, features: FeatureConfig | None = None, name: str | None = None,
                 inputs: InputBudget | None = None) -> None:
        if not isinstance(tree, TreeConfig):
            raise TypeError(f"planner tree must be a TreeConfig node, got {type(tree).__name__}")
        if inputs is not None and not isinstance(inputs, InputBudget):
            raise TypeError(f"planner inputs must be an InputBudget node, got {type(inputs).__name__}")
        if isinstance(predictor, torch.nn.Module):
            predictor.eval()
        features = features or FeatureConfig()
        if inputs is not None:
            features = inputs.apply(features)
        source = NetworkTreeSource(predictor=predictor, tree=tree, features=features)
        super().__init__(source, optim, bridge, name or tree.name)
