"""Closed-loop driving metrics of one episode (paper §VII, Table III; DESIGN §7). Pure numpy.

Definitions (``T`` recorded ego states at ``dt_s`` spacing from the handover step on):

* ``avg_speed_mps`` (paper avgSpd): mean of the speed state ``v`` over the ``T`` states.
* ``max_abs_acc_mps2`` (maxAbsAcc): max ``|a|`` of the longitudinal acceleration state.
* ``rms_acc_mps2`` (rmsAcc): ``sqrt(mean(a^2))`` over the ``T`` states.
* ``max_abs_jerk_mps3``: max ``|a[k+1] - a[k]| / dt`` (the realised jerk of the acceleration state).
* ``comfort_share``: share of the ``T - 1`` intervals ``k`` with ``a[k+1]`` inside nuPlan's
  longitudinal-acceleration bounds ``[-4.05, 2.40]`` m/s² and ``|jerk_k| <= 4.13`` m/s³ (nuPlan's
  ego-comfort thresholds, evaluated here on raw finite differences, without nuPlan's filtering).
* collisions: oriented-box overlap (positive area, :mod:`mind.metrics.collision`) between the ego
  box and the box of any *valid* agent at any recorded step. The ego state's ``(x, y)`` is its rear
  axle (the AV2 ego-vehicle frame origin); its box centre lies ``ego_box_offset_m`` ahead along the
  heading. ``at_fault_collision``: heuristic — the ego is at fault for a contact when the contact
  point (mean of the corners inside the other box) lies in front of the ego's rear axle and the ego
  moved faster than ``moving_speed_mps``; a car hitting a stopped ego, or hitting it from behind, is
  therefore not the ego's fault.
* ``min_distance_m``: smallest exact box-to-box distance (0 in contact) to any valid agent.
* ``min_ttc_s``: smallest constant-velocity time-to-collision: both boxes are moved with their
  current velocities (headings kept) over ``ttc_horizon_s`` sampled every ``ttc_step_s``; the TTC
  of a pair is the first sample time at which the boxes overlap (0 when already in contact),
  ``inf`` when they never do within the horizon.
* ``progress_m``: arc length along the route between the projections of the first and last ego
  positions.
* planning latency median / 95th percentile (seconds) over the planning cycles, ``nan`` with none;
  ``num_fallbacks``: cycles in which the planner reported a fallback plan;
  ``num_emergency_brakes``: cycles in which the planner's emergency guard braked
  (:mod:`mind.planning.safety`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from mind.core.geometry import box_distance, boxes_overlap, contact_points
from mind.core.state import S
from mind.utils.validate import check_numeric_fields

if TYPE_CHECKING:  # pragma: no cover
    from mind.core.geometry import Route
    from mind.sim.runner import Episode


@dataclass(frozen=True)
class ComfortBounds:
    """nuPlan ego-comfort thresholds used by ``comfort_share``.

    Attributes:
        min_lon_accel_mps2: lower longitudinal acceleration bound (m/s²).
        max_lon_accel_mps2: upper longitudinal acceleration bound (m/s²).
        max_abs_lon_jerk_mps3: bound on ``|jerk|`` (m/s³).
    """

    min_lon_accel_mps2: float = -4.05
    max_lon_accel_mps2: float = 2.40
    max_abs_lon_jerk_mps3: float = 4.13

    def __post_init__(self) -> None:
        check_numeric_fields(self, "ComfortBounds")  # types before the range checks below
        if not self.min_lon_accel_mps2 < self.max_lon_accel_mps2:
            raise ValueError(
                f"ComfortBounds.min_lon_accel_mps2={self.min_lon_accel_mps2} must be below "
                f"max_lon_accel_mps2={self.max_lon_accel_mps2}"
            )
        if not self.max_abs_lon_jerk_mps3 > 0:
            raise ValueError(f"ComfortBounds.max_abs_lon_jerk_mps3={self.max_abs_lon_jerk_mps3} must be > 0")


@dataclass(frozen=True)
class DrivingMetricsConfig:
    """Settings of the safety metrics.

    Attributes:
        comfort: :class:`ComfortBounds`.
        ttc_horizon_s: look-ahead of the constant-velocity TTC (s).
        ttc_step_s: sampling step of the TTC look-ahead (s).
        moving_speed_mps: ego speed above which a contact can be the ego's fault.
    """

    comfort: ComfortBounds = field(default_factory=ComfortBounds)
    ttc_horizon_s: float = 5.0
    ttc_step_s: float = 0.1
    moving_speed_mps: float = 0.1

    def __post_init__(self) -> None:
        check_numeric_fields(self, "DrivingMetricsConfig")  # types before the range checks below
        for key in ("ttc_horizon_s", "ttc_step_s"):
            if not getattr(self, key) > 0:
                raise ValueError(f"DrivingMetricsConfig.{key}={getattr(self, key)} must be > 0")
        if self.moving_speed_mps < 0:
            raise ValueError(f"DrivingMetricsConfig.moving_speed_mps={self.moving_speed_mps} must be >= 0")


@dataclass(frozen=True)
class DrivingMetrics:
    """Per-episode driving metrics (module docstring for definitions; units in the names)."""

    num_steps: int
    duration_s: float
    avg_speed_mps: float
    max_abs_acc_mps2: float
    rms_acc_mps2: float
    max_abs_jerk_mps3: float
    comfort_share: float
    collision: bool
    num_collision_steps: int
    num_collided_agents: int
    at_fault_collision: bool
    first_collision_time_s: float
    min_distance_m: float
    min_ttc_s: float
    progress_m: float
    latency_median_s: float
    latency_p95_s: float
    num_fallbacks: int
    num_emergency_brakes: int = 0

    def as_dict(self) -> dict[str, float]:
        return {k: (float(v) if isinstance(v, (bool, int, float)) else v) for k, v in asdict(self).items()}


def comfort_metrics(acc: np.ndarray, dt_s: float, bounds: ComfortBounds) -> tuple[float, float]:
    """``(max |jerk| [m/s³], comfort share)`` of an acceleration sequence ``acc [T]`` (m/s²)."""
    if len(acc) < 2:
        return 0.0, 1.0
    jerk = np.diff(acc) / dt_s
    ok = (
        (acc[1:] >= bounds.min_lon_accel_mps2 - 1e-12)
        & (acc[1:] <= bounds.max_lon_accel_mps2 + 1e-12)
        & (np.abs(jerk) <= bounds.max_abs_lon_jerk_mps3 + 1e-12)
    )
    return float(np.abs(jerk).max()), float(ok.mean())


def ego_velocities(ego_states: np.ndarray) -> np.ndarray:
    """Map-frame velocity ``[T, 2]`` of ego states ``[T, 6]``."""
    v = ego_states[:, S.V]
    return np.stack([v * np.cos(ego_states[:, S.YAW]), v * np.sin(ego_states[:, S.YAW])], axis=-1)


def time_to_collision(
    ego_xy: np.ndarray,
    ego_heading: np.ndarray,
    ego_vel: np.ndarray,
    ego_size: np.ndarray,
    agent_xy: np.ndarray,
    agent_heading: np.ndarray,
    agent_vel: np.ndarray,
    agent_size: np.ndarray,
    horizon_s: float,
    step_s: float,
) -> np.ndarray:
    """Constant-velocity TTC of every ego/agent pair.

    Args:
        ego_xy ``[T, 2]``, ego_heading ``[T]``, ego_vel ``[T, 2]``, ego_size ``[2]``;
        agent_xy ``[A, T, 2]``, agent_heading ``[A, T]``, agent_vel ``[A, T, 2]``, agent_size ``[A, 2]``.
    Returns:
        float ``[A, T]`` seconds (``inf`` where no overlap within ``horizon_s``).
    """
    tau = np.arange(0.0, horizon_s + 1e-9, step_s)  # [K]
    e = ego_xy[None, :, None, :] + ego_vel[None, :, None, :] * tau[:, None]  # [1, T, K, 2]
    a = agent_xy[:, :, None, :] + agent_vel[:, :, None, :] * tau[:, None]  # [A, T, K, 2]
    hit = boxes_overlap(
        e, ego_heading[None, :, None], ego_size, a, agent_heading[:, :, None], agent_size[:, None, None, :]
    )  # [A, T, K]
    first = np.argmax(hit, axis=-1)
    return np.where(hit.any(-1), tau[first], np.inf)


def ego_box_overlaps(ego_states: np.ndarray, ego_size: np.ndarray, ego_box_offset_m: float, agent_xy: np.ndarray,
                     agent_heading: np.ndarray, agent_valid: np.ndarray, agent_size: np.ndarray) -> np.ndarray:
    """bool ``[A, T]``: agent ``a``'s box overlaps the ego's at step ``t`` (the collision test of
    :func:`driving_metrics`). The ego box (``ego_size`` ``[2]``) is centred ``ego_box_offset_m`` ahead
    of the state's ``(x, y)`` along its yaw; agents as in :func:`driving_metrics`."""
    ego_states = np.asarray(ego_states, dtype=np.float64)
    yaw = ego_states[:, S.YAW]
    centre = ego_states[:, [S.X, S.Y]] + ego_box_offset_m * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
    size_a = np.asarray(agent_size, dtype=np.float64)[:, None, :]
    return agent_valid & boxes_overlap(centre[None], yaw[None], np.asarray(ego_size, dtype=np.float64),
                                       agent_xy, agent_heading, size_a)


def driving_metrics(
    ego_states: np.ndarray,
    dt_s: float,
    ego_size: np.ndarray,
    agent_xy: np.ndarray,
    agent_heading: np.ndarray,
    agent_vel: np.ndarray,
    agent_valid: np.ndarray,
    agent_size: np.ndarray,
    ego_box_offset_m: float = 0.0,
    route: Route | None = None,
    latencies_s: np.ndarray | None = None,
    num_fallbacks: int = 0,
    config: DrivingMetricsConfig | None = None,
    num_emergency_brakes: int = 0,
) -> DrivingMetrics:
    """Metrics of one episode (module docstring).

    Args:
        ego_states: ``[T, 6]`` ego states ``[x, y, v, yaw, a, steer]`` at ``dt_s`` spacing.
        dt_s: time between states (s).
        ego_size: ``[2]`` ego (length, width) metres.
        ego_box_offset_m: ego box centre ahead of the state's ``(x, y)`` (its rear axle), metres.
        agent_xy: ``[A, T, 2]`` other agents' box centres (ego excluded); agent_heading ``[A, T]``;
            agent_vel ``[A, T, 2]`` m/s; agent_valid bool ``[A, T]``; agent_size ``[A, 2]``.
        route: ego route (for ``progress_m``; 0 without one).
        latencies_s: ``[C]`` planning wall times.
        num_fallbacks: planner fallbacks over the episode.
        num_emergency_brakes: emergency-guard cycles over the episode.
        config: :class:`DrivingMetricsConfig`.
    Returns:
        :class:`DrivingMetrics`.
    """
    cfg = config or DrivingMetricsConfig()
    ego_states = np.asarray(ego_states, dtype=np.float64)
    if ego_states.ndim != 2 or ego_states.shape[1] != len(S) or len(ego_states) == 0:
        raise ValueError(f"ego_states must be [T, {len(S)}] with T >= 1, got {ego_states.shape}")
    n = len(ego_states)
    if agent_xy.shape[:2] != agent_valid.shape or agent_valid.shape[1:] != (n,):
        raise ValueError(f"agent arrays {agent_xy.shape}/{agent_valid.shape} do not match {n} ego states")
    speed, acc = ego_states[:, S.V], ego_states[:, S.ACC]
    max_jerk, comfort = comfort_metrics(acc, dt_s, cfg.comfort)

    ego_yaw = ego_states[:, S.YAW]
    heading_u = np.stack([np.cos(ego_yaw), np.sin(ego_yaw)], axis=-1)
    rear_axle = ego_states[:, [S.X, S.Y]]
    ego_xy = rear_axle + ego_box_offset_m * heading_u  # box centres [T, 2]
    size_e = np.asarray(ego_size, dtype=np.float64)
    size_a = np.asarray(agent_size, dtype=np.float64)[:, None, :]
    overlap = ego_box_overlaps(ego_states, size_e, ego_box_offset_m, agent_xy, agent_heading, agent_valid, agent_size)
    if agent_valid.any():
        dist = box_distance(ego_xy[None], ego_yaw[None], size_e, agent_xy, agent_heading, size_a)
        min_dist = float(dist[agent_valid].min())
        ttc = time_to_collision(
            ego_xy, ego_yaw, ego_velocities(ego_states), size_e, agent_xy, agent_heading, agent_vel,
            np.asarray(agent_size, dtype=np.float64), cfg.ttc_horizon_s, cfg.ttc_step_s,
        )
        min_ttc = float(ttc[agent_valid].min())
    else:
        min_dist, min_ttc = math.inf, math.inf

    at_fault = False
    first_hit = math.nan
    if overlap.any():
        ai, ti = np.nonzero(overlap)
        c = contact_points(ego_xy[ti], ego_yaw[ti], size_e, agent_xy[ai, ti], agent_heading[ai, ti], size_a[ai, 0])
        ahead = np.sum((c - rear_axle[ti]) * heading_u[ti], axis=-1) > 0
        at_fault = bool(np.any(ahead & (speed[ti] > cfg.moving_speed_mps)))
        first_hit = float(ti.min() * dt_s)

    progress = 0.0
    if route is not None:
        s, _ = route.project(rear_axle[[0, -1]])
        progress = float(s[1] - s[0])

    lat = np.asarray(latencies_s if latencies_s is not None else [], dtype=np.float64)
    return DrivingMetrics(
        num_steps=n,
        duration_s=float((n - 1) * dt_s),
        avg_speed_mps=float(speed.mean()),
        max_abs_acc_mps2=float(np.abs(acc).max()),
        rms_acc_mps2=float(np.sqrt(np.mean(acc**2))),
        max_abs_jerk_mps3=max_jerk,
        comfort_share=comfort,
        collision=bool(overlap.any()),
        num_collision_steps=int(overlap.any(axis=0).sum()),
        num_collided_agents=int(overlap.any(axis=1).sum()),
        at_fault_collision=at_fault,
        first_collision_time_s=first_hit,
        min_distance_m=min_dist,
        min_ttc_s=min_ttc,
        progress_m=progress,
        latency_median_s=float(np.median(lat)) if len(lat) else math.nan,
        latency_p95_s=float(np.percentile(lat, 95)) if len(lat) else math.nan,
        num_fallbacks=int(num_fallbacks),
        num_emergency_brakes=int(num_emergency_brakes),
    )


def episode_metrics(episode: Episode, config: DrivingMetricsConfig | None = None) -> DrivingMetrics:
    """:func:`driving_metrics` of a simulated :class:`~mind.sim.runner.Episode` (ego row excluded
    from the agents)."""
    others = np.arange(len(episode.track_ids)) != episode.ego_index
    return driving_metrics(
        ego_states=episode.ego_states,
        dt_s=episode.dt_s,
        ego_size=episode.box_sizes[episode.ego_index],
        agent_xy=episode.agent_positions[others],
        agent_heading=episode.agent_headings[others],
        agent_vel=episode.agent_velocities[others],
        agent_valid=episode.agent_valid[others],
        agent_size=episode.box_sizes[others],
        ego_box_offset_m=episode.ego_box_offset_m,
        route=episode.route,
        latencies_s=episode.plan_latency_s,
        num_fallbacks=episode.num_fallbacks,
        config=config,
        num_emergency_brakes=episode.num_emergency_brakes,
    )
