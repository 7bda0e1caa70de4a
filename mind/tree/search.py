"""Baseline scenario trees on the same code path as AIME (paper §VII-B, Table II).

* **SS** (single shot): one inference; every one of the ``K`` predicted scenes is an end node.
* **BF-SRCH** (brute-force search): every node branches every ``branch_interval_steps`` (1 s) down
  to ``max_depth`` (5), without merging or pruning by default: ``K^5 = 7776`` leaves for ``K = 6``.
  Each depth's thousands of pseudo-observations go through the network in chunks of
  ``chunk_size``.

Their settings are the presets ``conf/planner/tree/{ss,bf_srch}.yaml`` (:func:`mind.tree.config.tree_preset`).
"""

from __future__ import annotations

from mind.tree.builder import Predictor, TreeResult, build_tree
from mind.tree.config import BranchRule, TreeConfig, tree_preset
from mind.tree.observation import RootObservation


def build_ss_tree(predictor: Predictor, root_obs: RootObservation, cfg: TreeConfig | None = None) -> TreeResult:
    """Single-shot tree (one network call); ``cfg=None`` is the preset ``conf/planner/tree/ss.yaml``."""
    cfg = tree_preset("ss") if cfg is None else cfg
    if cfg.branching is not BranchRule.NONE:
        raise ValueError(f"tree.branching: SS needs 'none', got {cfg.branching.value!r}")
    return build_tree(predictor, root_obs, cfg)


def build_bf_tree(predictor: Predictor, root_obs: RootObservation, cfg: TreeConfig | None = None) -> TreeResult:
    """Brute-force-search tree (fixed-interval branching at every node); ``cfg=None`` is the preset
    ``conf/planner/tree/bf_srch.yaml``."""
    cfg = tree_preset("bf_srch") if cfg is None else cfg
    if cfg.branching is not BranchRule.FIXED:
        raise ValueError(f"tree.branching: BF-SRCH needs 'fixed', got {cfg.branching.value!r}")
    return build_tree(predictor, root_obs, cfg)
