"""Numeric settings of the synthetic traffic generator."""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class SyntheticConfig:
    """Settings of :func:`mind.data.synthetic.generate_scenario` (all units SI).

    Scene sizes follow AV2 (agents per scene, ego excluded, static objects included).
    ``style_probs_*`` are the prior of the latent driving style (timid / normal / aggressive).
    """

    intersection_min_vehicles: int = 4
    intersection_max_vehicles: int = 12
    intersection_max_pedestrians: int = 4
    street_min_agents: int = 5
    street_max_agents: int = 15
    highway_min_vehicles: int = 10
    highway_max_vehicles: int = 30
    cyclist_prob: float = 0.3
    ramp_prob: float = 0.5
    lane_change_intent_prob: float = 0.3
    style_prob_timid: float = 0.25
    style_prob_normal: float = 0.5
    style_prob_aggressive: float = 0.25
    scored_radius_m: float = 40.0
    max_abs_accel_mps2: float = 6.0
    position_noise_m: float = 0.0
    max_attempts: int = 12
    frame_offset_m: float = 5000.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"SyntheticConfig.{f.name}: expected a number, got {value!r}")
            if value < 0:
                raise ValueError(f"SyntheticConfig.{f.name}: must be >= 0, got {value}")
        for lo, hi in (
            ("intersection_min_vehicles", "intersection_max_vehicles"),
            ("street_min_agents", "street_max_agents"),
            ("highway_min_vehicles", "highway_max_vehicles"),
        ):
            if getattr(self, lo) > getattr(self, hi):
                raise ValueError(f"SyntheticConfig.{lo}={getattr(self, lo)} exceeds {hi}={getattr(self, hi)}")
        if self.intersection_min_vehicles < 1 or self.street_min_agents < 2 or self.highway_min_vehicles < 1:
            raise ValueError(
                "SyntheticConfig: every family needs at least one other vehicle "
                "(intersection_min_vehicles >= 1, street_min_agents >= 2, highway_min_vehicles >= 1)"
            )
        if self.intersection_max_vehicles > 16:
            raise ValueError("SyntheticConfig.intersection_max_vehicles: at most 16 fit the approach lanes")
        if self.highway_max_vehicles > 40:
            raise ValueError("SyntheticConfig.highway_max_vehicles: at most 40 fit the road")
        if self.street_max_agents > 20:
            raise ValueError("SyntheticConfig.street_max_agents: at most 20 fit the street")
        for name in ("cyclist_prob", "ramp_prob", "lane_change_intent_prob"):
            if getattr(self, name) > 1:
                raise ValueError(f"SyntheticConfig.{name}: a probability, got {getattr(self, name)}")
        total = self.style_prob_timid + self.style_prob_normal + self.style_prob_aggressive
        if abs(total - 1.0) > 1e-6:
            raise ValueError(f"SyntheticConfig.style_prob_*: must sum to 1, got {total}")
        if self.max_abs_accel_mps2 < 5.0:
            raise ValueError("SyntheticConfig.max_abs_accel_mps2: drivers brake at up to 5 m/s^2; use >= 5")
        if self.max_attempts < 1:
            raise ValueError("SyntheticConfig.max_attempts: must be >= 1")

    @property
    def style_probs(self) -> tuple[float, float, float]:
        return (self.style_prob_timid, self.style_prob_normal, self.style_prob_aggressive)
