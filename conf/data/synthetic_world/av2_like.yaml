# @package data.synthetic
# The AV2-like synthetic world (issue #19): the generator's settings moved towards the real
# Argoverse 2 statistics of benchmarks/realism.py (results/benchmarks/realism.md); every other
# setting at its mind.data.synthetic.SyntheticConfig default (the original world).
#   python train.py data=synthetic +data/synthetic_world=av2_like
#   python -m benchmarks.realism --preset av2_like
# AV2 is urban traffic: mostly intersections, few highways; slow, dense, half the vehicles parked.
defaults:
  - /schema@generator: mind.data.synthetic.SyntheticConfig
  - _self_

mix: [0.3, 1.5, 8.2]  # highway, street, intersection (data.synthetic.kinds)
generator:
  intersection_min_vehicles: 8
  intersection_max_vehicles: 16
  intersection_max_pedestrians: 8
  street_max_pedestrians: 5
  cyclist_prob: 0.8
  lane_width_offset_m: -0.4
  # urban speeds (m/s)
  intersection_desired_speed_mps: 6.5
  street_desired_speed_mps: 6.5
  highway_desired_speed_mps: 20.0
  cyclist_desired_speed_mps: 3.5
  # scenery beside the lanes
  parked_vehicles_per_100m: 4.5
  static_objects_per_100m: 1.5
  # track fragments
  partial_track_prob: 0.7
  # tracker signature on the observed steps
  tracker_position_jitter_m: 0.0005
  tracker_drift_speed_mps: 0.066
  tracker_drift_time_s: 3.0
  tracker_track_spread: 6.0
  tracker_velocity_noise_mps: 0.3
  tracker_velocity_noise_time_s: 2.0
  tracker_heading_drift_rad: 0.03
  # heading flips stay off (tracker_heading_flip_prob at its default 0: AV2's observed steps show
  # none); a parked car's heading wanders by ~3e-4 rad per step, a few tracks' by ~0.1
  # (heading_step_slow_rad); cyclists jitter more than cars
  tracker_heading_jitter_rad: 0.0006
  tracker_heading_jitter_spread: 60.0
  tracker_cyclist_noise_scale: 3.0
  # a moving object's heading wanders more than a parked one's (input/agent_hist/cos: AV2's
  # histories turn by ~12 deg at their 5 % quantile): 0.003 rad per step at 3 m/s and above
  tracker_heading_jitter_moving_rad: 0.003
  # a few tracks jitter by several cm (jitter_slow_m p95: 6 cm for AV2's vehicles, 9 cm for
  # pedestrians) while their drift stays small: the white jitter's own per-track factor in [1/15, 15]
  tracker_jitter_spread: 15.0
  # pedestrians: a standing one's heading holds (AV2 median 4e-5 rad per step), a walking one's
  # wanders, a few widely: 4e-5 rad per step times a per-track factor in [1/2000, 2000]
  tracker_pedestrian_heading_jitter_rad: 0.00004
  tracker_pedestrian_heading_jitter_spread: 2000.0
  # pedestrians walking along the sidewalks (AV2's walk at ~1.2 m/s beside the roads): 3 per 100 m,
  # 1.3 m/s (std 0.3, at least 1.2), a 3 cm sway with a 2 s period (gait; curvature and yaw rate)
  sidewalk_walkers_per_100m: 3.0
  sidewalk_walker_speed_mps: 1.3
  sidewalk_walker_speed_std_mps: 0.3
  sidewalk_walker_min_speed_mps: 1.2
  sidewalk_walker_sway_m: 0.03
  sidewalk_walker_sway_period_s: 2.0
  # one walker in ten turns off the sidewalk, away from the road (AV2's pedestrian histories turn:
  # 8 % of their steps lie > 25 deg off the current heading)
  sidewalk_walker_turn_prob: 0.1
