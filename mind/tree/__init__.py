"""Scenario trees: flat tree structure, interaction modality, AIME, single shot and brute force."""

from mind.tree.aime import build_aime_tree
from mind.tree.builder import Predictor, TreeResult, TreeStats, build_tree
from mind.tree.config import BranchRule, TreeConfig, tree_preset
from mind.tree.metrics import TreeMetrics, distinct_modalities, modality_coverage, tree_metrics
from mind.tree.modality import interaction_modality, merge_by_modality
from mind.tree.observation import (
    AgentHistory,
    FeatureObservationBuilder,
    ObservationBuilder,
    RootObservation,
    root_observation_from_scenario,
)
from mind.tree.scenario_tree import ScenarioTree, TreeError, TreeTrajectories
from mind.tree.search import build_bf_tree, build_ss_tree

__all__ = [
    "AgentHistory",
    "BranchRule",
    "FeatureObservationBuilder",
    "ObservationBuilder",
    "Predictor",
    "RootObservation",
    "ScenarioTree",
    "TreeConfig",
    "TreeError",
    "TreeMetrics",
    "TreeResult",
    "TreeStats",
    "TreeTrajectories",
    "build_aime_tree",
    "build_bf_tree",
    "build_ss_tree",
    "build_tree",
    "distinct_modalities",
    "interaction_modality",
    "merge_by_modality",
    "modality_coverage",
    "root_observation_from_scenario",
    "tree_metrics",
    "tree_preset",
]
