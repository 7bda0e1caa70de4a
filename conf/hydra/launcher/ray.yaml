# Ray sweeps (hydra-ray-launcher): jobs run as Ray remote tasks on a local or an existing cluster.
#   pip install hydra-ray-launcher
#   python evaluate.py -m hydra/launcher=ray hydra.launcher.ray.init.address=auto experiment=table2 ...
# The plugin is an optional extra: hydra-ray-launcher 1.2.2 pins cloudpickle==2.2.1, which
# conflicts with joblib >= 1.6 (cloudpickle >= 3), and pulls Ray (~240 MB), so it is not a project
# dependency. This file composes without it; launching needs it installed.
_target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher
ray:
  # arguments of ray.init: address null starts a local Ray; "auto" joins a running cluster
  # (`ray start --head`), "ray://<head>:10001" a remote one through Ray Client.
  init:
    address: null
  # arguments of ray.remote for every job: resources one job holds
  remote:
    num_cpus: 1
    num_gpus: 0
    # one job per worker process, so torch/CUDA state is not shared between jobs
    max_calls: 1
