# AV2 closed loop with reactive traffic: vehicles follow their logged paths with IDM speeds that
# respond to the ego and to other agents ahead on the path; pedestrians and static objects replay.
defaults:
  - av2
  - _self_

agents:
  default_behavior: reactive
