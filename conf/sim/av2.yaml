# Closed-loop simulation on AV2 logs (DESIGN §7; mind.tasks.suite.SimSuite with its nodes config
# (SimConfig, route_match), agents (AgentsConfig, idm) and metrics, every field at its dataclass
# default, as upstream): the ego replays its log until config.handover_time_s and is then driven by
# the planner at 10 Hz until config.episode_length_s, its box centre config.ego_box_offset_m ahead of
# the logged position (AV2 logs the ego at its rear axle); every other track replays its log
# (non-reactive; reactive IDM drivers yield to the ego at crossings).
defaults:
  - /schema@_here_: mind.tasks.suite.SimSuite
  - _self_

_convert_: object   # nested lists of dataclasses stay dataclasses
