# The four public MIND closed-loop demos (../shared/av2_samples/README.md): ego handed over at
# 4.0 s with the demo's target speed; all other agents replay their logs.
defaults:
  - av2
  - _self_

scenarios:
  - _target_: mind.tasks.suite.ScenarioSetup
    scenario_id: 24520ce8-038f-4e5e-a455-8c06877504ab   # demo 1, miami, dense intersection
    target_speed_mps: 4.0
  - _target_: mind.tasks.suite.ScenarioSetup
    scenario_id: f4eaa49a-74a1-4829-81b2-052a650878c3   # demo 2, washington-dc, start from standstill
    target_speed_mps: 8.0
  - _target_: mind.tasks.suite.ScenarioSetup
    scenario_id: 08a8b0c9-f93f-4ade-bcaa-e5348aeca381   # demo 3, pittsburgh, ~10 m/s through an intersection
    target_speed_mps: 8.0
  - _target_: mind.tasks.suite.ScenarioSetup
    scenario_id: 624a047f-598b-4d2f-ba4b-27e6699896dc   # demo 4, austin, pedestrians
    target_speed_mps: 8.0
