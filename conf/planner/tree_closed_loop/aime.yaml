# MIND's closed-loop tree knobs, chosen with its weights by experiment=tune_aime (best trial 26 at
# dc50049 on the planners' network: results/tuning/tune_aime.md; beta searched in its declared
# range [3, 15]). Closed loop only: the open-loop tree task (conf/task/aime_effectiveness.yaml, Table II)
# selects planner/tree_closed_loop=none.
beta: 6.114435679537509
delta_rad: 1.0239997491218356
max_depth: 5
