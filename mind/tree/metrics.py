"""Scenario-tree metrics of Table II: modality coverage, scenario number, cost.

Coverage (DESIGN §5): the share of the reference tree's (BF-SRCH's) distinct interaction
modalities, over its leaves, that the method's leaves also contain. Both trees must be grown
from the same root observation (same agent columns) and compared with the same ``delta``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mind.tree.builder import TreeResult
from mind.tree.scenario_tree import ScenarioTree


def distinct_modalities(tree: ScenarioTree, delta_rad: float, agents: np.ndarray | None = None) -> np.ndarray:
    """The distinct leaf modality rows of ``tree``, int64 ``[U, A]`` (lexicographically sorted).

    Args:
        tree: the tree.
        delta_rad: quantisation factor delta.
        agents: optional bool ``[A]`` columns that count (e.g. agents near the ego); the others are
            set to class 0, so they never distinguish two modalities.
    """
    mods = tree.leaf_modalities(delta_rad)
    if agents is not None:
        mods = np.where(np.asarray(agents, dtype=bool)[None, :], mods, 0)
    if len(mods) == 0:
        return np.zeros((0, tree.num_agents), dtype=np.int64)
    return np.unique(mods, axis=0)


def modality_coverage(
    tree: ScenarioTree,
    reference: ScenarioTree | np.ndarray,
    delta_rad: float,
    agents: np.ndarray | None = None,
) -> float:
    """Share of ``reference``'s distinct leaf modalities found among ``tree``'s leaves, in [0, 1].

    Args:
        tree: the method's tree.
        reference: the reference tree, or its :func:`distinct_modalities` (computed once for
            several methods on the same root).
        delta_rad: quantisation factor delta.
        agents: optional bool ``[A]`` columns that count (see :func:`distinct_modalities`); a
            precomputed ``reference`` must have been computed with the same columns.
    Vectorised: rows are matched with one ``np.unique`` over both sets.
    """
    if isinstance(reference, ScenarioTree):
        if tree.num_agents != reference.num_agents or not np.array_equal(
            tree.agent_track_index, reference.agent_track_index
        ):
            raise ValueError("modality_coverage: the trees have different agent columns (different roots)")
        ref = distinct_modalities(reference, delta_rad, agents)
    else:
        ref = np.asarray(reference, dtype=np.int64)
        if ref.ndim != 2 or ref.shape[1] != tree.num_agents:
            raise ValueError(
                f"modality_coverage: reference modalities {ref.shape} do not match {tree.num_agents} agent columns"
            )
    if len(ref) == 0:
        raise ValueError("modality_coverage: the reference tree has no leaves")
    own = distinct_modalities(tree, delta_rad, agents)
    both = np.concatenate([ref, own], axis=0)
    _, inv = np.unique(both, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    found = np.isin(inv[: len(ref)], inv[len(ref) :])
    return float(found.mean())


@dataclass(frozen=True)
class TreeMetrics:
    """Per-tree numbers of one Table II job (slash-named in :meth:`as_records`).

    Attributes:
        method: builder name.
        num_leaves: scenarios (end nodes) in the tree.
        num_nodes: nodes including the root.
        max_depth: deepest node.
        network_calls: network calls made.
        nodes_predicted: pseudo-observations predicted.
        wall_time_s: build wall time (s).
        network_time_s: time inside the network (s).
        num_modalities: distinct leaf modalities.
        coverage: share of the reference tree's modalities covered (``nan`` without a reference).
    """

    method: str
    num_leaves: int
    num_nodes: int
    max_depth: int
    network_calls: int
    nodes_predicted: int
    wall_time_s: float
    network_time_s: float
    num_modalities: int
    coverage: float

    def as_records(self) -> dict[str, float]:
        """``{"tree/num_leaves": ..., "tree/coverage": ..., ...}``."""
        return {f"tree/{k}": float(v) for k, v in self.__dict__.items() if k != "method"}


def tree_metrics(
    result: TreeResult,
    delta_rad: float,
    reference: ScenarioTree | np.ndarray | None = None,
    agents: np.ndarray | None = None,
) -> TreeMetrics:
    """Numbers of a built tree, with coverage of ``reference`` (a tree or its modalities) when given.

    ``agents`` restricts the modality to some columns (see :func:`distinct_modalities`).
    """
    tree, stats = result.tree, result.stats
    return TreeMetrics(
        method=stats.method,
        num_leaves=tree.num_leaves,
        num_nodes=tree.num_nodes,
        max_depth=tree.max_depth,
        network_calls=stats.total_network_calls,
        nodes_predicted=int(sum(stats.nodes_predicted)),
        wall_time_s=stats.total_wall_time_s,
        network_time_s=float(sum(stats.network_time_s)),
        num_modalities=int(len(distinct_modalities(tree, delta_rad, agents))),
        coverage=modality_coverage(tree, reference, delta_rad, agents) if reference is not None else float("nan"),
    )
