"""Settings of the model-based prediction of the MB+CP baseline (``planner.model``,
:mod:`mind.planning.model_based`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from mind.utils.validate import check_numeric_fields


@dataclass(frozen=True)
class ModelBasedConfig:
    """Settings of the model-based prediction (``planner.model``; :mod:`mind.planning.model_based`).

    Attributes:
        agent_radius_m / max_agents: agents considered (nearest first).
        lane_points: points per resampled lane centerline.
        lane_match_radius_m / lane_heading_tol_rad: lane matching of an agent.
        path_depth: lanes per lane path (the start lane and ``path_depth - 1`` successor hops).
        max_paths_per_agent: lane paths kept per agent.
        max_paths_per_lane: lane paths enumerated per start lane (the rest are dropped).
        profile_probs: probabilities of the (constant velocity, IDM, yield) speed profiles.
        idm_desired_speed_mps / idm_max_accel_mps2: IDM free-road profile.
        yield_decel_mps2: deceleration of the agents' yield profile.
        sigma0_m / sigma_lon_growth_mps / sigma_lat_growth_mps: hypothesis standard deviations.
        num_key_agents / hypotheses_per_key_agent: scenario branching: at most ``num_key_agents``
            key agents, each with its ``hypotheses_per_key_agent`` most probable hypotheses.
        interaction_radius_m: 0: the key agents are the ``num_key_agents`` agents nearest to any
            ego policy; > 0 (MARC): every agent whose hypotheses come within this distance of an
            ego policy at the same time, nearest first, capped by ``num_key_agents``.
        max_scenarios: 0: every combination of the key agents' hypotheses is a scenario; > 0: the
            ``max_scenarios`` most probable combinations (renormalised).
        branch_step: trunk length in 0.1 s steps (``branch_divergence_m`` 0).
        branch_divergence_m: > 0 (MARC): the trunk ends at the first step at which the scenarios'
            key-agent means are more than this apart (the hypotheses become distinguishable), instead
            of ``branch_step``; 1 step at least, the horizon's last step at most.
        ego_go_accel_mps2 / ego_yield_decel_mps2: ego policies.
        ego_lane_change_s: > 0 (MARC): a lane-change policy onto each neighbour lane of the ego's lane
            that the map has, the change taking this long at the current speed; 0: none.
        ego_sigma0_m / ego_sigma_growth_mps: ego-decision standard deviation.
    """

    agent_radius_m: float = 60.0
    max_agents: int = 32
    lane_points: int = 20
    lane_match_radius_m: float = 2.5
    lane_heading_tol_rad: float = 0.8
    path_depth: int = 3
    max_paths_per_agent: int = 3
    max_paths_per_lane: int = 6
    profile_probs: tuple[float, float, float] = (0.4, 0.4, 0.2)
    idm_desired_speed_mps: float = 8.0
    idm_max_accel_mps2: float = 1.5
    yield_decel_mps2: float = 2.0
    sigma0_m: float = 0.3
    sigma_lon_growth_mps: float = 0.8
    sigma_lat_growth_mps: float = 0.25
    # MARC's structure (planner=mb_cp); the values are starting points until experiment=tune_mb_cp
    # chooses them; planner=mb_cp_simple states the simple form
    num_key_agents: int = 4
    hypotheses_per_key_agent: int = 3
    interaction_radius_m: float = 10.0
    max_scenarios: int = 8
    branch_step: int = 10
    branch_divergence_m: float = 1.0
    ego_go_accel_mps2: float = 1.0
    ego_yield_decel_mps2: float = 2.0
    ego_lane_change_s: float = 3.0
    ego_sigma0_m: float = 0.5
    ego_sigma_growth_mps: float = 0.5

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner model")
        object.__setattr__(self, "profile_probs", tuple(float(p) for p in self.profile_probs))
        ints = ("max_agents", "lane_points", "path_depth", "max_paths_per_agent", "max_paths_per_lane",
                "num_key_agents", "hypotheses_per_key_agent", "branch_step", "max_scenarios")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "profile_probs":
                if len(value) != 3 or min(value) < 0 or sum(value) <= 0:
                    raise ValueError(f"planner model.profile_probs must be 3 numbers >= 0 with a positive sum, got {value}")
                continue
            if f.name in ints:
                low = 0 if f.name in ("num_key_agents", "max_scenarios") else (2 if f.name == "lane_points" else 1)
                if isinstance(value, bool) or not isinstance(value, int) or value < low:
                    raise ValueError(f"planner model.{f.name} must be an integer >= {low}, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"planner model.{f.name} must be a finite number >= 0, got {value!r}")
        for key in ("yield_decel_mps2", "idm_max_accel_mps2", "ego_go_accel_mps2", "ego_yield_decel_mps2", "sigma0_m",
                    "ego_sigma0_m", "idm_desired_speed_mps"):
            if getattr(self, key) <= 0:
                raise ValueError(f"planner model.{key} must be > 0, got {getattr(self, key)}")
