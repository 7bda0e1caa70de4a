# Emergency braking guard around the planner (mind/planning/safety.py), the same for every planner:
# each cycle the executed plan is checked over horizon_s against the observed agents moved at
# constant velocity; if it makes contact and braking along the same path makes contact later or
# not at all, the control brakes at decel_mps2. planner.guard.enabled=false: the bare planner.
_target_: mind.planning.safety.EmergencyBrakeConfig
enabled: true
horizon_s: 1.0            # look-ahead (s); chosen on the tune seeds (results/tune_guard.md)
margin_m: 0.0             # ego box grown by this on every side (m)
decel_mps2: 6.0           # emergency deceleration (m/s^2)
max_jerk_mps3: 30.0       # the simulator's jerk bound
control_period_s: 0.1     # one 10 Hz planning cycle
trajectory_dt_s: ${..optim.ilqr.dynamics.dt_s}   # spacing of the plan's states
ego_length_m: ${..optim.ilqr.costs.ego_length_m}
ego_width_m: ${..optim.ilqr.costs.ego_width_m}
ego_offset_m: 0.0         # set per episode from the simulator's ego_box_offset_m by the closed-loop task
