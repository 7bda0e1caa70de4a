# python train.py [data=synthetic|...] [model=cpu|paper|marginal] [trainer=cpu|gpu|ddp]
#                 [logger=csv|tensorboard|wandb] [callbacks=default|none] [ckpt_path=...]
defaults:
  - data: synthetic
  - model: cpu
  - trainer: cpu
  - logger: csv
  - callbacks: default
  - paths: default
  - _self_

task_name: train
seed: 42
# resume a killed run from a checkpoint (e.g. <output_dir>/checkpoints/last.ckpt)
ckpt_path: null
# print the resolved config tree and exit
print_config: false
# metric returned to a Hydra sweeper (e.g. Optuna), e.g. val/minFDE
objective: null
# in a multirun, jobs whose record.json is complete (same config) are skipped
skip_complete: true
# torch intra-op threads (null: torch's default)
torch_threads: null
# a multirun ends with a summary line of its failed jobs and exit status 1 when any failed;
# false: the summary only, exit status 0 (mind/report/callbacks.py SweepStatusCallback)
fail_on_job_errors: true

hydra:
  run:
    dir: outputs/${task_name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${task_name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    job_status:
      _target_: mind.report.callbacks.SweepStatusCallback
      fail_on_job_errors: ${fail_on_job_errors}
