# Scenario-tree builder settings (mind.tree.config.TreeConfig; paper §IV, Alg. 1; DESIGN §5): the
# dataclass's fields with their defaults, which are AIME's (the upstream beta, check stride, delta and
# d_max; pruning by path probability and route deviation; merging by modality; the 6 s horizon). The
# presets (aime, ss, bf_srch) extend this file and state only where they differ; every field can be
# overridden from the command line, e.g. planner.tree.beta=5.
defaults:
  - /schema@_here_: mind.tree.config.TreeConfig
  - _self_
