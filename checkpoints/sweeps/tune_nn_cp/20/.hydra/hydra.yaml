hydra:
  run:
    dir: outputs/${task_name}/${task.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${task_name}
    subdir: ${hydra.job.num}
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
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 0
      consider_prior: true
      prior_weight: 1.0
      consider_magic_clip: true
      consider_endpoints: false
      n_startup_trials: 10
      n_ei_candidates: 24
      multivariate: true
      warn_independent_sampling: false
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    direction: maximize
    storage: null
    study_name: tune_nn_cp
    n_trials: 40
    n_jobs: 2
    max_failure_rate: 0.25
    search_space: null
    params:
      planner.optim.ilqr.costs.decision: interval(0.0, 0.5)
      planner.optim.ilqr.costs.collision: tag(log, interval(200.0, 3000.0))
      planner.optim.reward.lambda_safe: tag(log, interval(1.0, 30.0))
      planner.optim.reward.lambda_eff: interval(0.1, 2.0)
    custom_search_space: null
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
    - hydra/launcher=joblib
    - hydra.launcher.n_jobs=2
    - hydra.mode=MULTIRUN
    task:
    - planner.optim.ilqr.costs.decision=0.12615784638963717
    - planner.optim.ilqr.costs.collision=543.1673834200102
    - planner.optim.reward.lambda_safe=5.515005556568886
    - planner.optim.reward.lambda_eff=0.4037650180932407
    - experiment=tune_nn_cp
  job:
    name: evaluate
    chdir: false
    override_dirname: planner.optim.ilqr.costs.collision=543.1673834200102,planner.optim.ilqr.costs.decision=0.12615784638963717,planner.optim.reward.lambda_eff=0.4037650180932407,planner.optim.reward.lambda_safe=5.515005556568886
    id: evaluate_20
    num: 20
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
    output_dir: /tmp/work/tp/main/multirun/tune_nn_cp/20
    choices:
      experiment: tune_nn_cp
      tuning: closed_loop
      task: closed_loop
      sim@sim.synthetic: synthetic
      schema@sim.synthetic: mind.tasks.suite.SimSuite
      sim@sim.av2: av2_demos
      schema@sim.av2: mind.tasks.suite.SimSuite
      logger: null
      paths: default
      planner: nn_cp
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
      planner/tree_closed_loop@planner.tree: none
      planner/tree: ss
      schema@planner.tree: mind.tree.config.TreeConfig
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
      hydra/sweeper: optuna_planner
      hydra/sweeper/sampler: tpe
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
