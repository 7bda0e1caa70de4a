"""Emergency braking guard: a constant-velocity check of the executed plan (any planner).

The contingency planners trust their predictions; when a prediction is wrong in the next second
(an oncoming car turning across the ego faster than forecast, a vehicle pulling out) the plan can
run into it before the next cycles recover. The guard is the automatic-emergency-braking layer of
a driving stack, applied identically to every planner (MIND, NN+CP, MB+CP) and switchable
(``planner.guard.enabled=false``) for ablations. Each cycle:

1. The executed plan (the planner's ``trajectory``, states every ``trajectory_dt_s``) is checked
   over ``horizon_s`` against every currently observed agent moved at constant velocity (heading
   kept), boxes overlapping with the ego box grown by ``margin_m`` on every side. ``t_plan`` is the
   first contact time (``inf``: none).
2. If the plan makes contact, the same path driven with an emergency deceleration
   ``decel_mps2`` from the current speed (positions and headings interpolated along the plan's
   path by arc length) is checked the same way: ``t_brake``.
3. If braking makes contact later than the plan or not at all (``t_brake > t_plan``), the guard
   replaces the planner's control by braking: jerk towards ``-decel_mps2`` within
   ``max_jerk_mps3`` over one ``control_period_s``, the planner's steering rate kept. Otherwise
   (e.g. an agent closing in from behind, where braking does not help) the plan is kept.

The check is vectorised over agents and time samples (one separating-axis test per
(agent, sample) pair, :func:`mind.metrics.collision.boxes_overlap`). Triggered cycles are flagged
(``PlanOutput.emergency_brake``) and counted per episode (``num_emergency_brakes``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from mind.core.geometry import boxes_overlap
from mind.core.interfaces import Observation, Planner, PlanOutput, StageTiming
from mind.core.state import S, U
from mind.planning.sanitize import sanitize_observation
from mind.types import BOX_SIZE_M, ObjectType, box_sizes
from mind.utils.validate import check_numeric_fields

STAGE_GUARD = "guard"


@dataclass(frozen=True)
class EmergencyBrakeConfig:
    """``conf/planner/guard/emergency.yaml`` (module docstring).

    Attributes:
        enabled: wrap the planner with the guard (off by default: the paper's planners have none;
            the guard ablation rows, ``planner=<name>_guard``, turn it on).
        horizon_s: look-ahead of the check (s), > 0.
        margin_m: ego box growth on every side (m), >= 0.
        decel_mps2: emergency deceleration (m/s²), > 0.
        max_jerk_mps3: most |jerk| of the braking control (m/s³), > 0.
        control_period_s: how long a control is held (one planning cycle, s), > 0.
        trajectory_dt_s: spacing of the planner's trajectory states (s), > 0.
        ego_length_m, ego_width_m: ego box (m); its centre lies ``ego_offset_m`` ahead of the
            state's ``(x, y)`` (the closed-loop task sets it from its simulator).
    """

    enabled: bool = False
    horizon_s: float = 1.0
    margin_m: float = 0.0
    decel_mps2: float = 6.0
    max_jerk_mps3: float = 30.0
    control_period_s: float = 0.1
    trajectory_dt_s: float = 0.2
    ego_length_m: float = BOX_SIZE_M[ObjectType.VEHICLE][0]
    ego_width_m: float = BOX_SIZE_M[ObjectType.VEHICLE][1]
    ego_offset_m: float = 0.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner guard")
        if not isinstance(self.enabled, bool):
            raise ValueError(f"planner guard.enabled must be true or false, got {self.enabled!r}")
        for f in fields(self):
            if f.name == "enabled":
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"planner guard.{f.name} must be a finite number, got {value!r}")
            if f.name == "margin_m" and value < 0:
                raise ValueError(f"planner guard.margin_m must be >= 0, got {value}")
            if f.name not in ("margin_m", "ego_offset_m") and value <= 0:
                raise ValueError(f"planner guard.{f.name} must be > 0, got {value}")


def first_contact_time(
    ego_xy: np.ndarray,
    ego_heading: np.ndarray,
    times_s: np.ndarray,
    ego_size: np.ndarray,
    agent_xy: np.ndarray,
    agent_vel: np.ndarray,
    agent_heading: np.ndarray,
    agent_size: np.ndarray,
) -> float:
    """First sample time at which the ego box meets a constant-velocity agent (``inf``: never).

    Args:
        ego_xy: ``[T, 2]`` ego box centres at ``times_s [T]`` (s from now); ego_heading ``[T]``;
            ego_size ``[2]`` (length, width).
        agent_xy, agent_vel: ``[A, 2]`` current box centres and velocities; agent_heading ``[A]``;
            agent_size ``[A, 2]``.
    """
    if len(agent_xy) == 0 or len(times_s) == 0:
        return math.inf
    pos = agent_xy[:, None, :] + agent_vel[:, None, :] * times_s[None, :, None]  # [A, T, 2]
    hit = boxes_overlap(
        ego_xy[None], ego_heading[None], ego_size, pos, np.broadcast_to(agent_heading[:, None], pos.shape[:2]),
        agent_size[:, None, :],
    ).any(axis=0)  # [T]
    return float(times_s[np.argmax(hit)]) if hit.any() else math.inf


def braked_along(path_xy: np.ndarray, path_heading: np.ndarray, speed_mps: float, decel_mps2: float,
                 times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses ``([T, 2], [T])`` at ``times_s`` when driving along a path (``[P, 2]`` points, ``[P]``
    headings; its first point is now) from ``speed_mps`` with constant deceleration to a stop."""
    speed = max(float(speed_mps), 0.0)
    t_stop = speed / decel_mps2
    t = np.minimum(times_s, t_stop)
    s = speed * t - 0.5 * decel_mps2 * t * t  # [T] arc length travelled
    seg = np.linalg.norm(np.diff(path_xy, axis=0), axis=-1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] <= 1e-9:
        return np.broadcast_to(path_xy[0], (len(times_s), 2)).copy(), np.full(len(times_s), path_heading[0])
    s = np.minimum(s, arc[-1])
    xy = np.stack([np.interp(s, arc, path_xy[:, 0]), np.interp(s, arc, path_xy[:, 1])], axis=-1)
    heading = np.interp(s, arc, np.unwrap(path_heading))
    return xy, heading


class EmergencyBrakeGuard:
    """Wraps a planner (anything with ``plan(Observation) -> PlanOutput``) with the guard.

    Args:
        inner: the planner.
        config: :class:`EmergencyBrakeConfig`.
    """

    def __init__(self, inner: Planner, config: EmergencyBrakeConfig) -> None:
        if not isinstance(config, EmergencyBrakeConfig):
            raise TypeError(f"planner guard must be an EmergencyBrakeConfig node, got {type(config).__name__}")
        self.inner = inner
        self.config = config
        self.name = getattr(inner, "name", type(inner).__name__)

    def reset(self) -> None:
        if hasattr(self.inner, "reset"):
            self.inner.reset()

    def __getattr__(self, item: str) -> Any:  # diagnostics of the wrapped planner (e.g. ``last``)
        if item in ("inner", "config"):
            raise AttributeError(item)
        return getattr(self.inner, item)

    def _ego_boxes(self, xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
        return xy + self.config.ego_offset_m * np.stack([np.cos(heading), np.sin(heading)], axis=-1)

    def check(self, obs: Observation, out: PlanOutput) -> tuple[float, float]:
        """``(t_plan, t_brake)``: first contact times of the plan and of braking along it (s)."""
        c = self.config
        traj = None if out.trajectory is None else np.asarray(out.trajectory, dtype=np.float64)
        tracks = obs.scenario.tracks
        others = tracks.valid[:, -1].copy()
        others[obs.scenario.ego_index] = False
        if traj is None or traj.ndim != 2 or len(traj) < 2 or not others.any() or not np.all(np.isfinite(traj)):
            return math.inf, math.inf
        times = np.arange(len(traj)) * c.trajectory_dt_s
        keep = (times > 0) & (times <= c.horizon_s + 1e-9)
        agent_xy = tracks.positions[others, -1]
        agent_vel = np.nan_to_num(tracks.velocities[others, -1])
        agent_heading = tracks.headings[others, -1]
        agent_size = box_sizes(tracks.object_types[others])
        size = np.array([c.ego_length_m, c.ego_width_m]) + 2.0 * c.margin_m
        yaw = traj[:, S.YAW]
        t_plan = first_contact_time(self._ego_boxes(traj[keep][:, [S.X, S.Y]], yaw[keep]), yaw[keep], times[keep], size,
                                    agent_xy, agent_vel, agent_heading, agent_size)
        if not math.isfinite(t_plan):
            return t_plan, math.inf
        ego = np.asarray(obs.ego_state, dtype=np.float64)
        path_xy = np.concatenate([ego[None, [S.X, S.Y]], traj[1:, [S.X, S.Y]]], axis=0)
        path_yaw = np.concatenate([[ego[S.YAW]], yaw[1:]])
        b_xy, b_yaw = braked_along(path_xy, path_yaw, ego[S.V], c.decel_mps2, times[keep])
        t_brake = first_contact_time(self._ego_boxes(b_xy, b_yaw), b_yaw, times[keep], size,
                                     agent_xy, agent_vel, agent_heading, agent_size)
        return t_plan, t_brake

    def plan(self, obs: Observation) -> PlanOutput:
        out = self.inner.plan(obs)
        t0 = time.perf_counter()
        t_plan, t_brake = self.check(sanitize_observation(obs)[0], out)
        brake = math.isfinite(t_plan) and t_brake > t_plan
        if brake:
            c = self.config
            accel = float(obs.ego_state[S.ACC])
            jerk = float(np.clip((-c.decel_mps2 - accel) / c.control_period_s, -c.max_jerk_mps3, c.max_jerk_mps3))
            control = np.asarray(out.control, dtype=np.float64).copy()
            control[U.JERK] = jerk
            out = replace(out, control=control, emergency_brake=True)
        timing = StageTiming(STAGE_GUARD, time.perf_counter() - t0)
        return replace(out, timings=(*out.timings, timing))
