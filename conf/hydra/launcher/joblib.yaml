# Local parallel sweeps with joblib (hydra-joblib-launcher): one process per job.
#   python evaluate.py -m hydra/launcher=joblib hydra.launcher.n_jobs=4 experiment=table2 ...
# Each job should use few torch threads (torch_threads=1 for n_jobs == number of cores).
_target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
# concurrent jobs; -1 = all CPUs. 2 keeps a laptop usable; raise it on a workstation.
n_jobs: 2
# null: let joblib choose (loky processes for prefer=processes)
backend: null
prefer: processes
require: null
verbose: 0
# per-job timeout, seconds (loky); null = none. A job past it is reported failed by joblib.
timeout: null
pre_dispatch: 2*n_jobs
# one job per dispatch: jobs are long (minutes), batching gains nothing
batch_size: 1
temp_folder: null
max_nbytes: null
mmap_mode: r
