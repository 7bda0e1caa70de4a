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
    study_name: tune_mb_cp
    n_trials: 40
    n_jobs: 2
    max_failure_rate: 0.25
    search_space: null
    params:
      planner.optim.ilqr.costs.decision: interval(0.0, 0.5)
      planner.optim.ilqr.costs.collision: tag(log, interval(200.0, 3000.0))
      planner.optim.reward.lambda_safe: tag(log, interval(1.0, 30.0))
      planner.optim.reward.lambda_eff: interval(0.1, 2.0)
      planner.model.num_key_agents: int(interval(1, 6))
      planner.model.hypotheses_per_key_agent: int(interval(2, 3))
      planner.model.interaction_radius_m: interval(4.0, 20.0)
      planner.model.max_scenarios: int(interval(4, 16))
      planner.model.branch_divergence_m: interval(0.5, 3.0)
      planner.optim.reward.cvar_alpha: interval(0.2, 1.0)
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
    - planner.optim.ilqr.costs.decision=0.3958625190413323
    - planner.optim.ilqr.costs.collision=837.6424680586954
    - planner.optim.reward.lambda_safe=6.903521707993513
    - planner.optim.reward.lambda_eff=1.8586336127560559
    - planner.model.num_key_agents=1
    - planner.model.hypotheses_per_key_agent=2
    - planner.model.interaction_radius_m=4.3234943590452115
    - planner.model.max_scenarios=14
    - planner.model.branch_divergence_m=2.445391877374626
    - planner.optim.reward.cvar_alpha=0.8960097185974554
    - experiment=tune_mb_cp
  job:
    name: evaluate
    chdir: false
    override_dirname: planner.model.branch_divergence_m=2.445391877374626,planner.model.hypotheses_per_key_agent=2,planner.model.interaction_radius_m=4.3234943590452115,planner.model.max_scenarios=14,planner.model.num_key_agents=1,planner.optim.ilqr.costs.collision=837.6424680586954,planner.optim.ilqr.costs.decision=0.3958625190413323,planner.optim.reward.cvar_alpha=0.8960097185974554,planner.optim.reward.lambda_eff=1.8586336127560559,planner.optim.reward.lambda_safe=6.903521707993513
    id: evaluate_1
    num: 1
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
    output_dir: /tmp/work/tp/main/multirun/tune_mb_cp/1
    choices:
      experiment: tune_mb_cp
      tuning: closed_loop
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
      hydra/sweeper: optuna_planner
      hydra/sweeper/sampler: tpe
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
