# SLURM cluster sweeps with submitit (hydra-submitit-launcher): one SLURM job per Hydra job,
# submitted as an array; logs go to <sweep_dir>/.submitit/<job id>/.
#   python evaluate.py -m hydra/launcher=submitit_slurm hydra.launcher.partition=gpu \
#       hydra.launcher.account=my_account experiment=table2 ...
# partition / account / qos are cluster specific: null uses the cluster's defaults; set them
# on the command line or in a local override file. Training with DDP on several GPUs:
# trainer=ddp with tasks_per_node = gpus_per_node (one task per GPU).
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
# wall-clock limit per job, minutes (evaluation jobs: about an hour; training: raise it)
timeout_min: 120
cpus_per_task: 8
gpus_per_node: 1
tasks_per_node: 1
mem_gb: 32
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
# cluster-specific placeholders (null: the cluster default)
partition: null
qos: null
account: null
comment: null
constraint: null
exclude: null
gres: null
cpus_per_gpu: null
gpus_per_task: null
mem_per_gpu: null
mem_per_cpu: null
# seconds between the USR1 signal and the time limit (checkpoint on signal)
signal_delay_s: 120
# resubmissions after a timeout; 0 unless the task resumes from its last checkpoint (train.py does)
max_num_timeout: 0
# extra sbatch options, e.g. {mail-user: me@lab.org, mail-type: END}
additional_parameters: {}
# most array jobs running at once
array_parallelism: 64
# shell lines run in the sbatch script before srun, e.g. ["module load cuda/12.4", "source .venv/bin/activate"]
setup: null
