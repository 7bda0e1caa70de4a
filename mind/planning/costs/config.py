"""Settings of the MIND costs (``conf/planner/optim/ilqr.yaml``: ``ilqr.limits`` and ``ilqr.costs``).

:class:`KinematicLimits` (the soft limits, and the hard limits of the bicycle's clamp) and
:class:`CostWeights` (the weights and the ego footprint of :mod:`mind.planning.costs`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from scipy.stats import chi2

from mind.utils.validate import check_numeric_fields


def _check_finite(owner: str, key: str, value: float, *, positive: bool = False, nonneg: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{owner}.{key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{owner}.{key} must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise ValueError(f"{owner}.{key} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class KinematicLimits:
    """Soft kinematic limits (upstream: v in [0, 8] m/s, a in [-6, 4] m/s², steer ±0.2 rad)."""

    speed_min_mps: float = 0.0
    speed_max_mps: float = 8.0
    accel_min_mps2: float = -6.0
    accel_max_mps2: float = 4.0
    steer_max_rad: float = 0.2

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner limits")
        for f in fields(self):
            _check_finite("planner limits", f.name, getattr(self, f.name))
        if self.speed_min_mps >= self.speed_max_mps:
            raise ValueError("planner limits.speed_min_mps must be < limits.speed_max_mps")
        if not self.accel_min_mps2 < 0 < self.accel_max_mps2:
            raise ValueError("planner limits need accel_min_mps2 < 0 < accel_max_mps2")
        if self.steer_max_rad <= 0:
            raise ValueError(f"planner limits.steer_max_rad must be > 0, got {self.steer_max_rad}")


@dataclass(frozen=True)
class CostWeights:
    """Weights of the MIND costs (:mod:`mind.planning.costs`). Units make every term dimensionless."""

    route_lateral: float = 1.0  # 1/m²
    route_heading: float = 2.0  # 1/rad²
    speed: float = 1.0  # s²/m²
    accel: float = 0.2  # s⁴/m²
    jerk: float = 0.1  # s⁶/m²
    steer_rate: float = 5.0  # s²/rad²
    steer: float = 1.0  # 1/rad²
    lateral_accel: float = 0.1  # s⁴/m²
    limits: float = 100.0
    decision: float = 0.2  # gamma
    decision_min_std_m: float = 0.5
    collision: float = 200.0
    collision_violation_prob: float = 0.05  # p
    collision_margin_m: float = 0.0  # clearance: the agent's boundary ellipse / disc grows by this (m)
    ego_offset_m: float = 0.0  # ego box centre ahead of the state's (x, y) along the heading
    ego_length_m: float = 4.6  # ego box (mind.types.BOX_SIZE_M of a vehicle)
    ego_width_m: float = 1.9
    ego_circles: int = 3  # circles covering the ego box along its heading
    distance_eps: float = 1e-6  # added under the Mahalanobis square root (dimensionless)

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner costs")
        if isinstance(self.ego_circles, bool) or not isinstance(self.ego_circles, int) or not 1 <= self.ego_circles <= 8:
            raise ValueError(f"planner costs.ego_circles must be an int in [1, 8], got {self.ego_circles!r}")
        for f in fields(self):
            if f.name not in ("ego_circles", "ego_offset_m"):
                _check_finite("planner costs", f.name, getattr(self, f.name), nonneg=True)
        _check_finite("planner costs", "ego_offset_m", self.ego_offset_m)
        for key in ("jerk", "steer_rate", "decision_min_std_m", "ego_length_m", "ego_width_m", "distance_eps"):
            _check_finite("planner costs", key, getattr(self, key), positive=True)
        if not 0.0 < self.collision_violation_prob < 1.0:
            raise ValueError(
                f"planner costs.collision_violation_prob must be in (0, 1), got {self.collision_violation_prob}"
            )

    @property
    def ego_circle_offsets_m(self) -> tuple[float, ...]:
        """``d_c`` (``C`` values, m): circle centres ahead of the state's ``(x, y)`` along the heading."""
        n, length = self.ego_circles, self.ego_length_m
        return tuple(self.ego_offset_m + (c + 0.5) * length / n - 0.5 * length for c in range(n))

    @property
    def ego_circle_radius_m(self) -> float:
        """``r_ego`` (m): half-diagonal of one ``length / C x width`` sub-box, so the circles cover the box."""
        return 0.5 * math.hypot(self.ego_length_m / self.ego_circles, self.ego_width_m)

    @property
    def mahalanobis_bound(self) -> float:
        """``D_bnd = sqrt(chi2.ppf(1 - p, 2))`` (2-D position Gaussian)."""
        return float(math.sqrt(chi2.ppf(1.0 - self.collision_violation_prob, 2)))

