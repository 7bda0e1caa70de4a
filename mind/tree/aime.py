"""AIME: Adaptive Interaction Modality Exploration (paper §IV, Alg. 1).

AIME is :func:`mind.tree.builder.build_tree` with the uncertainty branching rule, pruning and
merging by interaction modality, and abandonment at the depth bound. See the builder's module
docstring for the steps and :class:`~mind.tree.config.TreeConfig` for the settings (its defaults
are AIME's, DESIGN §5).
"""

from __future__ import annotations

from mind.tree.builder import Predictor, TreeResult, build_tree
from mind.tree.config import BranchRule, TreeConfig, tree_preset
from mind.tree.observation import RootObservation


def build_aime_tree(predictor: Predictor, root_obs: RootObservation, cfg: TreeConfig | None = None) -> TreeResult:
    """Build an AIME scenario tree (one network call per depth while the frontier fits a chunk).

    Args:
        predictor: ``forward(SceneInputs, use_route) -> JointPrediction``.
        root_obs: the planning-time observation.
        cfg: settings; ``None`` gives the preset ``conf/planner/tree/aime.yaml``. Must use the uncertainty rule.
    Returns:
        :class:`~mind.tree.builder.TreeResult` (tree + network calls and wall time per depth).
    """
    cfg = tree_preset("aime") if cfg is None else cfg
    if cfg.branching is not BranchRule.UNCERTAINTY:
        raise ValueError(f"tree.branching: AIME needs 'uncertainty', got {cfg.branching.value!r}")
    return build_tree(predictor, root_obs, cfg)
