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
# Chosen by experiment=tune_mb_cp (the procedure every planner is tuned with: 40 trials x
# (5 `tune` + 5 `tune_slow`) episodes on tune_both, conf/tuning/closed_loop.yaml), its best trial 28 at dc50049:
# results/tuning/tune_mb_cp.md. The _guard / _margin ablation rows inherit these values; mb_cp_simple
# keeps its own structure. The model values depart from ModelBasedConfig's defaults, which stay MARC's
# starting point:
model:
  hypotheses_per_key_agent: 2                 # default 3
  interaction_radius_m: 15.849565995117128    # default 10.0
  max_scenarios: 6                            # default 8
  branch_divergence_m: 1.3110867943798978     # default 1.0
optim:
  ilqr:
    costs:
      decision: 0.11713982919961984
      collision: 1601.2292300367687
  reward:
    lambda_safe: 1.3722916543935744
    lambda_eff: 1.7459699890138758
    cvar_alpha: 0.7361281196700417
