# Qualitative experiments with adversarial agents (paper §VII, Fig. qual_exp_1) on the demo
# scenarios: reactive traffic plus scripted agents. Demo 1: the left-turning vehicle 71849 goes
# straight instead and accelerates; vehicle 71826 suddenly accelerates at 5.0 s. Demo 3: vehicle
# 69921 forces its right of way (accelerates into the conflict point ignoring the ego).
defaults:
  - av2
  - _self_

agents:
  default_behavior: reactive

scenarios:
  - _target_: mind.tasks.suite.ScenarioSetup
    scenario_id: 24520ce8-038f-4e5e-a455-8c06877504ab
    target_speed_mps: 4.0
    agents:
      - _target_: mind.sim.agent_config.AgentSpec
        track_id: "71849"
        behavior: adversarial
        script: intention_switch
        trigger_time_s: 4.0
        target_speed_mps: 9.0
      - _target_: mind.sim.agent_config.AgentSpec
        track_id: "71826"
        behavior: adversarial
        script: sudden_accel
        trigger_time_s: 5.0
        accel_mps2: 3.5
        target_speed_mps: 11.0
  - _target_: mind.tasks.suite.ScenarioSetup
    scenario_id: 08a8b0c9-f93f-4ade-bcaa-e5348aeca381
    target_speed_mps: 8.0
    agents:
      - _target_: mind.sim.agent_config.AgentSpec
        track_id: "69921"
        behavior: adversarial
        script: right_of_way
        trigger_time_s: 4.5
