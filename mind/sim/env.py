"""Closed-loop environment: configuration and the pure step (the planner interface: :mod:`mind.core.interfaces`).

Time: the world advances in 10 Hz steps (the log rate). A planner is asked every
``SAMPLE_RATE_HZ / plan_rate_hz`` steps; its control ``[jerk, steer_rate]`` is held until the next
cycle and integrated with ``substep_s`` Euler sub-steps of the planner's kinematic bicycle
(:class:`mind.planning.dynamics.KinematicBicycle`), with the physical limits of
:class:`SimConfig` applied after every sub-step: steering and acceleration are clipped, the speed
is kept in ``[0, max_speed_mps]`` and, while it sits on a bound, the acceleration state is the
realised one (0) rather than the commanded one.

Episode time follows the upstream simulator: scenario time runs from 0 to ``episode_length_s``
(10 s); the ego replays its log until ``handover_time_s`` (4.0 s = step 40 on AV2) and is driven by
the planner from there. Because every agent replays its log before the handover, the simulation
starts directly at the handover step with the logged history. The ego starts from its logged
position, heading and speed with zero acceleration and steering.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import torch

from mind.core.geometry import Route
from mind.core.interfaces import Observation
from mind.core.state import S, U
from mind.data.scenario import Scenario, Tracks
from mind.planning.dynamics import BicycleConfig, KinematicBicycle
from mind.sim.agent_config import AgentsConfig
from mind.sim.agents import build_followers, follower_step, initial_follower_state
from mind.sim.route import MatchConfig, route_from_path
from mind.sim.state import AgentWindow, WorldState
from mind.types import (
    DT_S,
    MAX_JERK_MPS3,
    MAX_STEER_RATE_RADPS,
    NUM_OBSERVED_STEPS,
    SAMPLE_RATE_HZ,
    box_sizes,
)
from mind.utils.validate import check_numeric_fields

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimConfig:
    """Closed-loop simulation settings.

    Attributes:
        plan_rate_hz: planning frequency; must divide the 10 Hz log rate.
        substep_s: ego integration sub-step (s); must divide the 0.1 s world step.
        episode_length_s: scenario time at which the episode ends (s, from the first logged step).
        handover_time_s: scenario time at which the planner takes over the ego (s).
        target_speed_mps: default ego target speed (scenario overrides may change it).
        wheelbase_m: ego wheelbase (m).
        ego_box_offset_m: ego box centre ahead of the state's ``(x, y)`` (m). AV2 logs the ego at its
            rear axle (the ego-vehicle frame origin), about 1.4 m behind the box centre.
        history_steps: steps of history in an observation (current step included).
        max_speed_mps: ego speed bound (m/s).
        min_accel_mps2, max_accel_mps2: ego acceleration bounds (m/s²).
        max_steer_rad: ego steering bound (rad).
        max_jerk_mps3: bound on the commanded |jerk| (m/s³).
        max_steer_rate_radps: bound on the commanded |steer rate| (rad/s).
        observation_noise_m: std of Gaussian noise on observed agent positions (m; 0 = none; seeded).
        route_match: :class:`mind.sim.route.MatchConfig` for the ego route.
    """

    plan_rate_hz: float = 10.0
    substep_s: float = 0.02
    episode_length_s: float = 10.0
    handover_time_s: float = 4.0
    target_speed_mps: float = 8.0
    wheelbase_m: float = 2.8
    ego_box_offset_m: float = 1.4
    history_steps: int = NUM_OBSERVED_STEPS
    max_speed_mps: float = 20.0
    min_accel_mps2: float = -8.0
    max_accel_mps2: float = 5.0
    max_steer_rad: float = 0.6
    max_jerk_mps3: float = MAX_JERK_MPS3
    max_steer_rate_radps: float = MAX_STEER_RATE_RADPS
    observation_noise_m: float = 0.0
    route_match: MatchConfig = field(default_factory=MatchConfig)

    def __post_init__(self) -> None:
        check_numeric_fields(self, "SimConfig")
        for key in (
            "plan_rate_hz", "substep_s", "episode_length_s", "target_speed_mps", "wheelbase_m", "max_speed_mps",
            "max_accel_mps2", "max_steer_rad", "max_jerk_mps3", "max_steer_rate_radps",
        ):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"SimConfig.{key}={value!r} must be a finite number > 0")
        if not 0 <= self.ego_box_offset_m <= 5:
            raise ValueError(f"SimConfig.ego_box_offset_m={self.ego_box_offset_m} must be in [0, 5] m")
        if not self.min_accel_mps2 < 0:
            raise ValueError(f"SimConfig.min_accel_mps2={self.min_accel_mps2} must be < 0")
        if self.handover_time_s < 0 or self.handover_time_s >= self.episode_length_s:
            raise ValueError(
                f"SimConfig.handover_time_s={self.handover_time_s} must be in [0, episode_length_s="
                f"{self.episode_length_s})"
            )
        ratio = SAMPLE_RATE_HZ / self.plan_rate_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"SimConfig.plan_rate_hz={self.plan_rate_hz} must divide the {SAMPLE_RATE_HZ} Hz log rate")
        sub = DT_S / self.substep_s
        if abs(sub - round(sub)) > 1e-6:
            raise ValueError(f"SimConfig.substep_s={self.substep_s} must divide the world step {DT_S} s")
        for key in ("handover_time_s", "episode_length_s"):
            steps = getattr(self, key) / DT_S
            if abs(steps - round(steps)) > 1e-6:
                raise ValueError(f"SimConfig.{key}={getattr(self, key)} must be a multiple of {DT_S} s")
        if not isinstance(self.history_steps, int) or self.history_steps < 2:
            raise ValueError(f"SimConfig.history_steps={self.history_steps!r} must be an int >= 2")
        if self.observation_noise_m < 0:
            raise ValueError(f"SimConfig.observation_noise_m={self.observation_noise_m} must be >= 0")

    @property
    def handover_step(self) -> int:
        return int(round(self.handover_time_s / DT_S))

    @property
    def final_step(self) -> int:
        return int(round(self.episode_length_s / DT_S))

    @property
    def plan_every_steps(self) -> int:
        return int(round(SAMPLE_RATE_HZ / self.plan_rate_hz))

    @property
    def substeps(self) -> int:
        return int(round(DT_S / self.substep_s))


# ------------------------------------------------------------------------------------------------
# environment
# ------------------------------------------------------------------------------------------------


def ego_route(scenario: Scenario, from_step: int, cfg: MatchConfig | None = None) -> Route:
    """Ego route: the lanes the logged ego drives from ``from_step`` on (:mod:`mind.sim.route`)."""
    t = scenario.tracks
    e = scenario.ego_index
    steps = np.flatnonzero(t.valid[e])
    steps = steps[steps >= from_step]
    if len(steps) == 0:
        raise ValueError(f"{scenario.scenario_id}: the ego has no logged state at or after step {from_step}")
    return route_from_path(scenario.map.lanes, t.positions[e, steps], t.headings[e, steps], cfg)


class SimEnv:
    """Static data of one closed-loop episode and its pure step.

    Args:
        scenario: the scenario (log, map).
        config: :class:`SimConfig`.
        agents: :class:`AgentsConfig`.
        route: ego route (default: :func:`ego_route` from the handover step).
        target_speed_mps: ego target speed (default ``config.target_speed_mps``).
        seed: seeds IDM parameter jitter and observation noise.
    """

    def __init__(
        self,
        scenario: Scenario,
        config: SimConfig,
        agents: AgentsConfig,
        route: Route | None = None,
        target_speed_mps: float | None = None,
        seed: int = 0,
    ) -> None:
        self.scenario = scenario
        self.config = config
        self.agents_config = agents
        self.seed = int(seed)
        t = scenario.tracks
        h = config.handover_step
        e = scenario.ego_index
        if h >= t.num_steps or not t.valid[e, h]:
            raise ValueError(
                f"{scenario.scenario_id}: the ego has no logged state at the handover step {h} "
                f"(handover_time_s={config.handover_time_s})"
            )
        self.route = route if route is not None else ego_route(scenario, h, config.route_match)
        self.target_speed_mps = float(target_speed_mps if target_speed_mps is not None else config.target_speed_mps)
        if not self.target_speed_mps > 0:
            raise ValueError(f"{scenario.scenario_id}: target_speed_mps={self.target_speed_mps} must be > 0")
        rng = np.random.default_rng(self.seed)
        self.followers, self.is_follower = build_followers(scenario, agents, h, rng, ego_route=self.route)
        self.box_sizes = box_sizes(t.object_types)
        self.half_lengths = self.box_sizes[:, 0] / 2.0
        self._bicycle = KinematicBicycle(BicycleConfig(dt_s=config.substep_s, wheelbase_m=config.wheelbase_m))

    # -- state construction ----------------------------------------------------------------------
    def _log_at(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = self.scenario.tracks
        a = t.num_agents
        if 0 <= step < t.num_steps:
            return t.positions[:, step], t.headings[:, step], t.velocities[:, step], t.valid[:, step]
        return np.zeros((a, 2)), np.zeros(a), np.zeros((a, 2)), np.zeros(a, dtype=bool)

    def reset(self) -> WorldState:
        """World state at the handover step: the logged history window and the logged ego state."""
        t = self.scenario.tracks
        h = self.config.handover_step
        n_hist = self.config.history_steps
        steps = np.arange(h - n_hist + 1, h + 1)
        inside = (steps >= 0) & (steps < t.num_steps)
        idx = np.clip(steps, 0, t.num_steps - 1)
        pos = np.where(inside[None, :, None], t.positions[:, idx], 0.0)
        head = np.where(inside[None], t.headings[:, idx], 0.0)
        vel = np.where(inside[None, :, None], t.velocities[:, idx], 0.0)
        valid = t.valid[:, idx] & inside[None]
        e = self.scenario.ego_index
        ego = np.zeros(len(S))
        ego[[S.X, S.Y]] = t.positions[e, h]
        ego[S.YAW] = t.headings[e, h]
        ego[S.V] = min(float(np.linalg.norm(t.velocities[e, h])), self.config.max_speed_mps)
        window = AgentWindow(positions=pos, headings=head, velocities=vel, valid=valid)
        return WorldState(step=h, ego=ego, agents=window, followers=initial_follower_state(self.followers, h))

    # -- dynamics --------------------------------------------------------------------------------
    def ego_step(self, ego: np.ndarray, control: np.ndarray) -> np.ndarray:
        """Integrate the ego over one world step with the control held (module docstring)."""
        c = self.config
        u = np.array(
            [
                np.clip(control[U.JERK], -c.max_jerk_mps3, c.max_jerk_mps3),
                np.clip(control[U.STEER_RATE], -c.max_steer_rate_radps, c.max_steer_rate_radps),
            ]
        )
        x = torch.as_tensor(ego, dtype=torch.float64)
        ut = torch.as_tensor(u, dtype=torch.float64)
        for _ in range(c.substeps):  # a handful of sub-steps of one 6-vector
            x = self._bicycle.step(x, ut)
            x[S.STEER] = x[S.STEER].clamp(-c.max_steer_rad, c.max_steer_rad)
            x[S.ACC] = x[S.ACC].clamp(c.min_accel_mps2, c.max_accel_mps2)
            v = float(x[S.V])
            if v <= 0.0:
                x[S.V] = 0.0
                x[S.ACC] = x[S.ACC].clamp(min=0.0)
            elif v >= c.max_speed_mps:
                x[S.V] = c.max_speed_mps
                x[S.ACC] = x[S.ACC].clamp(max=0.0)
        out = x.numpy().copy()
        out[S.YAW] = (out[S.YAW] + np.pi) % (2 * np.pi) - np.pi
        return out

    def step(self, state: WorldState, control: np.ndarray) -> WorldState:
        """Pure world step ``step -> step + 1`` with the ego control ``[2]`` held over it."""
        control = np.asarray(control, dtype=np.float64)
        if control.shape != (2,) or not np.all(np.isfinite(control)):
            raise ValueError(f"step {state.step}: ego control must be 2 finite numbers, got {control!r}")
        nxt = state.step + 1
        pos, head, vel, valid = (np.array(x, copy=True) for x in self._log_at(nxt))
        f = self.followers
        fstate, fxy, fhead, fvel, fvalid = follower_step(
            f,
            state.followers,
            state.step,
            state.positions,
            state.velocities,
            state.valid,
            self.half_lengths,
            self.scenario.ego_index,
            self.agents_config.idm,
        )
        act = fstate.active
        rows = f.track_index[act]
        pos[rows], head[rows], vel[rows], valid[rows] = fxy[act], fhead[act], fvel[act], fvalid[act]
        ego = self.ego_step(state.ego, control)
        e = self.scenario.ego_index
        pos[e] = ego[[S.X, S.Y]]
        head[e] = ego[S.YAW]
        vel[e] = ego[S.V] * np.array([np.cos(ego[S.YAW]), np.sin(ego[S.YAW])])
        valid[e] = True
        pos = np.where(valid[:, None], pos, 0.0)
        vel = np.where(valid[:, None], vel, 0.0)
        head = np.where(valid, head, 0.0)
        return WorldState(step=nxt, ego=ego, agents=state.agents.push(pos, head, vel, valid), followers=fstate)

    def done(self, state: WorldState) -> bool:
        return state.step >= self.config.final_step

    # -- observation -----------------------------------------------------------------------------
    def history_scenario(self, state: WorldState) -> Scenario:
        """The state's history window as a :class:`Scenario` (current step last)."""
        sc = self.scenario
        w = state.agents
        h = w.num_steps
        steps = np.arange(state.step - h + 1, state.step + 1)
        ts = sc.timestamps_ns
        dt_ns = int(round(DT_S * 1e9))
        stamps = ts[0] + steps.astype(np.int64) * dt_ns
        pos = w.positions
        if self.config.observation_noise_m > 0:
            rng = np.random.default_rng([self.seed, state.step])
            noise = rng.normal(0.0, self.config.observation_noise_m, pos.shape)
            noise[sc.ego_index] = 0.0
            pos = np.where(w.valid[..., None], pos + noise, pos)
        tracks = Tracks(
            track_ids=sc.tracks.track_ids,
            object_types=sc.tracks.object_types,
            categories=sc.tracks.categories,
            positions=pos,
            headings=w.headings,
            velocities=w.velocities,
            valid=w.valid,
        )
        return Scenario(
            scenario_id=sc.scenario_id,
            city=sc.city,
            kind=sc.kind,
            timestamps_ns=stamps,
            tracks=tracks,
            map=sc.map,
            ego_index=sc.ego_index,
            focal_index=sc.focal_index,
            num_observed_steps=h,
        )

    def observe(self, state: WorldState) -> Observation:
        return Observation(
            scenario=self.history_scenario(state),
            ego_state=state.ego.copy(),
            route=self.route,
            target_speed_mps=self.target_speed_mps,
            step=state.step,
            time_s=state.step * DT_S,
        )
