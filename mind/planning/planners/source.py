"""What a scenario-tree source is: the interface every planner's tree source implements, what it
is given (:class:`PlanContext`) and what the planner carries between cycles (:class:`PlannerMemory`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from mind.core.interfaces import Observation
from mind.data.features import MapTokens
from mind.tree.scenario_tree import ScenarioTree


@dataclass(frozen=True)
class PlannerMemory:
    """Everything a planner carries from one cycle to the next.

    Attributes:
        map_key: identity of the map the cached tokens belong to (``None``: nothing cached).
        map_tokens: cached map tokens of that map (network planners).
        map_predictor: the network planners' predictor with that map's token encodings kept
            (:class:`mind.model.map_cache.CachedMapPredictor`), or ``None``.
        lane_paths: cached lane paths of that map (:class:`mind.planning.model_based.lanes.LanePaths`, MB+CP).
        warm_controls: float64 ``[T, 2]`` controls of the executed policy along its most probable
            path at the plan step, or ``None``.
        warm_time_s: scenario time at which ``warm_controls`` start.
        cycles: planning cycles so far.
    """

    map_key: int | None = None
    map_tokens: MapTokens | None = None
    map_predictor: Any = None
    lane_paths: Any = None
    warm_controls: np.ndarray | None = None
    warm_time_s: float = math.nan
    cycles: int = 0


@dataclass(frozen=True)
class PlanContext:
    """What a tree source gets besides the observation.

    Attributes:
        route_xy: float64 ``[P, 2]`` the ego route polyline, map frame.
        horizon_steps: tree horizon (0.1 s steps).
        memory: the planner's memory (sources may read / update the cached map part).
    """

    route_xy: np.ndarray
    horizon_steps: int
    memory: PlannerMemory


class TreeSource(Protocol):
    """Builds the scenario tree of one cycle (root scene frame = ego pose at the planning time)."""

    name: str

    def __call__(self, obs: Observation, ctx: PlanContext) -> tuple[ScenarioTree, PlannerMemory]: ...
