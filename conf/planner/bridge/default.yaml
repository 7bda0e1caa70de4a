# Scenario tree -> trajectory-tree problems (mind.planning.planners.BridgeConfig, every field at its
# default): the tree is planned over bridge.horizon_steps with the agents nearest to the ego-decision
# means; the iLQR runs at optim.ilqr.dynamics.dt_s and takes each node's Gaussians at the tree steps
# of its plan steps (subsampled, not averaged).
defaults:
  - /schema@_here_: mind.planning.planners.BridgeConfig
  - _self_
