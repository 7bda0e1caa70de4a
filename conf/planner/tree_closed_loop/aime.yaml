# MIND's closed-loop tree knobs, chosen with its weights by experiment=tune_aime and its second and
# third stages (trial 21 of the study at 1463967 on the planners' network, the best of the third stage of
# python -m mind.tasks.rescore: results/tuning/tune_aime.md, results/tuning/rescore_tune_aime.md,
# results/tuning/rescore_rescore_tune_aime.md; beta searched in its declared range [3, 15], delta in
# [0.26, 1.05], d_max in [1, 6]). Closed loop only: the open-loop tree task
# (conf/task/aime_effectiveness.yaml, Table II) selects planner/tree_closed_loop=none.
beta: 8.753372350630597
delta_rad: 0.7537790639413451
max_depth: 5
