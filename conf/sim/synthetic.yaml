# Closed loop on synthetic scenes: all vehicles are reactive IDM drivers on their generated
# paths; the ego is handed over at the last observed step (4.9 s) for a full 50-step history.
defaults:
  - av2
  - _self_

config:
  handover_time_s: 4.9
  episode_length_s: 10.9
  ego_box_offset_m: 0.0   # generated positions are box centres
agents:
  default_behavior: reactive
  # pedestrians too: they walk their generated paths and yield to the ego at crossings, as the
  # generator's pedestrians do at crosswalks (replayed, they would walk into the ego's side)
  reactive_types: [vehicle, bus, motorcyclist, cyclist, pedestrian]
