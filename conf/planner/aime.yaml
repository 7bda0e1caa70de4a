# Planner "aime": MIND: AIME scenario tree of the scene network + contingency planning (paper §IV-V),
# in the paper's setting: the tree of Alg. 1 at the builder's defaults (uncapped), no clearance
# margin, no emergency guard, the network's full input. Each closed-loop extra is an ablation row
# of its own (planner=aime_<guard|margin|cap|velocity_fit|prob_floor|input_budget>); γ is one of its tuned
# weights, not an extra.
defaults:
  - tree: aime
  # its tuned tree knobs, for closed loop only (Table II selects none there: the builder's own settings)
  - tree_closed_loop@tree: aime
  - base@_here_: network_tree
  - _self_

name: aime
# Chosen by experiment=tune_aime with the procedure every planner is tuned with, as revised at 1463967
# (README "Tuning procedure"): 40 trials x (5 `tune` + 5 `tune_slow`) episodes on tune_both
# (conf/tuning/closed_loop.yaml), objective avgSpd - 100 x collision share - rmsAcc; its 10 best trials
# scored again on 25 `rescore` + 25 `rescore_slow` unseen episodes, then the 2 best of those on
# 100 + 100 (python -m mind.tasks.rescore, conf/tuning/rescore.yaml): trial 21 of the study at 1463967,
# the best of the third stage (2.5 % collisions of 200), on the planners' network:
# results/tuning/tune_aime.md (MIND's own knobs beta, delta and d_max searched beside the shared
# weights), results/tuning/rescore_tune_aime.md and results/tuning/rescore_rescore_tune_aime.md.
# Every aime_<extra> ablation row inherits them; the tree knobs are in planner/tree_closed_loop/aime.yaml.
optim:
  ilqr:
    costs:
      decision: 0.19562534256923325
      collision: 677.3172427790058
  reward:
    lambda_safe: 2.7449691920604455
    lambda_eff: 1.5408042915607427
