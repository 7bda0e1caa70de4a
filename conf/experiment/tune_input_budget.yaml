# @package _global_
# Choose the network input caps of the ablation rows planner=<aime|nn_cp>_input_budget (the nearest
# max_agents agents and max_lanes map tokens per scene evaluation; the network reads 64 / 160) on the
# tuning seeds, never on a Table III episode, for each planner on its own, by the grid procedure of
# conf/tuning/grid.yaml.
#   python evaluate.py -m experiment=tune_input_budget                                  # MIND
#   python evaluate.py -m experiment=tune_input_budget planner=nn_cp_input_budget       # NN+CP
#   python -m mind.report.tuning multirun/tune_aime_input_budget --out results/tuning   # the report
# The chosen values (the best score) go into conf/planner/<planner>_input_budget.yaml with a link.
defaults:
  - /tuning: grid
  - override /planner: aime_input_budget
  - _self_

hydra:
  sweeper:
    params:
      planner.inputs.max_agents: 16,32
      planner.inputs.max_lanes: 48,96
