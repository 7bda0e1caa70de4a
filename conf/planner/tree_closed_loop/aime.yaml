# MIND's closed-loop tree knobs, chosen with its weights by experiment=tune_aime and its second stage
# (trial 12 at dc50049 on the planners' network, the best of python -m mind.tasks.rescore:
# results/tuning/tune_aime.md, results/tuning/rescore_tune_aime.md; beta searched in its declared
# range [3, 15]). Closed loop only: the open-loop tree task (conf/task/aime_effectiveness.yaml, Table II)
# selects planner/tree_closed_loop=none.
beta: 4.484179873343466
delta_rad: 0.8761713188455496
max_depth: 4
