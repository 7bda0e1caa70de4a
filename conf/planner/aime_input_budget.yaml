# Ablation row "aime_input_budget": MIND reading at most the 32 nearest agents (ego included) and
# the 96 nearest map tokens per scene evaluation (mind.planning.planners.InputBudget), below the
# network's own data.features: one evaluation costs about linearly in its tokens and a tree evaluates
# many. The caps were set after MIND's failure in demo 24520ce8, an episode Table III reports: an
# ablation row only. Everything else as planner=aime.
defaults:
  - aime
  - _self_

name: aime_input_budget
inputs:
  max_agents: 32
  max_lanes: 96
