"""The bridge from a scenario tree to the batch of trajectory-tree problems of one planning cycle.

Every policy's sub-tree (a child of the root and its descendants) becomes one trajectory tree: a
segment per tree node with its parent, plan steps, probability conditioned on the policy, the
node's ego Gaussian per step as the decision target, the agents' Gaussians, box headings and
footprints per step, the route polyline and the target speed (:func:`tree_to_problem`). The tree
is predicted at 10 Hz while the iLQR runs at ``optim.ilqr.dynamics.dt_s``: plan step ``j`` takes the
node's Gaussians at tree step ``j * r`` (:func:`plan_ratio`), subsampled, not averaged; a node's
plan steps end at ``ceil(t_end / r)`` (at least one step after its parent's end). The way back,
from a solved problem to root-to-leaf paths, is :func:`leaf_step_paths` / :func:`most_probable_path`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from mind.core.geometry import Route
from mind.planning.trajectory_tree import TrajectoryTreeProblem
from mind.tree.scenario_tree import ROOT, ScenarioTree
from mind.types import MAX_JERK_MPS3, MAX_STEER_RATE_RADPS
from mind.utils.validate import check_numeric_fields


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
        overlay: return drawing data (:class:`~mind.core.interfaces.PlanOverlay`) with each plan.
        overlay_ellipse_every_steps: plan steps between drawn 2-sigma ellipses.
        device: torch device of the iLQR problem.
        max_jerk_mps3 / max_steer_rate_radps: actuation bounds of the returned control (the
            closed-loop task sets them to its simulator's); a plan outside them is clipped and flagged.
    """

    horizon_steps: int = 50
    max_agents: int = 16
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
        check_numeric_fields(self, "planner bridge")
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
        route_xy: float ``[P, 2]`` reference route, root scene frame (a tree's own
            ``policy_route``, one per policy, takes its place).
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
    p_end = _plan_step_ends(tree, t_end, r)
    nodes = np.arange(1, n)
    parent_node = tree.parent[nodes]
    seg_parent = np.where(parent_node == ROOT, -1, parent_node - 1)
    num_steps = p_end[nodes] - p_end[parent_node]
    anc = tree.ancestors()
    policy_of = anc[nodes, tree.depth[nodes] - 1]  # the depth-1 ancestor of each node
    prob = np.clip(tree.prob[nodes] / np.maximum(tree.prob[policy_of], 1e-300), 0.0, 1.0)
    row_seg, node_r, tree_step, offset = _row_samples(tree, nodes, p_end[parent_node], num_steps, t_end, r)
    eye = np.eye(2) * cfg.cov_floor_m2
    ego_mean = tree.means[node_r, 0, offset].astype(np.float64)
    ego_cov = tree.covs[node_r, 0, offset].astype(np.float64) + eye
    cols, agent_mean, agent_cov, agent_heading = _agent_inputs(tree, node_r, offset, t_end, ego_mean, eye, cfg)
    n_policy = int((tree.parent == ROOT).sum())
    problem = TrajectoryTreeProblem.from_segments(
        x0=np.tile(np.asarray(x0, dtype=np.float64), (n_policy, 1)),
        parent=seg_parent,
        num_steps=num_steps,
        prob=prob,
        ego_mean=ego_mean,
        ego_cov=ego_cov,
        route=np.asarray(route_xy if tree.policy_route is None else tree.policy_route, dtype=np.float64),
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


def _plan_step_ends(tree: ScenarioTree, t_end: np.ndarray, r: int) -> np.ndarray:
    """Plan-step end ``[N]`` of every node: ``ceil(t_end / r)``, strictly after its parent's (a loop
    over depths; ``t_end [N]`` in tree steps, ``r`` tree steps per plan step)."""
    p_end = np.zeros(tree.num_nodes, dtype=np.int64)
    raw = -(-t_end // r)
    for d in range(1, tree.max_depth + 1):
        at = np.flatnonzero(tree.depth == d)
        p_end[at] = np.maximum(raw[at], p_end[tree.parent[at]] + 1)
    return p_end


def _row_samples(tree: ScenarioTree, nodes: np.ndarray, parent_end: np.ndarray, num_steps: np.ndarray,
                 t_end: np.ndarray, r: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The problem's input rows (segment-major) and the tree step each one samples.

    ``nodes [N']`` the segments' tree nodes, ``parent_end [N']`` their parents' plan-step ends,
    ``num_steps [N']`` their plan steps. Returns per row ``R``: segment, node, absolute tree step
    (0.1 s; the plan step's end ``* r`` clipped into the node's span) and its offset in the node's span.
    """
    seg = np.arange(len(nodes))
    row_seg = np.repeat(seg, num_steps)
    first = np.cumsum(num_steps) - num_steps
    local = np.arange(int(num_steps.sum())) - first[row_seg]
    node_r = nodes[row_seg]
    plan_step = parent_end[row_seg] + local + 1
    tree_step = np.clip(plan_step * r, tree.t_start[node_r] + 1, t_end[node_r])
    offset = tree_step - tree.t_start[node_r] - 1
    return row_seg, node_r, tree_step, offset


def _agent_inputs(tree: ScenarioTree, node_r: np.ndarray, offset: np.ndarray, t_end: np.ndarray,
                  ego_mean: np.ndarray, eye: np.ndarray, cfg: BridgeConfig
                  ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """The agents given to the iLQR: real columns whose means come within ``agent_radius_m`` of the
    ego-decision means ``ego_mean [R, 2]`` (the ``max_agents`` nearest).

    Returns their columns ``[A']`` and, per row, means ``[R, A', 2]``, covariances ``[R, A', 2, 2]``
    (plus ``eye``, the floor) and box headings ``[R, A']`` (all three ``None`` when no agent is kept).
    """
    cols = np.flatnonzero(tree.agent_mask & (np.arange(tree.num_agents) > 0))
    agent_mean = agent_cov = agent_heading = None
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
    return cols, agent_mean, agent_cov, agent_heading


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
