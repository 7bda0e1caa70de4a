# Planner "mb_cp" (MB+CP baseline, MARC-style): model-based lane-following hypotheses per agent
# (constant velocity / IDM free road / yield speed profiles, covariance growing with time) and
# go / keep / yield ego policies, feeding the same contingency planner as MIND.
# See mind/planning/model_based/. No network is loaded.
defaults:
  - optim: ilqr
  - bridge: default
  - guard: emergency
  - mixin@_here_: closed_loop
  # the hypotheses' settings (mind.planning.model_based.ModelBasedConfig) at their defaults
  - /schema@model: mind.planning.model_based.ModelBasedConfig
  - _self_

_target_: mind.planning.model_based.ModelBasedPlanner
_partial_: true
name: mb_cp
optim:
  ilqr:
    costs:
      collision_margin_m: 0.75    # chosen in results/tuning/tune_collision_margin.md
