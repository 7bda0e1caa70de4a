# python evaluate.py task=<prediction|aime_effectiveness|closed_loop> [predictor=...] [planner=...] [data=...]
#   python evaluate.py print_config=true        # show the resolved tree
#   python evaluate.py -m experiment=table2     # a paper table (see conf/experiment/)
defaults:
  - data: synthetic
  - predictor: mind
  - planner: aime
  - paths: default
  # dashboards (conf/logger, the group train.py uses; mind/report/dashboard.py): none by default,
  #   python evaluate.py ... logger=wandb        # offline wandb run in the run dir
  #   python evaluate.py ... logger=tensorboard  # or both: logger=[wandb,tensorboard]
  # metrics.json and the task's CSV files are written in every case
  - logger: null
  - _self_
  # after _self_, so that a task may change this file's run defaults (task=closed_loop: its network)
  - task: prediction
  # one file per paper table (conf/experiment/), applied last: python evaluate.py -m experiment=table2
  - experiment: null

task_name: evaluate
seed: 0
# the shipped checkpoint of the CPU-default joint model (see checkpoints/README.md); the closed-loop
# task plans with the planners' smaller network (conf/task/closed_loop.yaml)
ckpt_path: ${paths.root_dir}/checkpoints/mind_cpu.ckpt
print_config: false
# metric returned to a Hydra sweeper (Optuna), e.g. sim/avg_speed_mps or overall.avg_min_fde6
objective: null
# in a multirun, jobs whose record.json is complete (same config) are skipped
skip_complete: true
# where table commands write (results/ in the repo)
results_dir: ${paths.root_dir}/results
# a multirun ends with a summary line of its failed jobs and exit status 1 when any failed;
# false: the summary only, exit status 0 (mind/report/callbacks.py SweepStatusCallback)
fail_on_job_errors: true

hydra:
  run:
    dir: outputs/${task_name}/${task.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${task_name}/${task.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [experiment, hydra.sweep.dir, results_dir, print_config, fail_on_job_errors]
  callbacks:
    # first in this list: Hydra ends a multirun with the callbacks in reverse order, so this runs
    # after the tables an experiment adds (hydra.callbacks.aggregate)
    job_status:
      _target_: mind.report.callbacks.SweepStatusCallback
      fail_on_job_errors: ${fail_on_job_errors}
