"""Scene tensors: the padded, masked, instance-centric network input (DESIGN §3.3).

Every field has the batch as its leading dimension ``B``. ``A`` agents (ego always at
index 0), ``H`` history steps, ``F`` future steps, ``L`` lanes, ``P`` points per lane,
``N = A + L`` tokens (agents first, then lanes). Positions are metres.

Frames:
- *scene frame*: the ego's pose at the current step (``origin`` gives it in the map frame).
- *local frame* of a token: its own pose (``agent_pose`` / ``lane_pose``, given in the scene
  frame). Agent histories, lane points and future targets are expressed in the local frame,
  so a rigid motion of the whole scene leaves them (and the RPEs) unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Final

import torch

AGENT_FEAT_DIM: Final[int] = 7  # x, y, cos(dyaw), sin(dyaw), vx, vy, valid  (local frame)
LANE_POINT_FEAT_DIM: Final[int] = 4  # x, y, dx, dy of each resampled centerline point (local frame)
# is_intersection, has_left_neighbor, has_right_neighbor, width_m, is_vehicle_lane, is_bike_lane,
# is_bus_lane, is_crosswalk (crosswalks are map tokens too; see mind.data.features.map_tokens)
LANE_ATTR_DIM: Final[int] = 8
RPE_DIM: Final[int] = 5  # cos(a1), sin(a1), cos(a2), sin(a2), distance (SIMPL-style)
ROUTE_FEAT_DIM: Final[int] = 2  # x, y of route points in the ego's local frame

# fields whose shape gives the sizes B, A, H, L, P, R, F (name, ndim, dims); checked first
_SIZE_FIELDS: Final[tuple[tuple[str, int, str], ...]] = (
    ("agent_hist", 4, "B, A, H, AGENT_FEAT_DIM"),
    ("lane_points", 4, "B, L, P, LANE_POINT_FEAT_DIM"),
    ("route_points", 3, "B, R, ROUTE_FEAT_DIM"),
    ("fut_pos", 4, "B, A, F, 2"),
)
_MASK_FIELDS: Final[tuple[str, ...]] = ("agent_mask", "lane_mask", "route_mask", "fut_valid", "scored_mask")
_INDEX_FIELDS: Final[tuple[str, ...]] = ("agent_type", "agent_track_index", "kind")


@dataclass(frozen=True)
class SceneInputs:
    """A batch of scenes.

    Attributes:
        agent_hist: float32 ``[B, A, H, AGENT_FEAT_DIM]`` history in each agent's local frame.
        agent_type: int64 ``[B, A]`` :class:`mind.types.ObjectType`.
        agent_pose: float32 ``[B, A, 3]`` (x, y, yaw) at the current step, scene frame.
        agent_mask: bool ``[B, A]`` real (non-padding) agent observed at the current step.
        agent_track_index: int64 ``[B, A]`` index into ``Scenario.tracks`` (``-1`` = padding).
        lane_points: float32 ``[B, L, P, LANE_POINT_FEAT_DIM]`` lane centerline, local frame.
        lane_attr: float32 ``[B, L, LANE_ATTR_DIM]``.
        lane_pose: float32 ``[B, L, 3]`` (x, y, yaw) of each lane token, scene frame.
        lane_mask: bool ``[B, L]``.
        rpe: float32 ``[B, N, N, RPE_DIM]`` relative pose embedding of token j seen from token i.
        route_points: float32 ``[B, R, ROUTE_FEAT_DIM]`` ego route ahead, ego local frame.
        route_mask: bool ``[B]`` whether a route command is given.
        fut_pos: float32 ``[B, A, F, 2]`` ground-truth future, agent local frame (zeros if unknown).
        fut_valid: bool ``[B, A, F]``.
        scored_mask: bool ``[B, A]`` agents that are scored (focal + scored tracks).
        origin: float64 ``[B, 3]`` scene frame (x, y, yaw) in the map frame.
        kind: int64 ``[B]`` index into ``list(ScenarioKind)``.
    """

    agent_hist: torch.Tensor
    agent_type: torch.Tensor
    agent_pose: torch.Tensor
    agent_mask: torch.Tensor
    agent_track_index: torch.Tensor
    lane_points: torch.Tensor
    lane_attr: torch.Tensor
    lane_pose: torch.Tensor
    lane_mask: torch.Tensor
    rpe: torch.Tensor
    route_points: torch.Tensor
    route_mask: torch.Tensor
    fut_pos: torch.Tensor
    fut_valid: torch.Tensor
    scored_mask: torch.Tensor
    origin: torch.Tensor
    kind: torch.Tensor

    @property
    def batch_size(self) -> int:
        return int(self.agent_hist.shape[0])

    @property
    def num_agents(self) -> int:
        return int(self.agent_hist.shape[1])

    @property
    def num_lanes(self) -> int:
        return int(self.lane_points.shape[1])

    def validate(self) -> SceneInputs:
        """Check every field's shape and the masks' dtype; raise ``ValueError`` naming the field.

        Sizes are read from ``agent_hist`` (``B, A, H``), ``lane_points`` (``L, P``),
        ``route_points`` (``R``) and ``fut_pos`` (``F``); ``N = A + L``. Masks must be bool, index
        fields (``agent_type``, ``agent_track_index``, ``kind``) integer. Only shapes and dtypes
        are read (no pass over the values), so the builders call it on every batch.

        Returns:
            ``self``.
        Raises:
            ValueError: ``SceneInputs.<field>: shape (...), expected [B, A, ...] = (...)``, or a
                field that is not a tensor or has the wrong dtype.
        """
        for f in fields(self):
            if not isinstance(getattr(self, f.name), torch.Tensor):
                raise ValueError(f"SceneInputs.{f.name}: expected a torch.Tensor, got {type(getattr(self, f.name)).__name__}")
        for name, ndim, dims in _SIZE_FIELDS:
            shape = tuple(getattr(self, name).shape)
            if len(shape) != ndim:
                raise ValueError(f"SceneInputs.{name}: shape {shape}, expected [{dims}]")
        b, a, h = self.agent_hist.shape[:3]
        lanes, p = self.lane_points.shape[1:3]
        r, f_steps = self.route_points.shape[1], self.fut_pos.shape[2]
        n = a + lanes
        expected = {
            "agent_hist": ("B, A, H, AGENT_FEAT_DIM", (b, a, h, AGENT_FEAT_DIM)),
            "agent_type": ("B, A", (b, a)),
            "agent_pose": ("B, A, 3", (b, a, 3)),
            "agent_mask": ("B, A", (b, a)),
            "agent_track_index": ("B, A", (b, a)),
            "lane_points": ("B, L, P, LANE_POINT_FEAT_DIM", (b, lanes, p, LANE_POINT_FEAT_DIM)),
            "lane_attr": ("B, L, LANE_ATTR_DIM", (b, lanes, LANE_ATTR_DIM)),
            "lane_pose": ("B, L, 3", (b, lanes, 3)),
            "lane_mask": ("B, L", (b, lanes)),
            "rpe": ("B, N, N, RPE_DIM", (b, n, n, RPE_DIM)),
            "route_points": ("B, R, ROUTE_FEAT_DIM", (b, r, ROUTE_FEAT_DIM)),
            "route_mask": ("B", (b,)),
            "fut_pos": ("B, A, F, 2", (b, a, f_steps, 2)),
            "fut_valid": ("B, A, F", (b, a, f_steps)),
            "scored_mask": ("B, A", (b, a)),
            "origin": ("B, 3", (b, 3)),
            "kind": ("B", (b,)),
        }
        for name, (dims, want) in expected.items():
            shape = tuple(getattr(self, name).shape)
            if shape != want:
                raise ValueError(f"SceneInputs.{name}: shape {shape}, expected [{dims}] = {want}")
        for name in _MASK_FIELDS:
            if getattr(self, name).dtype != torch.bool:
                raise ValueError(f"SceneInputs.{name}: dtype {getattr(self, name).dtype}, expected torch.bool")
        for name in _INDEX_FIELDS:
            dtype = getattr(self, name).dtype
            if dtype == torch.bool or dtype.is_floating_point or dtype.is_complex:
                raise ValueError(f"SceneInputs.{name}: dtype {dtype}, expected an integer dtype")
        return self

    def to(self, device: torch.device | str) -> SceneInputs:
        return SceneInputs(**{f.name: getattr(self, f.name).to(device) for f in fields(self)})

    def pin_memory(self) -> SceneInputs:
        """Page-locked copy (called by ``torch.utils.data.DataLoader(pin_memory=True)``)."""
        return SceneInputs(**{f.name: getattr(self, f.name).pin_memory() for f in fields(self)})

    def index(self, idx: torch.Tensor | slice) -> SceneInputs:
        """Select scenes along the batch dimension."""
        return SceneInputs(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})

    def replace(self, **changes) -> SceneInputs:
        return replace(self, **changes)
