"""Immutable world state of the closed-loop simulator.

The ego state uses the planner's bicycle layout (:class:`mind.planning.dynamics.S`):
``[x, y, v, yaw, a, steer]`` in m, m, m/s, rad, m/s², rad. ``(x, y)`` is the ego box centre (the
point AV2 logs), and the kinematic bicycle is applied at that point, as the upstream simulator does.

Agents are kept in the scenario's track order (``A`` tracks, the ego row included and mirroring the
ego state) as a sliding window of the last ``H`` steps, the current step last, so an observation is
a pure function of the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mind.core.state import S


@dataclass(frozen=True)
class AgentWindow:
    """Agents over the last ``H`` steps (current step last).

    Attributes:
        positions: float64 ``[A, H, 2]`` box centres, metres, map frame.
        headings: float64 ``[A, H]`` radians.
        velocities: float64 ``[A, H, 2]`` m/s.
        valid: bool ``[A, H]`` (values where False are undefined, stored as 0).
    """

    positions: np.ndarray
    headings: np.ndarray
    velocities: np.ndarray
    valid: np.ndarray

    @property
    def num_agents(self) -> int:
        return int(self.positions.shape[0])

    @property
    def num_steps(self) -> int:
        return int(self.positions.shape[1])

    def push(self, positions: np.ndarray, headings: np.ndarray, velocities: np.ndarray, valid: np.ndarray) -> AgentWindow:
        """Window shifted by one step with the new current states ``[A, 2]``, ``[A]``, ``[A, 2]``, ``[A]``."""
        return AgentWindow(
            positions=np.concatenate([self.positions[:, 1:], positions[:, None]], axis=1),
            headings=np.concatenate([self.headings[:, 1:], headings[:, None]], axis=1),
            velocities=np.concatenate([self.velocities[:, 1:], velocities[:, None]], axis=1),
            valid=np.concatenate([self.valid[:, 1:], valid[:, None]], axis=1),
        )


@dataclass(frozen=True)
class FollowerState:
    """Longitudinal state of the path-following (reactive / scripted) agents.

    Attributes:
        s: float64 ``[N]`` arc length along each follower's path (m).
        v: float64 ``[N]`` speed along the path (m/s, >= 0).
        active: bool ``[N]`` the follower has taken over from its log.
        done: bool ``[N]`` the follower reached the end of its path (then invalid).
    """

    s: np.ndarray
    v: np.ndarray
    active: np.ndarray
    done: np.ndarray


@dataclass(frozen=True)
class WorldState:
    """The simulated world at one 10 Hz step.

    Attributes:
        step: scenario time index (10 Hz; 0 is the first logged step).
        ego: float64 ``[6]`` ego state ``[x, y, v, yaw, a, steer]``.
        agents: :class:`AgentWindow` over all tracks (ego row included).
        followers: :class:`FollowerState` of the path-following agents.
    """

    step: int
    ego: np.ndarray
    agents: AgentWindow
    followers: FollowerState

    @property
    def positions(self) -> np.ndarray:
        """Current agent centres ``[A, 2]``."""
        return self.agents.positions[:, -1]

    @property
    def headings(self) -> np.ndarray:
        """Current agent headings ``[A]``."""
        return self.agents.headings[:, -1]

    @property
    def velocities(self) -> np.ndarray:
        """Current agent velocities ``[A, 2]``."""
        return self.agents.velocities[:, -1]

    @property
    def valid(self) -> np.ndarray:
        """Current agent validity ``[A]``."""
        return self.agents.valid[:, -1]


def ego_pose_arrays(ego: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """``(position [2], heading, velocity [2])`` of an ego state ``[6]``."""
    v, yaw = float(ego[S.V]), float(ego[S.YAW])
    return ego[[S.X, S.Y]].copy(), yaw, np.array([v * np.cos(yaw), v * np.sin(yaw)])
