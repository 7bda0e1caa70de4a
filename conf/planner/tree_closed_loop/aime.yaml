# MIND's closed-loop tree settings over the AIME preset (planner=aime). Table II's open-loop study
# keeps the builder's own settings: experiment/table2 selects `none`.
# compute budget of a planning cycle: the 6 most probable scenarios branch per depth (on 2 CPU
# cores one pseudo-observation costs ~15-20 ms at any batch size)
max_branch_nodes: 6
# pseudo-observation velocities by one-step differences (the builders' default is a causal
# polynomial fit), chosen in results/tuning/tune_velocity_fit.md
velocity_window_steps: 1
velocity_fit_order: 1
# prune scenarios below 5 % path probability (a higher floor than the builder's default), chosen in
# results/tuning/tune_prob_floor.md
prob_floor: 0.05
