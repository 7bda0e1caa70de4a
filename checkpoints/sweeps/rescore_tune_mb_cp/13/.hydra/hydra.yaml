hydra:
  run:
    dir: outputs/${task_name}/${task.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/rescore_tune_mb_cp/13
    subdir: .
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    job_status:
      _target_: mind.report.callbacks.SweepStatusCallback
      fail_on_job_errors: ${fail_on_job_errors}
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.sweep.dir=multirun/rescore_tune_mb_cp/13
    - hydra.sweep.subdir=.
    - hydra.mode=MULTIRUN
    task:
    - +tuning=rescore
    - planner=mb_cp
    - planner.optim.ilqr.costs.decision=0.33599805265113697
    - planner.optim.ilqr.costs.collision=432.0612068723508
    - planner.optim.reward.lambda_safe=2.218441704269578
    - planner.optim.reward.lambda_eff=1.5709556624340952
    - planner.model.num_key_agents=4
    - planner.model.hypotheses_per_key_agent=2
    - planner.model.interaction_radius_m=19.151307811686195
    - planner.model.max_scenarios=8
    - planner.model.branch_divergence_m=1.4744565839719979
    - planner.optim.reward.cvar_alpha=0.6918273913854014
    - task.num_episodes=25
  job:
    name: evaluate
    chdir: false
    override_dirname: +tuning=rescore,planner.model.branch_divergence_m=1.4744565839719979,planner.model.hypotheses_per_key_agent=2,planner.model.interaction_radius_m=19.151307811686195,planner.model.max_scenarios=8,planner.model.num_key_agents=4,planner.optim.ilqr.costs.collision=432.0612068723508,planner.optim.ilqr.costs.decision=0.33599805265113697,planner.optim.reward.cvar_alpha=0.6918273913854014,planner.optim.reward.lambda_eff=1.5709556624340952,planner.optim.reward.lambda_safe=2.218441704269578,planner=mb_cp,task.num_episodes=25
    id: '0'
    num: 0
    config_name: evaluate
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys:
        - experiment
        - hydra.sweep.dir
        - results_dir
        - print_config
        - fail_on_job_errors
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /tmp/work/tp/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /tmp/work/tp/main/conf
      schema: file
      provider: main
    - path: ''
      schema: mind-schema
      provider: mind-schema
    - path: ''
      schema: structured
      provider: schema
    output_dir: /tmp/work/tp/main/multirun/rescore_tune_mb_cp/13
    choices:
      tuning: rescore
      experiment: null
      task: closed_loop
      sim@sim.synthetic: synthetic
      schema@sim.synthetic: mind.tasks.suite.SimSuite
      sim@sim.av2: av2_demos
      schema@sim.av2: mind.tasks.suite.SimSuite
      logger: null
      paths: default
      planner: mb_cp
      schema@planner.model: mind.planning.model_based.ModelBasedConfig
      planner/mixin@planner: closed_loop
      planner/guard: emergency
      schema@planner.guard: mind.planning.safety.EmergencyBrakeConfig
      planner/bridge: default
      schema@planner.bridge: mind.planning.planners.BridgeConfig
      planner/optim: ilqr
      schema@planner.optim: mind.planning.reward.ContingencyPlannerConfig
      predictor: mind
      data: synthetic
      schema@data.synthetic: mind.data.sources.SyntheticSource
      schema@data.features: mind.data.features.FeatureConfig
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
