# Emergency braking guard around the planner (mind/planning/safety.py), the same for every planner:
# each cycle the executed plan is checked over horizon_s against the observed agents moved at
# constant velocity; if it makes contact and braking along the same path makes contact later or
# not at all, the control brakes at decel_mps2. Off by default (the paper's bare planners); the
# guard ablation rows (planner=<aime|nn_cp|mb_cp>_guard) and planner.guard.enabled=true turn it on.
# Every field not stated here keeps mind.planning.safety.EmergencyBrakeConfig's default; each guard row
# sets its own horizon_s and margin_m, chosen for its planner by experiment=tune_guard
# (results/tuning/tune_<planner>_guard.md).
defaults:
  - /schema@_here_: mind.planning.safety.EmergencyBrakeConfig
  - _self_

# the plan's state spacing and the ego box follow the optimiser's; ego_offset_m is set per episode
# from the simulator's ego_box_offset_m by the closed-loop task
trajectory_dt_s: ${..optim.ilqr.dynamics.dt_s}
ego_length_m: ${..optim.ilqr.costs.ego_length_m}
ego_width_m: ${..optim.ilqr.costs.ego_width_m}
