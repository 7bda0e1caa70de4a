"""Every launcher and sweeper config in conf/hydra composes, matches its plugin's schema and builds."""

from __future__ import annotations

import importlib.util
import warnings

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf

from mind.report.records import REPO_ROOT
from mind.report.table_spec import TableSpec, load_table_spec

CONF_DIR = REPO_ROOT / "conf"
RAY_MISSING = importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None


def compose_hydra(*overrides: str):
    with warnings.catch_warnings():
        # same-name launcher files are validated against the plugin schema, with a deprecation notice
        warnings.filterwarnings("ignore", message="(?s).*validated against ConfigStore schema")
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            return compose(config_name=None, overrides=list(overrides), return_hydra_config=True)


def test_basic_launcher_is_hydras_own() -> None:
    cfg = compose_hydra("hydra/launcher=basic")
    assert cfg.hydra.launcher._target_ == "hydra._internal.core_plugins.basic_launcher.BasicLauncher"
    assert not (CONF_DIR / "hydra" / "launcher" / "basic.yaml").exists()  # would shadow it on every run


def test_joblib_launcher() -> None:
    from hydra_plugins.hydra_joblib_launcher.config import JobLibLauncherConf
    from hydra_plugins.hydra_joblib_launcher.joblib_launcher import JoblibLauncher

    cfg = compose_hydra("hydra/launcher=joblib", "hydra.launcher.n_jobs=3")
    node = cfg.hydra.launcher
    assert node.n_jobs == 3 and node.prefer == "processes" and node.timeout is None
    OmegaConf.merge(OmegaConf.structured(JobLibLauncherConf), node)  # every key is a plugin key
    launcher = instantiate(node)
    assert isinstance(launcher, JoblibLauncher) and launcher.joblib["n_jobs"] == 3


def test_submitit_slurm_launcher() -> None:
    from hydra_plugins.hydra_submitit_launcher.config import SlurmQueueConf
    from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher

    cfg = compose_hydra(
        "hydra/launcher=submitit_slurm", "hydra.launcher.partition=gpu", "hydra.sweep.dir=/scratch/sweep"
    )
    node = cfg.hydra.launcher
    assert node.partition == "gpu" and node.account is None and node.timeout_min == 120
    assert node.submitit_folder == "/scratch/sweep/.submitit/%j"
    merged = OmegaConf.merge(OmegaConf.structured(SlurmQueueConf), node)
    assert merged.gpus_per_node == 1 and merged.max_num_timeout == 0
    launcher = instantiate(node)
    assert isinstance(launcher, SlurmLauncher) and launcher.params["partition"] == "gpu"


def test_ray_launcher_composes() -> None:
    cfg = compose_hydra("hydra/launcher=ray", "hydra.launcher.ray.init.address=auto")
    node = cfg.hydra.launcher
    assert node._target_ == "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher"
    assert (
        node.ray.init.address == "auto" and node.ray.remote.num_gpus == 0 and node.ray.remote.max_calls == 1
    )


@pytest.mark.skipif(
    RAY_MISSING,
    reason="hydra-ray-launcher is not installed (optional: it pins cloudpickle==2.2.1, which conflicts "
    "with joblib>=1.6, and pulls Ray); conf/hydra/launcher/ray.yaml still composes (test above)",
)
def test_ray_launcher_matches_plugin_schema() -> None:
    from hydra_plugins.hydra_ray_launcher._config import RayLauncherConf

    node = compose_hydra("hydra/launcher=ray").hydra.launcher
    assert OmegaConf.merge(OmegaConf.structured(RayLauncherConf), node).ray.remote.num_cpus == 1


def test_optuna_aime_sweeper() -> None:
    import optuna
    from hydra_plugins.hydra_optuna_sweeper._impl import create_params_from_overrides

    cfg = compose_hydra("hydra/sweeper=optuna_aime", "hydra.sweeper.direction=minimize")
    node = cfg.hydra.sweeper
    assert node._target_ == "hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper"
    assert (
        node.direction == "minimize"
        and node.n_trials == 40
        and node.max_failure_rate == 0.25
        and node.n_jobs == 4
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # multivariate TPE
        sampler = instantiate(node.sampler)
    assert isinstance(sampler, optuna.samplers.TPESampler)
    space, fixed = create_params_from_overrides([f"{k}={v}" for k, v in node.params.items()])
    assert fixed == {}
    beta, delta, depth = (space[f"planner.tree.{k}"] for k in ("beta", "delta_rad", "max_depth"))
    assert isinstance(beta, optuna.distributions.UniformDistribution) and (beta.low, beta.high) == (3.0, 15.0)
    assert isinstance(delta, optuna.distributions.UniformDistribution) and delta.low < 3.1416 / 6 < delta.high
    assert isinstance(depth, optuna.distributions.IntUniformDistribution) and (depth.low, depth.high) == (
        3,
        6,
    )


@pytest.mark.parametrize("name", ["table1", "table2", "table3"])
def test_report_group_composes_into_the_same_spec(name: str) -> None:
    cfg = compose_hydra(f"+report={name}")
    assert TableSpec.from_mapping(cfg.report) == load_table_spec(name)
