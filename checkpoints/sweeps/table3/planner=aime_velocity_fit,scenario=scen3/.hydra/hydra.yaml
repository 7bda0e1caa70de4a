hydra:
  run:
    dir: outputs/${task_name}/${task.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/table3
    subdir: ${hydra.job.override_dirname}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 2
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: '1'
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      planner: mb_cp,nn_cp,aime, mb_cp_simple,mb_cp_guard,nn_cp_guard,aime_guard,mb_cp_margin,nn_cp_margin,aime_margin,
        nn_cp_input_budget,aime_input_budget,aime_cap,aime_velocity_fit,aime_prob_floor
      scenario: scen1,scen2,scen3,suite,suite_slow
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
    aggregate:
      _target_: mind.report.callbacks.AggregateTablesCallback
      spec:
      - table3
      - table3_ablations
      results_dir: results
      strict: false
      allow_dirty: false
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.mode=MULTIRUN
    task:
    - planner=aime_velocity_fit
    - scenario=scen3
    - experiment=table3
  job:
    name: evaluate
    chdir: false
    override_dirname: planner=aime_velocity_fit,scenario=scen3
    id: evaluate_67
    num: 67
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
    cwd: /tmp/work/t5/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /tmp/work/t5/main/conf
      schema: file
      provider: main
    - path: ''
      schema: mind-schema
      provider: mind-schema
    - path: ''
      schema: structured
      provider: schema
    output_dir: /tmp/work/t5/main/multirun/table3/planner=aime_velocity_fit,scenario=scen3
    choices:
      experiment: table3
      task: closed_loop
      sim@sim.synthetic: synthetic
      schema@sim.synthetic: mind.tasks.suite.SimSuite
      sim@sim.av2: av2_demos
      schema@sim.av2: mind.tasks.suite.SimSuite
      logger: null
      paths: default
      planner: aime_velocity_fit
      planner/base@planner: network_tree
      planner/mixin@planner: closed_loop
      planner/inputs: budget
      schema@planner.inputs: mind.planning.planners.InputBudget
      planner/guard: emergency
      schema@planner.guard: mind.planning.safety.EmergencyBrakeConfig
      planner/bridge: default
      schema@planner.bridge: mind.planning.planners.BridgeConfig
      planner/optim: ilqr
      schema@planner.optim: mind.planning.reward.ContingencyPlannerConfig
      planner/tree_closed_loop@planner.tree: aime
      planner/tree: aime
      schema@planner.tree: mind.tree.config.TreeConfig
      predictor: mind
      data: av2
      schema@data.av2: mind.data.sources.AV2Source
      schema@data.features: mind.data.features.FeatureConfig
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
