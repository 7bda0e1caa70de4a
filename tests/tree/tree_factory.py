"""Constructed scenes and an analytic reference predictor for the scenario-tree tests.

* :func:`road_scenario`: a straight multi-lane road with agents at constant velocity, placed in
  the map frame by a rigid motion (so scene frames, pseudo-observation frames and the map frame
  all differ).
* :class:`ManeuverPredictor`: ``forward(SceneInputs, use_route) -> JointPrediction`` where mode
  ``k`` continues every agent's current velocity with acceleration ``accels[k]`` and yaw rate
  ``yaw_rates[k]``; sigma grows linearly in time (``sigma0 + sigma_rate[k] * t``), so covariances
  grow quadratically. A constructed reference with known answers, not a learned model.
* :class:`CountingPredictor`: wraps a predictor and records the batch size of every call.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from mind.data.batch import SceneInputs
from mind.data.scenario import Crosswalks, LaneGraph, Polylines, Scenario, ScenarioMap, Tracks
from mind.model.outputs import JointPrediction
from mind.types import DT_S, EGO_TRACK_ID, ObjectType, ScenarioKind, TrackCategory

LANE_OFFSETS_M = (-3.5, 0.0, 3.5)


def rigid(theta: float, offset: tuple[float, float]):
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    return rot, np.asarray(offset, dtype=np.float64)


def road_scenario(
    agents: list[tuple[float, float, float, float]],
    theta: float = 0.6,
    offset: tuple[float, float] = (1200.0, -340.0),
    num_steps: int = 110,
    current_step: int = 49,
) -> Scenario:
    """A straight 3-lane road along the road-frame x axis; agent ``i`` is at ``(x, y)`` now with velocity
    ``(vx, vy)`` (road frame), moving at constant velocity; agent 0 is the ego ("AV")."""
    rot, off = rigid(theta, offset)
    spec = np.asarray(agents, dtype=np.float64)  # [A, 4]
    a = len(spec)
    k = (np.arange(num_steps) - current_step) * DT_S  # [T]
    pos_road = spec[:, None, :2] + spec[:, None, 2:] * k[None, :, None]  # [A, T, 2]
    vel_road = np.broadcast_to(spec[:, None, 2:], pos_road.shape)
    positions = pos_road @ rot.T + off
    velocities = vel_road @ rot.T
    headings = np.broadcast_to(np.arctan2(spec[:, 3], spec[:, 2])[:, None] + theta, (a, num_steps)).copy()
    track_ids = np.array([EGO_TRACK_ID] + [f"agent-{i}" for i in range(1, a)], dtype=object)
    categories = np.full(a, int(TrackCategory.SCORED_TRACK))
    categories[0] = int(TrackCategory.UNSCORED_TRACK)
    if a > 1:
        categories[1] = int(TrackCategory.FOCAL_TRACK)
    tracks = Tracks(
        track_ids=track_ids,
        object_types=np.full(a, int(ObjectType.VEHICLE)),
        categories=categories,
        positions=positions,
        headings=headings,
        velocities=np.ascontiguousarray(velocities),
        valid=np.ones((a, num_steps), dtype=bool),
    )
    xs = np.linspace(-400.0, 400.0, 41)

    def line(y: float) -> np.ndarray:
        return np.stack([xs, np.full_like(xs, y)], -1) @ rot.T + off

    n = len(LANE_OFFSETS_M)
    lanes = LaneGraph(
        lane_ids=np.arange(100, 100 + n, dtype=np.int64),
        centerlines=Polylines.from_list([line(y) for y in LANE_OFFSETS_M]),
        left_boundaries=Polylines.from_list([line(y + 1.75) for y in LANE_OFFSETS_M]),
        right_boundaries=Polylines.from_list([line(y - 1.75) for y in LANE_OFFSETS_M]),
        is_intersection=np.zeros(n, dtype=bool),
        lane_types=np.zeros(n, dtype=np.int64),
        successors=np.zeros((0, 2), dtype=np.int64),
        predecessors=np.zeros((0, 2), dtype=np.int64),
        left_neighbors=np.array([1, 2, -1]),
        right_neighbors=np.array([-1, 0, 1]),
        left_mark_types=np.array(["DASHED_WHITE"] * n),
        right_mark_types=np.array(["DASHED_WHITE"] * n),
    )
    crosswalks = Crosswalks(ids=np.zeros(0, dtype=np.int64), edge1=np.zeros((0, 2, 2)), edge2=np.zeros((0, 2, 2)))
    return Scenario(
        scenario_id="tree-test-road",
        city="synthetic",
        kind=ScenarioKind.STREET,
        timestamps_ns=np.arange(num_steps, dtype=np.int64) * 100_000_000,
        tracks=tracks,
        map=ScenarioMap(lanes=lanes, crosswalks=crosswalks),
        ego_index=0,
        focal_index=1 if a > 1 else 0,
        num_observed_steps=current_step + 1,
    ).validate()


def road_route(theta: float = 0.6, offset: tuple[float, float] = (1200.0, -340.0), y: float = 0.0) -> np.ndarray:
    """The ego's route: the road-frame line ``y`` from x = -50 to 400, map frame."""
    rot, off = rigid(theta, offset)
    xs = np.linspace(-50.0, 400.0, 46)
    return np.stack([xs, np.full_like(xs, y)], -1) @ rot.T + off


class ManeuverPredictor(nn.Module):
    """Analytic K-mode predictor (see the module docstring). Outputs are in each agent's local frame."""

    def __init__(
        self,
        accels: list[float],
        yaw_rates: list[float],
        logits: list[float] | None = None,
        sigma0: float = 0.1,
        sigma_rate: list[float] | float = 1.0,
        num_steps: int = 60,
        dt_s: float = DT_S,
    ) -> None:
        super().__init__()
        k = len(accels)
        self.register_buffer("accels", torch.tensor(accels, dtype=torch.float64))
        self.register_buffer("yaw_rates", torch.tensor(yaw_rates, dtype=torch.float64))
        self.register_buffer("logits", torch.tensor(logits if logits is not None else [0.0] * k, dtype=torch.float32))
        rate = sigma_rate if isinstance(sigma_rate, list) else [sigma_rate] * k
        self.register_buffer("sigma_rate", torch.tensor(rate, dtype=torch.float64))
        self.sigma0, self.num_steps, self.dt_s = sigma0, num_steps, dt_s

    def sigma(self, steps: torch.Tensor) -> torch.Tensor:
        """sigma ``[K, F]`` at the given (1-based) steps."""
        return self.sigma0 + self.sigma_rate[:, None] * steps[None, :].double() * self.dt_s

    def forward(self, inputs: SceneInputs, use_route: bool = True, num_steps: int | None = None) -> JointPrediction:
        b, a = inputs.agent_mask.shape
        f = self.num_steps  # the whole horizon, whatever the caller reads (the protocol allows more)
        vel = inputs.agent_hist[:, :, -1, 4:6].double()  # [B, A, 2] local frame
        speed = vel.norm(dim=-1)
        yaw0 = torch.atan2(vel[..., 1], vel[..., 0])
        t = torch.arange(1, f + 1, dtype=torch.float64) * self.dt_s  # [F]
        yaw = yaw0[:, None, :, None] + self.yaw_rates[None, :, None, None] * t  # [B, K, A, F]
        spd = (speed[:, None, :, None] + self.accels[None, :, None, None] * t).clamp_min(0.0)
        step = torch.stack([spd * torch.cos(yaw), spd * torch.sin(yaw)], -1) * self.dt_s
        means = torch.cumsum(step, dim=3)  # [B, K, A, F, 2]
        sig = self.sigma(torch.arange(1, f + 1))  # [K, F]
        covs = (sig**2)[None, :, None, :, None, None] * torch.eye(2, dtype=torch.float64)
        covs = covs.expand(b, -1, a, -1, -1, -1)
        mask = inputs.agent_mask[:, None, :, None, None].double()
        return JointPrediction(
            means=(means * mask).float(),
            covs=covs.float().contiguous(),
            logits=self.logits[None].expand(b, -1).clone(),
        )


class CountingPredictor:
    """Records the batch size of every call of the wrapped predictor."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.batch_sizes: list[int] = []

    def __call__(self, inputs: SceneInputs, use_route: bool = True, num_steps: int | None = None) -> JointPrediction:
        self.batch_sizes.append(inputs.batch_size)
        return self.inner(inputs, use_route=use_route, num_steps=num_steps)
