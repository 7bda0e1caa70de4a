# Scenario picture: python -m mind.viz.scene path=<scenario folder> out=<file.png>
defaults:
  - override hydra/job_logging: stdout
  - _self_

path: ???          # AV2-layout scenario folder (scenario_<id>.parquet + log_map_archive_<id>.json)
out: scene.png     # PNG written here
kind: null         # scenario kind; null derives it from the map (mind.data.scenario_kind.scenario_kind)
step: null         # time index drawn as "now"; null = last observed step

style:
  _target_: mind.viz.scene.SceneStyle
  figsize_in: 7.0
  dpi: 110
  margin_m: 25.0
  min_view_m: 60.0
  track_linewidth: 1.2
  show_lane_ids: false

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
