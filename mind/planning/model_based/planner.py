"""The MB+CP planner: the model-based scenario tree (:mod:`mind.planning.model_based`) as the tree
source of the same contingency planner as the network planners."""

from __future__ import annotations

from dataclasses import dataclass, replace

from mind.core.interfaces import Observation
from mind.planning.model_based.config import ModelBasedConfig
from mind.planning.model_based.lanes import lane_paths
from mind.planning.model_based.tree import model_based_tree
from mind.planning.planners.bridge import BridgeConfig
from mind.planning.planners.contingency import ContingencyTreePlanner
from mind.planning.planners.source import PlanContext, PlannerMemory
from mind.planning.reward import ContingencyPlannerConfig
from mind.tree.scenario_tree import ScenarioTree


@dataclass
class ModelBasedTreeSource:
    """:class:`~mind.planning.planners.source.TreeSource` of the MB+CP baseline (:mod:`mind.planning.model_based`)."""

    model: ModelBasedConfig

    name: str = "mb_cp"

    def __call__(self, obs: Observation, ctx: PlanContext) -> tuple[ScenarioTree, PlannerMemory]:
        mem = ctx.memory
        key = id(obs.scenario.map)
        if mem.map_key != key or mem.lane_paths is None:
            mem = replace(mem, map_key=key, map_tokens=None, lane_paths=lane_paths(obs.scenario.map.lanes, self.model))
        return model_based_tree(obs, ctx.route_xy, mem.lane_paths, self.model, ctx.horizon_steps), mem


class ModelBasedPlanner(ContingencyTreePlanner):
    """MB+CP: the model-based scenario tree (:mod:`mind.planning.model_based`) + the same contingency planner.

    Args:
        optim: :class:`~mind.planning.reward.ContingencyPlannerConfig` (``conf/planner/optim``).
        model: :class:`ModelBasedConfig`.
        bridge: :class:`~mind.planning.planners.BridgeConfig`.
        name: planner label.
    """

    def __init__(self, optim: ContingencyPlannerConfig, model: ModelBasedConfig | None = None,
                 bridge: BridgeConfig | None = None, name: str = "mb_cp") -> None:
        model = model if model is not None else ModelBasedConfig()
        if not isinstance(model, ModelBasedConfig):
            raise TypeError(f"planner model must be a ModelBasedConfig node, got {type(model).__name__}")
        super().__init__(ModelBasedTreeSource(model=model, name=name), optim, bridge, name)
