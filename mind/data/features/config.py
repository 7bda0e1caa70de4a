"""Settings of the scene-tensor builder and the constants every feature module shares."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Final

import numpy as np

from mind.types import DT_S, NUM_FUTURE_STEPS, NUM_OBSERVED_STEPS, ObjectType, ScenarioKind
from mind.utils.validate import check_number

#: Bump whenever the feature definitions change: it is part of every cache key.
FEATURE_CODE_VERSION: Final[int] = 1
#: Agent type written into padding slots.
PAD_AGENT_TYPE: Final[int] = int(ObjectType.UNKNOWN)
#: Index of each scenario kind in ``SceneInputs.kind``.
KIND_INDEX: Final[dict[ScenarioKind, int]] = {k: i for i, k in enumerate(ScenarioKind)}
#: Distances are rounded to this many decimals (0.1 mm) before ordering, so ties break by index
#: identically whatever the rigid motion of the scene.
ORDER_DECIMALS: Final[int] = 4

_MINIMUM: Final[dict[str, int]] = {
    "max_agents": 1,
    "max_lanes": 1,
    "lane_points": 2,
    "history_steps": 1,
    "future_steps": 1,
    "route_points": 2,
    "route_match_stride": 1,
}
_POSITIVE: Final[tuple[str, ...]] = ("agent_radius_m", "lane_radius_m", "route_length_m", "route_match_max_dist_m", "dt_s")


@dataclass(frozen=True)
class FeatureConfig:
    """Settings of the scene-tensor builder (numbers in metres / steps).

    Attributes:
        max_agents: cap on agents per scene, ego included.
        max_lanes: cap on map tokens (lanes + crosswalks) per scene.
        lane_points: points per resampled centerline (``P``).
        history_steps: history window ``H`` ending at the current step.
        future_steps: future window ``F`` after the current step.
        agent_radius_m: agents farther than this from the ego are dropped (scored ones kept).
        lane_radius_m: map tokens farther than this from the ego are dropped.
        include_crosswalks: add crosswalks as map tokens.
        route_points: points ``R`` of the route command.
        route_length_m: length of route ahead covered by the ``R`` points.
        route_match_stride: future steps between map-matched points for the route.
        route_match_max_dist_m: future points farther than this from every lane are not matched.
        route_heading_weight_m: map-matching cost of a heading mismatch, metres per unit of
            ``1 - cos(heading difference)``.
        velocity_from_positions: derive velocities from position differences instead of
            the tracks' velocities.
        dt_s: time step (s), used for finite-difference velocities.
    """

    max_agents: int = 64
    max_lanes: int = 160
    lane_points: int = 20
    history_steps: int = NUM_OBSERVED_STEPS
    future_steps: int = NUM_FUTURE_STEPS
    agent_radius_m: float = 150.0
    lane_radius_m: float = 100.0
    include_crosswalks: bool = True
    route_points: int = 20
    route_length_m: float = 100.0
    route_match_stride: int = 5
    route_match_max_dist_m: float = 8.0
    route_heading_weight_m: float = 5.0
    velocity_from_positions: bool = False
    dt_s: float = DT_S

    def __post_init__(self) -> None:
        for key, low in _MINIMUM.items():
            check_number(f"FeatureConfig.{key}", getattr(self, key), integer=True, ge=low)
            object.__setattr__(self, key, int(getattr(self, key)))
        for key in _POSITIVE:
            check_number(f"FeatureConfig.{key}", getattr(self, key), finite=True, gt=0)
            object.__setattr__(self, key, float(getattr(self, key)))
        check_number("FeatureConfig.route_heading_weight_m", self.route_heading_weight_m, ge=0)
        object.__setattr__(self, "route_heading_weight_m", float(self.route_heading_weight_m))
        for key in ("include_crosswalks", "velocity_from_positions"):
            if not isinstance(getattr(self, key), bool):
                raise ValueError(f"FeatureConfig.{key}: must be true or false, got {getattr(self, key)!r}")

    def to_dict(self) -> dict[str, int | float | bool]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def kind_index(kind: ScenarioKind | str | int) -> int:
    """Index of ``kind`` (enum, name or index) in ``SceneInputs.kind`` (:data:`KIND_INDEX`)."""
    if isinstance(kind, (int, np.integer)) and not isinstance(kind, bool):
        if not 0 <= int(kind) < len(KIND_INDEX):
            raise ValueError(f"kind index {kind} outside [0, {len(KIND_INDEX)})")
        return int(kind)
    return KIND_INDEX[ScenarioKind.parse(kind)]
