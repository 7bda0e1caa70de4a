"""Settings of the simulated agents: behaviours, scripted events and the IDM followers' parameters.

``AgentsConfig`` (``conf/sim/*.yaml``: ``agents``) gives the default behaviour per object type,
the :class:`IDMConfig` of every follower and per-track :class:`AgentSpec` overrides (behaviour
and scripts); what they mean in the simulation is described in :mod:`mind.sim.agents`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from mind.types import ObjectType
from mind.utils.validate import check_numeric_fields


class Behavior(str, Enum):
    REPLAY = "replay"
    REACTIVE = "reactive"
    ADVERSARIAL = "adversarial"


class Script(str, Enum):
    NONE = "none"
    SUDDEN_ACCEL = "sudden_accel"
    INTENTION_SWITCH = "intention_switch"
    RIGHT_OF_WAY = "right_of_way"


_MANEUVERS = ("straight", "left", "right")


def _positive(obj: object, keys: Sequence[str], name: str) -> None:
    for key in keys:
        value = getattr(obj, key)
        if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name}.{key}={value!r} must be a finite number > 0")


@dataclass(frozen=True)
class IDMConfig:
    """Intelligent Driver Model and path-following settings of the reactive agents.

    Attributes:
        desired_speed_mps: free-road speed; ``None`` uses each agent's largest logged speed
            (at least ``min_desired_speed_mps``).
        min_desired_speed_mps: lower bound of the per-agent desired speed (m/s).
        time_headway_s: desired time gap ``T`` (s).
        min_gap_m: jam distance ``s0`` (m).
        max_accel_mps2: maximum acceleration ``a`` (m/s²).
        comfort_decel_mps2: comfortable deceleration ``b`` (m/s²).
        max_decel_mps2: hard bound on braking (m/s²).
        exponent: free-road exponent ``delta``.
        lateral_threshold_m: an agent is on a follower's path when its centre is this close to it.
        lookahead_m: length of the path window searched for a leader (m).
        path_spacing_m: spacing of the logged points kept for the path (m).
        path_extension_m: straight extension of every path at both ends (m).
        path_points: vertices of every resampled path.
        param_jitter: relative std of per-agent random scaling of ``T``, ``a``, ``b`` (seeded).
        yield_to_ego: resolve path crossings with the ego's route by gap acceptance (module docstring).
        conflict_radius_m: a path point this close to the ego route is in the conflict zone (m).
        conflict_min_angle_deg: paths meeting the route at a smaller angle (same lane) are no conflict.
        critical_gap_s: the follower goes first only if it reaches the conflict this much before the ego.
        commit_decel_mps2: a follower that would need more than this to stop before the zone goes.
        stop_margin_m: where a yielding follower stops, before the conflict point (m).
        yield_range_m: the ego is only yielded to within this distance of the conflict point (m).
    """

    desired_speed_mps: float | None = None
    min_desired_speed_mps: float = 0.5
    time_headway_s: float = 1.5
    min_gap_m: float = 2.0
    max_accel_mps2: float = 1.5
    comfort_decel_mps2: float = 2.0
    max_decel_mps2: float = 8.0
    exponent: float = 4.0
    lateral_threshold_m: float = 1.8
    lookahead_m: float = 60.0
    path_spacing_m: float = 0.5
    path_extension_m: float = 100.0
    path_points: int = 320
    param_jitter: float = 0.0
    yield_to_ego: bool = True
    conflict_radius_m: float = 2.0
    conflict_min_angle_deg: float = 20.0
    critical_gap_s: float = 1.5
    commit_decel_mps2: float = 3.5
    stop_margin_m: float = 1.5
    yield_range_m: float = 50.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "IDMConfig")
        if not isinstance(self.yield_to_ego, bool):
            raise ValueError(f"IDMConfig.yield_to_ego={self.yield_to_ego!r} must be a bool")
        _positive(
            self,
            (
                "time_headway_s", "min_gap_m", "max_accel_mps2", "comfort_decel_mps2", "max_decel_mps2",
                "exponent", "lateral_threshold_m", "lookahead_m", "path_spacing_m", "path_extension_m",
                "min_desired_speed_mps", "conflict_radius_m", "conflict_min_angle_deg", "critical_gap_s",
                "commit_decel_mps2", "stop_margin_m", "yield_range_m",
            ),
            "IDMConfig",
        )
        if self.desired_speed_mps is not None:
            _positive(self, ("desired_speed_mps",), "IDMConfig")
        if not isinstance(self.path_points, int) or self.path_points < 8:
            raise ValueError(f"IDMConfig.path_points={self.path_points!r} must be an int >= 8")
        if not 0 <= self.param_jitter < 0.5:
            raise ValueError(f"IDMConfig.param_jitter={self.param_jitter} must be in [0, 0.5)")


@dataclass(frozen=True)
class AgentSpec:
    """Behaviour of one track.

    Attributes:
        track_id: the track's id in the scenario (AV2 ``track_id``).
        behavior: ``replay | reactive | adversarial``.
        script: adversarial script (``none`` unless ``behavior == adversarial``).
        trigger_time_s: scenario time at which the script starts (s).
        accel_mps2: scripted acceleration (m/s²).
        target_speed_mps: scripted top speed (m/s).
        maneuver: alternative path for ``intention_switch``: ``straight | left | right``.
    """

    track_id: str
    behavior: Behavior | str = Behavior.REACTIVE
    script: Script | str = Script.NONE
    trigger_time_s: float = 0.0
    accel_mps2: float = 3.0
    target_speed_mps: float = 10.0
    maneuver: str = "straight"

    def __post_init__(self) -> None:
        where = f"AgentSpec(track_id={self.track_id!r})"
        check_numeric_fields(self, where)
        try:
            object.__setattr__(self, "behavior", Behavior(self.behavior))
        except ValueError as err:
            raise ValueError(f"{where}.behavior={self.behavior!r}; expected one of {[b.value for b in Behavior]}") from err
        try:
            object.__setattr__(self, "script", Script(self.script))
        except ValueError as err:
            raise ValueError(f"{where}.script={self.script!r}; expected one of {[s.value for s in Script]}") from err
        object.__setattr__(self, "track_id", str(self.track_id))
        if (self.behavior == Behavior.ADVERSARIAL) != (self.script != Script.NONE):
            raise ValueError(f"{where}: behavior 'adversarial' needs a script and a script needs behavior 'adversarial'")
        if self.trigger_time_s < 0:
            raise ValueError(f"{where}.trigger_time_s={self.trigger_time_s} must be >= 0")
        _positive(self, ("accel_mps2", "target_speed_mps"), where)
        if self.maneuver not in _MANEUVERS:
            raise ValueError(f"{where}.maneuver={self.maneuver!r}; expected one of {list(_MANEUVERS)}")


@dataclass(frozen=True)
class AgentsConfig:
    """Behaviours of the non-ego tracks.

    Attributes:
        default_behavior: ``replay`` or ``reactive`` for every track without a spec.
        reactive_types: AV2 object-type names that ``default_behavior: reactive`` applies to (the
            others replay; pedestrians and static objects replay by default).
        idm: :class:`IDMConfig`.
        agents: per-track :class:`AgentSpec` overrides.
    """

    default_behavior: Behavior | str = Behavior.REPLAY
    reactive_types: tuple[str, ...] = ("vehicle", "bus", "motorcyclist", "cyclist")
    idm: IDMConfig = field(default_factory=IDMConfig)
    agents: tuple[AgentSpec, ...] = ()

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "default_behavior", Behavior(self.default_behavior))
        except ValueError as err:
            raise ValueError(f"AgentsConfig.default_behavior={self.default_behavior!r}; expected replay or reactive") from err
        if self.default_behavior == Behavior.ADVERSARIAL:
            raise ValueError("AgentsConfig.default_behavior cannot be 'adversarial' (scripts are per agent)")
        types = tuple(str(t) for t in self.reactive_types)
        for t in types:
            ObjectType.from_av2_name(t)
        object.__setattr__(self, "reactive_types", types)
        specs = tuple(self.agents)
        ids = [s.track_id for s in specs]
        if len(set(ids)) != len(ids):
            raise ValueError(f"AgentsConfig.agents lists a track id twice: {sorted(ids)}")
        object.__setattr__(self, "agents", specs)
