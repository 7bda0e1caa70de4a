"""Scenario tree stored as flat arrays (DESIGN §5).

Node 0 is the root: the planning-time observation, depth 0, an empty span. Every other node is
one predicted joint scenario of all agents (ego included) over the absolute steps
``t_start + 1 .. t_end`` (steps of ``dt_s`` counted from the planning time), a child of the node
whose span ends where its own begins. Nodes are stored parents-first (``parent[i] < i``).

``prob`` is the probability of reaching a node: the product of conditional probabilities along
its path, renormalised so that the leaves sum to 1 and every internal node's probability equals
the sum over its children.

All per-node tensors are in ONE common frame, the root's scene frame (the ego's pose at the
planning time; ``origin`` gives it in the map frame). The ``A`` agent columns are the same in
every node: column 0 is the ego, ``agent_track_index`` maps columns to ``Scenario.tracks`` rows.

The root's children start one *policy* each (paper §V); :meth:`ScenarioTree.policy_tree` cuts
out the sub-tree of one policy with probabilities conditioned on it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mind.tree.modality import interaction_modality
from mind.types import DT_S

ROOT: int = 0


class TreeError(ValueError):
    """A scenario tree is malformed."""


@dataclass(frozen=True)
class TreeTrajectories:
    """Root-to-node trajectories concatenated over the spans along each path.

    Attributes:
        nodes: int64 ``[L]`` the end node of each path.
        means: float32 ``[L, A, T, 2]`` metres, root scene frame; step ``k`` is absolute step ``k + 1``.
        covs: float32 ``[L, A, T, 2, 2]`` (``None`` when not requested).
        valid: bool ``[L, T]`` steps covered by the path (``k + 1 <= t_end[node]``).
    """

    nodes: np.ndarray
    means: np.ndarray
    covs: np.ndarray | None
    valid: np.ndarray


@dataclass(frozen=True)
class ScenarioTree:
    """A scenario tree (see the module docstring).

    Attributes:
        parent: int64 ``[N]`` parent index, ``-1`` for the root.
        depth: int64 ``[N]`` (root 0).
        t_start: int64 ``[N]`` steps; the span is ``t_start + 1 .. t_end``.
        t_end: int64 ``[N]`` steps.
        prob: float64 ``[N]`` probability of reaching the node (leaves sum to 1).
        means: float32 ``[N, A, S, 2]`` metres, root scene frame; entry ``s`` is step ``t_start + 1 + s``;
            entries at ``s >= t_end - t_start`` are padding (see :attr:`span_mask`).
        covs: float32 ``[N, A, S, 2, 2]`` m^2, same frame: the positional covariance of each agent
            (with ``TreeConfig.accumulate_covariance`` it includes the parent's at the branch time).
        mode: int64 ``[N]`` the network mode that produced the node (``-1`` root).
        root_pose: float64 ``[A, 3]`` (x, y, yaw) of every agent at the planning time, root scene frame.
        agent_mask: bool ``[A]`` real agents (padding columns are False).
        agent_track_index: int64 ``[A]`` row in ``Scenario.tracks`` (``-1`` padding); column 0 is the ego.
        origin: float64 ``[3]`` root scene frame (x, y, yaw) in the map frame.
        dt_s: step length in seconds.
        policy_route: optional float64 ``[P, R, 2]`` reference route of each policy (the root's
            children, in order), root scene frame: a policy that changes lanes follows its target
            lane. ``None``: the planner's route for every policy.
    """

    parent: np.ndarray
    depth: np.ndarray
    t_start: np.ndarray
    t_end: np.ndarray
    prob: np.ndarray
    means: np.ndarray
    covs: np.ndarray
    mode: np.ndarray
    root_pose: np.ndarray
    agent_mask: np.ndarray
    agent_track_index: np.ndarray
    origin: np.ndarray
    dt_s: float = DT_S
    policy_route: np.ndarray | None = None

    # ---------------------------------------------------------------- sizes
    @property
    def num_nodes(self) -> int:
        return int(self.parent.shape[0])

    @property
    def num_agents(self) -> int:
        return int(self.means.shape[1])

    @property
    def max_span(self) -> int:
        return int(self.means.shape[2])

    @property
    def horizon_steps(self) -> int:
        """Largest ``t_end`` over the tree."""
        return int(self.t_end.max())

    @property
    def max_depth(self) -> int:
        return int(self.depth.max())

    @property
    def span(self) -> np.ndarray:
        """int64 ``[N]`` number of steps each node covers."""
        return self.t_end - self.t_start

    @property
    def span_mask(self) -> np.ndarray:
        """bool ``[N, S]`` which span entries are real."""
        return np.arange(self.max_span)[None, :] < self.span[:, None]

    # ---------------------------------------------------------------- topology
    @property
    def num_children(self) -> np.ndarray:
        """int64 ``[N]``."""
        return np.bincount(self.parent[1:], minlength=self.num_nodes).astype(np.int64)

    def children(self, node: int) -> np.ndarray:
        """int64 indices of the children of ``node``."""
        return np.flatnonzero(self.parent == node)

    def leaves(self) -> np.ndarray:
        """int64 indices of the end nodes (non-root nodes without children), ascending."""
        leaf = self.num_children == 0
        leaf[ROOT] = False
        return np.flatnonzero(leaf)

    @property
    def num_leaves(self) -> int:
        return int(self.leaves().shape[0])

    def policies(self) -> np.ndarray:
        """The root's children: each starts one policy (its sub-tree)."""
        return self.children(ROOT)

    def ancestors(self) -> np.ndarray:
        """int64 ``[N, D + 1]``: column ``k`` is each node's ``k``-th ancestor (``-1`` past the root).

        Built by pointer jumping over all nodes at once (``D + 1`` vectorised hops).
        """
        n = self.num_nodes
        d = self.max_depth
        anc = np.full((n, d + 1), -1, dtype=np.int64)
        cur = np.arange(n, dtype=np.int64)
        anc[:, 0] = cur
        for k in range(1, d + 1):
            cur = np.where(cur >= 0, self.parent[np.maximum(cur, 0)], -1)
            anc[:, k] = cur
        return anc

    def paths(self, nodes: np.ndarray | None = None) -> np.ndarray:
        """Root-to-node index paths, int64 ``[L, D + 1]`` (root first, ``-1`` padded at the end).

        ``nodes`` defaults to :meth:`leaves`.
        """
        nodes = self.leaves() if nodes is None else np.asarray(nodes, dtype=np.int64).reshape(-1)
        anc = self.ancestors()[nodes]  # [L, D+1] node first
        d = self.depth[nodes]  # [L]
        k = np.arange(anc.shape[1])[None, :]
        src = d[:, None] - k  # position j of the path takes ancestor number depth - j
        out = np.take_along_axis(anc, np.clip(src, 0, anc.shape[1] - 1), axis=1)
        return np.where(src >= 0, out, -1)

    def path(self, node: int) -> np.ndarray:
        """int64 node indices from the root to ``node`` inclusive."""
        p = self.paths(np.array([node]))[0]
        return p[p >= 0]

    def subtree_mask(self, node: int) -> np.ndarray:
        """bool ``[N]``: ``node`` and all its descendants."""
        return (self.ancestors() == node).any(axis=1)

    def total_leaf_probability(self) -> float:
        return float(self.prob[self.leaves()].sum())

    # ---------------------------------------------------------------- sub-trees
    def select(self, keep: np.ndarray) -> ScenarioTree:
        """The tree restricted to nodes ``keep`` (bool ``[N]`` or indices), re-indexed.

        ``keep`` must be closed under taking parents and contain the root. Probabilities are
        renormalised so that the kept leaves sum to 1 (conditioned on the kept part).
        """
        keep = np.asarray(keep)
        mask = keep if keep.dtype == bool else np.isin(np.arange(self.num_nodes), keep)
        if not mask[ROOT]:
            raise TreeError("select: the root must be kept")
        idx = np.flatnonzero(mask)
        if not np.all(mask[self.parent[idx[1:]]]):
            raise TreeError("select: every kept node's parent must be kept")
        new_index = np.cumsum(mask) - 1
        parent = np.where(self.parent[idx] >= 0, new_index[np.maximum(self.parent[idx], 0)], -1)
        tree = ScenarioTree(
            parent=parent.astype(np.int64),
            depth=self.depth[idx],
            t_start=self.t_start[idx],
            t_end=self.t_end[idx],
            prob=self.prob[idx],
            means=self.means[idx],
            covs=self.covs[idx],
            mode=self.mode[idx],
            root_pose=self.root_pose,
            agent_mask=self.agent_mask,
            agent_track_index=self.agent_track_index,
            origin=self.origin,
            dt_s=self.dt_s,
            policy_route=None if self.policy_route is None else self.policy_route[mask[self.policies()]],
        )
        return tree.with_probabilities(renormalize_probabilities(tree.parent, tree.prob, tree.depth))

    def policy_tree(self, policy: int) -> ScenarioTree:
        """The sub-tree of the ``policy``-th root child (with the root), conditioned on that policy.

        Args:
            policy: index into :meth:`policies`.
        """
        pol = self.policies()
        if not 0 <= policy < len(pol):
            raise IndexError(f"policy {policy} out of range: the tree has {len(pol)} policies")
        mask = self.subtree_mask(int(pol[policy]))
        mask[ROOT] = True
        return self.select(mask)

    def policy_trees(self) -> list[ScenarioTree]:
        """One conditioned sub-tree per policy (see :meth:`policy_tree`)."""
        return [self.policy_tree(i) for i in range(len(self.policies()))]

    def with_probabilities(self, prob: np.ndarray) -> ScenarioTree:
        return replace(self, prob=np.asarray(prob, dtype=np.float64))

    # ---------------------------------------------------------------- trajectories
    def trajectories(self, nodes: np.ndarray | None = None, covariances: bool = True) -> TreeTrajectories:
        """Root-to-node trajectories concatenated over spans, gathered in one vectorised pass.

        Args:
            nodes: end nodes of the paths, defaults to :meth:`leaves`.
            covariances: also gather the covariances (skip for means-only uses on large trees).
        """
        nodes = self.leaves() if nodes is None else np.asarray(nodes, dtype=np.int64).reshape(-1)
        paths = self.paths(nodes)  # [L, D+1]
        horizon = self.horizon_steps
        t = np.arange(1, horizon + 1)  # absolute steps
        t_end_path = np.where(paths >= 0, self.t_end[np.maximum(paths, 0)], np.iinfo(np.int64).max)
        # the node covering step t is the first path node whose span ends at or after t
        pos = (t_end_path[:, None, :] < t[None, :, None]).sum(axis=-1)  # [L, T]
        valid = pos < paths.shape[1]
        pos = np.minimum(pos, paths.shape[1] - 1)
        node_at = np.take_along_axis(paths, pos, axis=1)  # [L, T]
        valid &= node_at >= 0
        node_at = np.maximum(node_at, 0)
        offset = np.clip(t[None, :] - self.t_start[node_at] - 1, 0, self.max_span - 1)  # [L, T]
        means = self.means[node_at, :, offset]  # [L, T, A, 2]
        means = np.where(valid[..., None, None], means, 0.0).astype(self.means.dtype)
        covs = None
        if covariances:
            covs = self.covs[node_at, :, offset]  # [L, T, A, 2, 2]
            covs = np.where(valid[..., None, None, None], covs, 0.0).astype(self.covs.dtype)
            covs = np.ascontiguousarray(np.moveaxis(covs, 1, 2))
        return TreeTrajectories(
            nodes=nodes, means=np.ascontiguousarray(np.moveaxis(means, 1, 2)), covs=covs, valid=valid
        )

    def trajectory(self, node: int) -> tuple[np.ndarray, np.ndarray]:
        """Means ``[A, T, 2]`` and covariances ``[A, T, 2, 2]`` from the root to ``node``."""
        tr = self.trajectories(np.array([node]))
        steps = int(tr.valid[0].sum())
        return tr.means[0, :, :steps], tr.covs[0, :, :steps]

    def leaf_modalities(self, delta_rad: float) -> np.ndarray:
        """Interaction modality of every leaf's full path, int64 ``[L, A]`` (ego column 0 is 0).

        The angle change is summed from the planning-time positions to the leaf's ``t_end``.
        """
        tr = self.trajectories(covariances=False)
        start = np.broadcast_to(self.root_pose[None, :, None, :2], (len(tr.nodes), self.num_agents, 1, 2))
        pos = np.concatenate([start, tr.means.astype(np.float64)], axis=2)
        time_valid = np.concatenate([np.ones((len(tr.nodes), 1), dtype=bool), tr.valid], axis=1)
        return interaction_modality(pos, self.agent_mask[None, :], delta_rad, ego_index=0, time_valid=time_valid)

    # ---------------------------------------------------------------- checks
    def validate(self, atol: float = 1e-6) -> ScenarioTree:
        """Check the structural invariants; raise :class:`TreeError` naming the first violation."""
        n = self.num_nodes
        for name in ("depth", "t_start", "t_end", "prob", "mode"):
            if getattr(self, name).shape != (n,):
                raise TreeError(f"{name} has shape {getattr(self, name).shape}, expected ({n},)")
        a, s = self.means.shape[1], self.means.shape[2]
        if self.means.shape != (n, a, s, 2) or self.covs.shape != (n, a, s, 2, 2):
            raise TreeError(f"means {self.means.shape} / covs {self.covs.shape} do not match [N, A, S, 2(, 2)]")
        if self.parent[ROOT] != -1 or self.depth[ROOT] != 0:
            raise TreeError("node 0 must be the root (parent -1, depth 0)")
        if self.policy_route is not None:
            n_pol = int((self.parent == ROOT).sum())
            pr = np.asarray(self.policy_route)
            if pr.ndim != 3 or pr.shape[0] != n_pol or pr.shape[1] < 2 or pr.shape[2] != 2 or not np.all(np.isfinite(pr)):
                raise TreeError(f"policy_route must be finite [{n_pol}, R >= 2, 2] (one route per policy), got {pr.shape}")
        idx = np.arange(1, n)
        par = self.parent[1:]
        if np.any(par < 0) or np.any(par >= idx):
            raise TreeError("nodes must be stored parents-first (0 <= parent[i] < i)")
        if np.any(self.depth[1:] != self.depth[par] + 1):
            raise TreeError("depth[i] must equal depth[parent[i]] + 1")
        if np.any(self.t_start[1:] != self.t_end[par]):
            raise TreeError("a child's t_start must equal its parent's t_end")
        if np.any(self.span[1:] <= 0) or np.any(self.span[1:] > s):
            raise TreeError(f"node spans must lie in [1, {s}]")
        leaves = self.leaves()
        if n > 1 and abs(self.prob[leaves].sum() - 1.0) > atol:
            raise TreeError(f"leaf probabilities sum to {self.prob[leaves].sum():.8f}, expected 1")
        child_sum = np.bincount(par, weights=self.prob[1:], minlength=n)
        internal = self.num_children > 0
        if np.any(np.abs(child_sum[internal] - self.prob[internal]) > atol):
            raise TreeError("an internal node's probability differs from the sum over its children")
        if self.agent_mask.shape != (a,) or self.agent_track_index.shape != (a,) or self.root_pose.shape != (a, 3):
            raise TreeError("agent_mask / agent_track_index / root_pose do not match the agent count")
        return self


def renormalize_probabilities(
    parent: np.ndarray, weight: np.ndarray, depth: np.ndarray | None = None
) -> np.ndarray:
    """Per-parent renormalisation: ``p[c] = p[parent] * w[c] / sum_{siblings} w``, root 1.

    Nodes must be stored parents-first. Vectorised per depth (a loop over depth levels only).

    Args:
        parent: int64 ``[N]``.
        weight: float ``[N]`` non-negative (unnormalised) weights of the nodes.
        depth: optional int64 ``[N]`` (computed from ``parent`` when absent).
    Returns:
        float64 ``[N]``; leaves sum to 1 and each internal node equals the sum of its children.
    """
    n = parent.shape[0]
    weight = np.asarray(weight, dtype=np.float64)
    prob = np.zeros(n)
    prob[ROOT] = 1.0
    if n == 1:
        return prob
    if depth is None:
        depth = np.zeros(n, dtype=np.int64)
        for _ in range(n):  # one level per vectorised hop; stops after max_depth + 1 hops
            new = np.concatenate([[0], depth[parent[1:]] + 1])
            if np.array_equal(new, depth):
                break
            depth = new
    par = np.maximum(parent, 0)
    sib_sum = np.bincount(par[1:], weights=weight[1:], minlength=n)
    for d in range(1, int(depth.max()) + 1):
        at = np.flatnonzero(depth == d)
        denom = sib_sum[par[at]]
        share = np.where(denom > 0, weight[at] / np.where(denom > 0, denom, 1.0), 0.0)
        prob[at] = prob[par[at]] * share
    return prob
