"""Baseline scenario trees on the same code path as AIME (paper §VII-B, Table II).

* **SS** (single shot): one inference; every one of the ``K`` predicted scenes is an end node.
* **BF-SRCH** (brute-force search): every node branches every ``branch_interval_steps`` (1 s) down
  to ``max_depth`` (5), without merging or pruning by default: ``K^5 = 7776`` leaves for ``K = 6``.
  Each depth's thousands of pseudo-observations go through the network in chunks of
  ``chunk_size``.
"""

from __future__ import annotations

from mind.tree.builder import Predictor, TreeResult, build_tree
from mind.tree.config import BranchRule, TreeConfig
from mind.tree.observation import RootObservation


def ss_config(**overrides) -> TreeConfig:
    """Single shot: no branching, no merging, no pruning (exactly ``K`` leaves)."""
    values = dict(
        name="ss",
        branching=BranchRule.NONE,
        max_depth=1,
        merge=False,
        prob_floor=0.0,
        route_deviation_m=None,
    )
    values.update(overrides)
    return TreeConfig(**values)


def bf_srch_config(**overrides) -> TreeConfig:
    """Brute-force search: branch every 10 steps to depth 5, no merging, no pruning."""
    values = dict(
        name="bf_srch",
        branching=BranchRule.FIXED,
        branch_interval_steps=10,
        max_depth=5,
        abandon_at_max_depth=False,
        merge=False,
        prob_floor=0.0,
        route_deviation_m=None,
        chunk_size=256,
    )
    values.update(overrides)
    return TreeConfig(**values)


def build_ss_tree(predictor: Predictor, root_obs: RootObservation, cfg: TreeConfig | None = None) -> TreeResult:
    """Single-shot tree (one network call)."""
    cfg = ss_config() if cfg is None else cfg
    if cfg.branching is not BranchRule.NONE:
        raise ValueError(f"tree.branching: SS needs 'none', got {cfg.branching.value!r}")
    return build_tree(predictor, root_obs, cfg)


def build_bf_tree(predictor: Predictor, root_obs: RootObservation, cfg: TreeConfig | None = None) -> TreeResult:
    """Brute-force-search tree (fixed-interval branching at every node)."""
    cfg = bf_srch_config() if cfg is None else cfg
    if cfg.branching is not BranchRule.FIXED:
        raise ValueError(f"tree.branching: BF-SRCH needs 'fixed', got {cfg.branching.value!r}")
    return build_tree(predictor, root_obs, cfg)
