"""The planner interface every planner implements and the simulator calls (DESIGN §6-7).

A planner maps an :class:`Observation` (the history window, the exact ego state, its route and
target speed) to a :class:`PlanOutput` (the control held until the next cycle, the planned
trajectory, flags and timings). The closed-loop simulator (:mod:`mind.sim`) builds observations;
the planners (:mod:`mind.planning`) implement :class:`Planner`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from mind.core.geometry import Route

if TYPE_CHECKING:  # annotations only: the data layer sits above this one
    from mind.data.scenario import Scenario


@dataclass(frozen=True)
class Observation:
    """What a planner sees at one cycle.

    Attributes:
        scenario: the history window as a :class:`Scenario` (``H = history_steps`` steps, current
            step last, ``num_observed_steps = H``; the ego track is the simulated ego past). Steps
            before the log starts are invalid.
        ego_state: float64 ``[6]`` exact ego state ``[x, y, v, yaw, a, steer]``.
        route: ego route (target lane polyline).
        target_speed_mps: ego target speed.
        step: scenario step of "now"; time_s: its time in seconds.
    """

    scenario: Scenario
    ego_state: np.ndarray
    route: Route
    target_speed_mps: float
    step: int
    time_s: float


@dataclass(frozen=True)
class StageTiming:
    """Wall time of one named planner stage (s)."""

    name: str
    seconds: float


@dataclass(frozen=True)
class PlanOverlay:
    """Per-cycle drawing data (optional).

    Attributes:
        polylines: tuple of ``[P_i, 2]`` arrays (planned trajectory tree branches, predictions).
        polyline_weights: float ``[len(polylines)]`` in [0, 1] (e.g. branch probabilities; alpha).
        ellipse_centres: float ``[E, 2]``; ellipse_covs: float ``[E, 2, 2]`` positional Gaussians
            drawn as 2-sigma ellipses.
    """

    polylines: tuple[np.ndarray, ...] = ()
    polyline_weights: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ellipse_centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    ellipse_covs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))


@dataclass(frozen=True)
class PlanOutput:
    """A planner's answer.

    Attributes:
        control: float ``[2]`` ``[jerk (m/s³), steer_rate (rad/s)]`` applied until the next cycle.
        trajectory: float ``[T, 6]`` planned ego states (optional, for rendering).
        fallback: the planner used its fallback (safe braking) plan.
        timings: per-stage wall times reported by the planner.
        overlay: drawing data (optional).
        emergency_brake: an emergency guard replaced the plan's control by braking
            (:mod:`mind.planning.safety`).
        warnings: what degraded this cycle's plan, one line each (agents masked or dropped for
            non-finite states, an agent box touching the ego, a non-finite prediction;
            :mod:`mind.planning.sanitize`). Empty: a normal plan.
    """

    control: np.ndarray
    trajectory: np.ndarray | None = None
    fallback: bool = False
    timings: tuple[StageTiming, ...] = ()
    overlay: PlanOverlay | None = None
    emergency_brake: bool = False
    warnings: tuple[str, ...] = ()

    @property
    def flagged(self) -> bool:
        """The plan is not a normal one: a fallback, an emergency brake or a warning."""
        return self.fallback or self.emergency_brake or bool(self.warnings)


@runtime_checkable
class Planner(Protocol):
    """Anything that maps an observation to a control (MIND, NN+CP, MB+CP implement it)."""

    def plan(self, obs: Observation) -> PlanOutput: ...
