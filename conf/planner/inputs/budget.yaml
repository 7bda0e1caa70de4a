# Network input of a planning cycle (mind.planning.planners.InputBudget): the nearest agents and map
# tokens, capped below the network's data.features (64 / 160). One scene evaluation costs about
# linearly in its tokens and a tree evaluates many; at 5 s horizons the 32 nearest agents and 96
# nearest map tokens hold everything the planner reacts to. null keeps the network's value.
_target_: mind.planning.planners.InputBudget
max_agents: 32
max_lanes: 96
