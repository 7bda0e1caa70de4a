# Scenario tree -> trajectory-tree problems (mind.planning.planners.BridgeConfig). The tree is
# planned over 50 steps of 0.1 s (5 s); the iLQR runs at optim.ilqr.dynamics.dt_s (0.2 s: 25 steps)
# and takes each node's Gaussians at every second tree step (subsampled, not averaged).
_target_: mind.planning.planners.BridgeConfig
horizon_steps: 50
max_agents: 16              # nearest agents (to the ego-decision means) given to the iLQR
agent_radius_m: 40.0        # agents never closer than this to the ego decision are left out
route_behind_m: 10.0
route_ahead_m: 120.0
route_points: 48
cov_floor_m2: 1.0e-4
warm_start: true            # seed the iLQR with the previous cycle's plan, shifted by the elapsed time
overlay: true               # drawing data for render=true
overlay_ellipse_every_steps: 5
device: cpu
