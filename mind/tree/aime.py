"""AIME: Adaptive Interaction Modality Exploration (paper §IV, Alg. 1).

AIME is :func:`mind.tree.builder.build_tree` with the uncertainty branching rule, pruning and
merging by interaction modality, and abandonment at the depth bound. See the builder's module
docstring for the steps and :class:`~mind.tree.config.TreeConfig` for the settings.
"""

from __future__ import annotations

from mind.tree.builder import Predictor, TreeResult, build_tree
from mind.tree.config import BranchRule, TreeConfig
from mind.tree.observation import RootObservation


def aime_config(**overrides) -> TreeConfig:
    """The AIME settings of DESIGN §5 (beta 9, stride 2, delta pi/6, d_max 5, floor 1e-3, 10 m)."""
    values = dict(
        name="aime",
        branching=BranchRule.UNCERTAINTY,
        merge=True,
        abandon_at_max_depth=True,
    )
    values.update(overrides)
    return TreeConfig(**values)


def build_aime_tree(predictor: Predictor, root_obs: RootObservation, cfg: TreeConfig | None = None) -> TreeResult:
    """Build an AIME scenario tree (one network call per depth while the frontier fits a chunk).

    Args:
        predictor: ``forward(SceneInputs, use_route) -> JointPrediction``.
        root_obs: the planning-time observation.
        cfg: settings; ``None`` gives :func:`aime_config`. Must use the uncertainty rule.
    Returns:
        :class:`~mind.tree.builder.TreeResult` (tree + network calls and wall time per depth).
    """
    cfg = aime_config() if cfg is None else cfg
    if cfg.branching is not BranchRule.UNCERTAINTY:
        raise ValueError(f"tree.branching: AIME needs 'uncertainty', got {cfg.branching.value!r}")
    return build_tree(predictor, root_obs, cfg)
