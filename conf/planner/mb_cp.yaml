# Planner "mb_cp" (MB+CP baseline, MARC-style): model-based lane-following hypotheses per agent
# (constant velocity / IDM free road / yield speed profiles, covariance growing with time) and
# go / keep / yield ego policies, feeding the same contingency planner as MIND.
# See mind/planning/model_based/. No network is loaded.
# As MARC describes it: every agent that comes near an ego policy is a key agent (capped by count),
# the most probable combinations of their hypotheses are the scenarios, the trunk ends where the
# scenarios part, and a policy is scored by the CVaR of its scenarios' rewards. The fixed-branch,
# 2 x 2 hypotheses, expectation-scored version is planner=mb_cp_simple (an ablation row).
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
# MARC's structure at ModelBasedConfig's defaults and a CVaR over the worst half of the scenario
# mass: starting points until experiment=tune_mb_cp (conf/tuning/, tune seeds only) chooses them
# like every planner's own knobs
optim:
  reward:
    cvar_alpha: 0.5
