"""Numeric settings of the synthetic traffic generator.

Every setting added after the first release defaults to the generator's original behaviour, so
``SyntheticConfig()`` gives exactly the scenes it always gave; the AV2-like world is the preset
``conf/data/synthetic_world/av2_like.yaml`` (see ``benchmarks/realism.py --preset``).
"""

from __future__ import annotations

from dataclasses import dataclass

from mind.utils.validate import check_numeric_fields


@dataclass(frozen=True)
class SyntheticConfig:
    """Settings of :func:`mind.data.synthetic.generate_scenario` (all units SI).

    Scene sizes follow AV2 (agents per scene, ego excluded, static objects included).
    ``style_probs_*`` are the prior of the latent driving style (timid / normal / aggressive).

    Traffic: ``*_desired_speed_mps`` is the desired speed of a normal-style driver of the family
    (timid / aggressive scale it by 0.85 / 1.12), ``cyclist_desired_speed_mps`` that of a normal
    cyclist (x 0.8 / 1.2), ``street_max_pedestrians`` the most walking pedestrians on a street.

    Scenery (:mod:`mind.data.synthetic.scenery`, placed after the simulation beside the lanes,
    never overlapping any agent): ``parked_vehicles_per_100m`` and ``static_objects_per_100m`` of
    curb, ``standing_pedestrians_per_100m`` of sidewalk, within ``scenery_radius_m`` of the ego's
    path, ``curb_gap_m`` between the outer lane edge and a parked box; a scenery object is
    observed while within ``view_range_m`` of the ego. ``sidewalk_walkers_per_100m`` of sidewalk
    are pedestrians walking along that sidewalk row (:func:`mind.data.synthetic.scenery.place_walkers`)
    at ``sidewalk_walker_speed_mps`` (per-walker std ``sidewalk_walker_speed_std_mps``, at least
    ``sidewalk_walker_min_speed_mps``), swaying
    sideways by ``sidewalk_walker_sway_m`` (amplitude) with period ``sidewalk_walker_sway_period_s``;
    with ``sidewalk_walker_turn_prob`` a walker turns off the sidewalk, away from the road.

    Partial tracks: each track but the ego's and the focal one is, with ``partial_track_prob``,
    observed only in one window of at least ``partial_track_min_s`` (objects entering or leaving
    the view, as AV2's track fragments).

    Tracker signature on the observed steps only (:mod:`mind.data.synthetic.tracker`; the
    future stays the clean ground truth; never on the ego): white position jitter
    ``tracker_position_jitter_m``, a smooth position drift whose speed has per-axis std
    ``tracker_drift_speed_mps`` and correlation time ``tracker_drift_time_s``, reported-velocity
    noise ``tracker_velocity_noise_mps`` (correlation time ``tracker_velocity_noise_time_s``) and
    a heading drift ``tracker_heading_drift_rad``, both at speeds above
    ``tracker_velocity_noise_full_mps`` (scaled down linearly below it; each track's
    amplitudes scaled by a log-uniform factor in ``[1 / tracker_track_spread,
    tracker_track_spread]``) and, per slow object (< 1 m/s), the chance
    ``tracker_heading_flip_prob`` that a run of its headings is reversed; a heading random walk
    at any speed whose per-step increments have std ``tracker_heading_jitter_rad`` (rad; per track
    scaled by a log-uniform factor in ``[1 / tracker_heading_jitter_spread,
    tracker_heading_jitter_spread]``), and ``tracker_cyclist_noise_scale`` (dimensionless)
    multiplying the position jitter and drift of cyclist and motorcyclist tracks;
    ``tracker_heading_jitter_moving_rad`` (rad; ``None``: the same at any speed) that walk's std at
    ``tracker_velocity_noise_full_mps`` and above (linear in speed from the one at rest),
    ``tracker_jitter_spread`` (a factor >= 1) an extra per-track log-uniform factor of the white
    jitter alone, and ``tracker_pedestrian_heading_jitter_rad`` / ``_spread`` (rad per step /
    factor; ``None``: pedestrians share the general heading walk) the pedestrians' own heading walk.
    ``lane_width_offset_m`` is added to every drawn lane width (intersection, street, highway).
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
    # traffic
    intersection_desired_speed_mps: float = 11.0
    street_desired_speed_mps: float = 10.0
    highway_desired_speed_mps: float = 27.0
    cyclist_desired_speed_mps: float = 5.0
    street_max_pedestrians: int = 3
    lane_width_offset_m: float = 0.0
    # scenery
    parked_vehicles_per_100m: float = 0.0
    static_objects_per_100m: float = 0.0
    standing_pedestrians_per_100m: float = 0.0
    sidewalk_walkers_per_100m: float = 0.0
    sidewalk_walker_speed_mps: float = 1.2
    sidewalk_walker_speed_std_mps: float = 0.2
    sidewalk_walker_min_speed_mps: float = 0.3
    sidewalk_walker_sway_m: float = 0.0
    sidewalk_walker_sway_period_s: float = 6.0
    sidewalk_walker_turn_prob: float = 0.0
    scenery_radius_m: float = 80.0
    curb_gap_m: float = 0.3
    view_range_m: float = 100.0
    # partial tracks
    partial_track_prob: float = 0.0
    partial_track_min_s: float = 1.0
    # tracker signature (observed steps)
    tracker_position_jitter_m: float = 0.0
    tracker_drift_speed_mps: float = 0.0
    tracker_drift_time_s: float = 1.0
    tracker_track_spread: float = 1.0
    tracker_velocity_noise_mps: float = 0.0
    tracker_velocity_noise_full_mps: float = 3.0
    tracker_velocity_noise_time_s: float = 0.5
    tracker_heading_drift_rad: float = 0.0
    tracker_heading_flip_prob: float = 0.0
    tracker_heading_jitter_rad: float = 0.0
    tracker_heading_jitter_spread: float = 1.0
    tracker_cyclist_noise_scale: float = 1.0
    tracker_heading_jitter_moving_rad: float | None = None
    tracker_jitter_spread: float = 1.0
    tracker_pedestrian_heading_jitter_rad: float | None = None
    tracker_pedestrian_heading_jitter_spread: float = 1.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "SyntheticConfig")
        if not -1.0 <= self.lane_width_offset_m <= 1.0:
            raise ValueError(f"SyntheticConfig.lane_width_offset_m: within [-1, 1] m, got {self.lane_width_offset_m}")
        for name in self.__dataclass_fields__:
            if name == "lane_width_offset_m":
                continue
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"SyntheticConfig.{name}: must be >= 0, got {value}")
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
        for name in ("cyclist_prob", "ramp_prob", "lane_change_intent_prob", "partial_track_prob",
                     "tracker_heading_flip_prob", "sidewalk_walker_turn_prob"):
            if getattr(self, name) > 1:
                raise ValueError(f"SyntheticConfig.{name}: a probability, got {getattr(self, name)}")
        total = self.style_prob_timid + self.style_prob_normal + self.style_prob_aggressive
        if abs(total - 1.0) > 1e-6:
            raise ValueError(f"SyntheticConfig.style_prob_*: must sum to 1, got {total}")
        if self.max_abs_accel_mps2 < 5.0:
            raise ValueError("SyntheticConfig.max_abs_accel_mps2: drivers brake at up to 5 m/s^2; use >= 5")
        if self.max_attempts < 1:
            raise ValueError("SyntheticConfig.max_attempts: must be >= 1")
        for name in ("intersection_desired_speed_mps", "street_desired_speed_mps", "highway_desired_speed_mps",
                     "cyclist_desired_speed_mps", "tracker_drift_time_s", "tracker_velocity_noise_full_mps",
                     "tracker_velocity_noise_time_s",
                     "scenery_radius_m", "view_range_m", "sidewalk_walker_speed_mps",
                     "sidewalk_walker_sway_period_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SyntheticConfig.{name}: must be > 0, got {getattr(self, name)}")
        if (self.tracker_heading_jitter_moving_rad or 0.0) > 0 and self.tracker_heading_jitter_rad <= 0:
            raise ValueError("SyntheticConfig.tracker_heading_jitter_moving_rad: needs tracker_heading_jitter_rad > 0 "
                             "(the heading walk it scales with speed)")
        for name in ("tracker_track_spread", "tracker_heading_jitter_spread", "tracker_jitter_spread",
                     "tracker_pedestrian_heading_jitter_spread"):
            if getattr(self, name) < 1:
                raise ValueError(f"SyntheticConfig.{name}: a factor >= 1, got {getattr(self, name)}")
        # one curb slot (SLOT_M in scenery) holds at most one parked vehicle or static object
        if self.parked_vehicles_per_100m + self.static_objects_per_100m > 15.0:
            raise ValueError("SyntheticConfig.parked_vehicles_per_100m + static_objects_per_100m: at most 15 "
                             "per 100 m of curb fit (6.5 m per parked box)")
        if self.sidewalk_walker_sway_m > 1.0:
            raise ValueError("SyntheticConfig.sidewalk_walker_sway_m: at most 1 m (the sidewalk row's half width)")
        if self.sidewalk_walkers_per_100m > 20.0:
            raise ValueError("SyntheticConfig.sidewalk_walkers_per_100m: at most 20 per 100 m of sidewalk (one per "
                             "5 m slot)")
        if self.standing_pedestrians_per_100m > 30.0:
            raise ValueError("SyntheticConfig.standing_pedestrians_per_100m: at most 30 per 100 m of sidewalk fit")

    @property
    def style_probs(self) -> tuple[float, float, float]:
        return (self.style_prob_timid, self.style_prob_normal, self.style_prob_aggressive)
