# Scenario picture: python -m mind.viz.scene path=<scenario folder> out=<file.png>
defaults:
  # figure style (mind.viz.scene.SceneStyle) at its dataclass defaults
  - /schema@style: mind.viz.scene.SceneStyle
  - override hydra/job_logging: stdout
  - _self_

path: ???          # AV2-layout scenario folder (scenario_<id>.parquet + log_map_archive_<id>.json)
out: scene.png     # PNG written here
kind: null         # scenario kind; null derives it from the map (mind.data.scenario_kind.scenario_kind)
step: null         # time index drawn as "now"; null = last observed step

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
