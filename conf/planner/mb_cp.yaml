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
# Chosen by experiment=tune_mb_cp with the procedure every planner is tuned with, as revised at 1463967
# (README "Tuning procedure"): 40 trials x (5 `tune` + 5 `tune_slow`) episodes on tune_both
# (conf/tuning/closed_loop.yaml), objective avgSpd - 100 x collision share - rmsAcc; its 10 best trials
# scored again on 25 `rescore` + 25 `rescore_slow` unseen episodes, then the 2 best of those on
# 100 + 100 (python -m mind.tasks.rescore, conf/tuning/rescore.yaml): trial 25 of the study at 1463967,
# the best of the third stage (2.0 % collisions of 200): results/tuning/tune_mb_cp.md,
# results/tuning/rescore_tune_mb_cp.md and results/tuning/rescore_rescore_tune_mb_cp.md.
# The _guard / _margin ablation rows inherit these values; mb_cp_simple keeps its own structure. The
# model values depart from ModelBasedConfig's defaults, which stay MARC's starting point:
model:
  num_key_agents: 5                           # default 4
  hypotheses_per_key_agent: 2                 # default 3
  interaction_radius_m: 14.6183222868621      # default 10.0
  max_scenarios: 5                            # default 8
  branch_divergence_m: 1.8882395160170238     # default 1.0
optim:
  ilqr:
    costs:
      decision: 0.1966384026210377
      collision: 1505.8433790058978
  reward:
    lambda_safe: 12.765473326376975
    lambda_eff: 1.9542838137254774
    cvar_alpha: 0.7811916037689394
