"""Hand-made scenario trees on a straight two-lane road (tests, benchmarks, the NLP reference).

The ego drives along the x axis (lane centre ``y = 0``) at ``ego_speed_mps``. Agent 0 leads in
the ego lane; agent 1 drives slower in the left lane (``y = lane_offset_m``) slightly ahead and,
in a *cut-in* scenario, moves into the ego lane over 2 s from the scenario's start. Every
scenario (segment) inherits its parent's cut-in, so a trunk is common to all its branches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from mind.planning.trajectory_tree import TrajectoryTreeProblem


@dataclass(frozen=True)
class ScenarioSegment:
    """One scenario of a hand-made tree.

    Attributes:
        parent: parent segment index (-1 = root of a new tree).
        num_steps: planning steps of the segment.
        prob: scenario probability.
        cut_in: whether agent 1 cuts in from the segment's start (inherited by children).
        lead_speed_mps: speed of agent 0 from the segment's start.
        ego_speed_mps: speed of the ego-decision mean from the segment's start.
    """

    parent: int
    num_steps: int
    prob: float
    cut_in: bool = False
    lead_speed_mps: float = 7.0
    ego_speed_mps: float = 6.0


def build_problem(
    segments: Sequence[ScenarioSegment],
    *,
    ego_speed_mps: float = 6.0,
    ego_lateral_offset_m: float = 0.0,
    ego_yaw_rad: float = 0.0,
    target_speed_mps: float = 7.0,
    lane_offset_m: float = 4.0,
    dt_s: float = 0.2,
    route_points: int = 2,
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
) -> TrajectoryTreeProblem:
    """Per-step Gaussians of every segment (module docstring) -> :class:`TrajectoryTreeProblem`."""
    n_seg = len(segments)
    parent = np.array([s.parent for s in segments], dtype=np.int64)
    n_steps = np.array([s.num_steps for s in segments], dtype=np.int64)
    start = np.zeros(n_seg, dtype=np.int64)
    cut_start = np.full(n_seg, -1.0)  # time (s) at which the cut-in starts, -1 = none
    ego_x0 = np.zeros(n_seg)  # ego-decision mean x and lead x at the segment start
    lead_x0 = np.zeros(n_seg)
    for i, seg in enumerate(segments):  # hand-made example generator (not a hot path)
        if seg.parent >= 0:
            p = segments[seg.parent]
            start[i] = start[seg.parent] + p.num_steps
            cut_start[i] = cut_start[seg.parent]
            ego_x0[i] = ego_x0[seg.parent] + p.ego_speed_mps * p.num_steps * dt_s
            lead_x0[i] = lead_x0[seg.parent] + p.lead_speed_mps * p.num_steps * dt_s
        else:
            lead_x0[i] = 30.0
        if seg.cut_in and cut_start[i] < 0:
            cut_start[i] = start[i] * dt_s
    rows_seg = np.repeat(np.arange(n_seg), n_steps)
    local = np.arange(int(n_steps.sum())) - (np.cumsum(n_steps) - n_steps)[rows_seg]
    tau = (start[rows_seg] + local + 1) * dt_s  # absolute time of each row (s)
    tau_local = (local + 1) * dt_s
    ego_v = np.array([s.ego_speed_mps for s in segments])[rows_seg]
    lead_v = np.array([s.lead_speed_mps for s in segments])[rows_seg]
    n_rows = tau.shape[0]

    ego_mean = np.stack((ego_x0[rows_seg] + ego_v * tau_local, np.zeros(n_rows)), -1)
    ego_std = 0.5 + 0.4 * tau
    ego_cov = (ego_std**2)[:, None, None] * np.eye(2)

    lead = np.stack((lead_x0[rows_seg] + lead_v * tau_local, np.zeros(n_rows)), -1)
    cs = cut_start[rows_seg]
    progress = np.where(cs >= 0, np.clip((tau - cs) / 2.0, 0.0, 1.0), 0.0)
    side = np.stack((12.0 + 4.0 * tau, lane_offset_m * (1.0 - progress)), -1)
    agent_mean = np.stack((lead, side), 1)
    agent_std = 0.2 + 0.1 * tau
    agent_cov = (agent_std**2)[:, None, None, None] * np.eye(2)[None, None]
    agent_cov = np.broadcast_to(agent_cov, (n_rows, 2, 2, 2)).copy()

    n_trees = int((parent < 0).sum())
    x0 = np.tile(np.array([0.0, ego_lateral_offset_m, ego_speed_mps, ego_yaw_rad, 0.0, 0.0]), (n_trees, 1))
    route = np.stack((np.linspace(-20.0, 250.0, route_points), np.zeros(route_points)), -1)
    return TrajectoryTreeProblem.from_segments(
        x0=x0,
        parent=parent,
        num_steps=n_steps,
        prob=[s.prob for s in segments],
        ego_mean=ego_mean,
        ego_cov=ego_cov,
        agent_mean=agent_mean,
        agent_cov=agent_cov,
        agent_size=np.array([[4.6, 1.9], [4.6, 1.9]]),
        route=route,
        target_speed=target_speed_mps,
        dt_s=dt_s,
        dtype=dtype,
        device=device,
    )


def tree_segments(
    num_leaves: int,
    *,
    horizon_steps: int = 25,
    branch_steps: tuple[int, int] = (5, 12),
    first_parent_offset: int = 0,
    rng: np.random.Generator | None = None,
) -> list[ScenarioSegment]:
    """Segments of one tree with ``num_leaves`` leaves: a trunk of ``branch_steps[0]`` steps, up to
    ``ceil(sqrt(L))`` (or ``L`` when ``L <= 6``) children, and a second branching at ``branch_steps[1]``.

    Child ``i`` of the trunk cuts in when ``i`` is even; lead and decision speeds vary per child.
    ``first_parent_offset`` is the index of this tree's first segment in the forest.
    """
    if num_leaves < 1:
        raise ValueError(f"tree_segments: num_leaves must be >= 1, got {num_leaves}")
    rng = rng if rng is not None else np.random.default_rng(0)
    b1, b2 = branch_steps
    if not 0 < b1 < b2 < horizon_steps:
        raise ValueError(f"tree_segments: need 0 < branch_steps[0] < branch_steps[1] < horizon, got {branch_steps}")
    if num_leaves == 1:
        return [ScenarioSegment(-1, horizon_steps, 1.0)]
    segs = [ScenarioSegment(-1, b1, 1.0)]
    n_first = num_leaves if num_leaves <= 6 else int(np.ceil(np.sqrt(num_leaves)))
    per_child = np.full(n_first, num_leaves // n_first)
    per_child[: num_leaves % n_first] += 1
    probs = rng.dirichlet(np.full(n_first, 3.0))
    for i in range(n_first):
        cut = i % 2 == 0
        child = ScenarioSegment(
            first_parent_offset, horizon_steps - b1 if per_child[i] == 1 else b2 - b1, float(probs[i]),
            cut_in=cut, lead_speed_mps=6.0 + 0.5 * (i % 3), ego_speed_mps=3.5 if cut else 6.5,
        )
        segs.append(child)
        if per_child[i] > 1:
            idx = first_parent_offset + len(segs) - 1
            sub = rng.dirichlet(np.full(per_child[i], 3.0)) * probs[i]
            for j in range(per_child[i]):
                segs.append(ScenarioSegment(idx, horizon_steps - b2, float(sub[j]), cut_in=cut,
                                            lead_speed_mps=5.5 + 0.5 * (j % 4), ego_speed_mps=child.ego_speed_mps))
    return segs


def forest_segments(leaves_per_tree: Sequence[int], *, horizon_steps: int = 25, seed: int = 0) -> list[ScenarioSegment]:
    """Segments of several trees (one per entry), concatenated with consistent parent indices."""
    rng = np.random.default_rng(seed)
    out: list[ScenarioSegment] = []
    for leaves in leaves_per_tree:
        out.extend(tree_segments(int(leaves), horizon_steps=horizon_steps, first_parent_offset=len(out), rng=rng))
    return out


def split_leaves(total_leaves: int, num_trees: int) -> list[int]:
    """Split ``total_leaves`` over ``num_trees`` as evenly as possible (each tree >= 1 leaf)."""
    if total_leaves < num_trees:
        raise ValueError(f"split_leaves: {total_leaves} leaves cannot fill {num_trees} trees")
    base = [total_leaves // num_trees] * num_trees
    for i in range(total_leaves % num_trees):
        base[i] += 1
    return base
