"""The network planners (MIND ``aime``, NN+CP ``nn_cp`` / ``ss``, ``bf_srch``): scenario trees from the
scene network (:func:`mind.tree.builder.build_tree`) under the planner's input budget, fed to the
contingency planner.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import torch

from mind.core.interfaces import Observation
from mind.data.features import FeatureConfig, build_map_tokens
from mind.model.map_cache import CachedMapPredictor
from mind.model.network import ScenePredictor
from mind.planning.planners.bridge import BridgeConfig
from mind.planning.planners.contingency import ContingencyTreePlanner
from mind.planning.planners.source import PlanContext, PlannerMemory
from mind.planning.reward import ContingencyPlannerConfig
from mind.tree.builder import Predictor, build_tree
from mind.tree.config import TreeConfig
from mind.tree.observation import root_observation_from_scenario
from mind.tree.scenario_tree import ScenarioTree
from mind.utils.validate import check_numeric_fields

logger = logging.getLogger(__name__)


@dataclass
class NetworkTreeSource:
    """Scenario trees from the scene network with :func:`mind.tree.builder.build_tree`.

    A :class:`~mind.model.network.ScenePredictor` is called through a
    :class:`~mind.model.map_cache.CachedMapPredictor` kept with the map's tokens in the planner's
    memory: each map token is encoded once per episode, not once per pseudo-observation and cycle.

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
            mem = replace(mem, map_key=key, map_tokens=build_map_tokens(obs.scenario.map, self.features),
                          map_predictor=None)
        if isinstance(self.predictor, ScenePredictor) and getattr(mem.map_predictor, "net", None) is not self.predictor:
            mem = replace(mem, map_predictor=CachedMapPredictor(self.predictor))
        root = root_observation_from_scenario(obs.scenario, self.features, route=ctx.route_xy, map_tokens=mem.map_tokens)
        cfg = self.tree if self.tree.horizon_steps >= ctx.horizon_steps else replace(self.tree, horizon_steps=ctx.horizon_steps)
        with torch.no_grad():
            result = build_tree(self.predictor if mem.map_predictor is None else mem.map_predictor, root, cfg)
        logger.debug("%s tree: %d nodes, %d leaves, %d network calls", cfg.name, result.tree.num_nodes,
                     result.tree.num_leaves, result.stats.total_network_calls)
        return result.tree, mem


@dataclass(frozen=True)
class InputBudget:
    """Caps on the network input of a planning cycle, applied over the network's feature settings.

    The network was trained with ``data.features``; a closed-loop planner may read a smaller
    neighbourhood (the nearest agents and map tokens are kept) because one scene evaluation costs
    about linearly in its tokens and a tree evaluates many. ``None`` keeps the network's value; the
    defaults keep the network's input (the paper's setting). The input-budget ablation rows
    (``planner=<aime|nn_cp>_input_budget``) cap it, each at the values of its study on the ``tune``
    seeds (``results/tuning/tune_<planner>_input_budget.md``).

    Attributes:
        max_agents: most agents (ego included), nearest first.
        max_lanes: most map tokens, nearest first.
    """

    max_agents: int | None = None
    max_lanes: int | None = None

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner inputs")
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
