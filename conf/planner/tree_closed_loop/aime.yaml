# MIND's closed-loop tree knobs, chosen with its weights by experiment=tune_aime (best trial 21 at
# 47f9135 on the planners' network: results/tuning/tune_aime.md; beta at the upper end of its declared
# range [3, 15]). Closed loop only: the open-loop tree task (conf/task/aime_effectiveness.yaml, Table II)
# selects planner/tree_closed_loop=none.
beta: 14.954181784660586
delta_rad: 0.7779091987727035
max_depth: 6
