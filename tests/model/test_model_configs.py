"""Every config group of conf/train.yaml composes; model options build; train.py runs (DDP on CPU)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from model_configs import tiny_net

from mind.model.lit_module import CheckpointMismatchError, ScenePredictionModule, load_predictor

REPO = Path(__file__).resolve().parents[2]
CONF = REPO / "conf"
TEST_CONF = Path(__file__).resolve().parent / "conf"
GROUPS = ("data", "model", "trainer", "logger", "callbacks", "paths")


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def _compose(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="train", overrides=overrides)


@pytest.mark.parametrize(
    "override", [f"{g}={o}" for g in GROUPS for o in _options(g)], ids=lambda s: s.replace("=", "-")
)
def test_every_config_group_option_composes(override: str, tmp_path: Path) -> None:
    cfg = _compose([override, f"paths.output_dir={tmp_path}"])
    group, option = override.split("=")
    assert cfg[group] is not None
    if group == "model":
        module = instantiate(cfg.model, _recursive_=False)
        assert isinstance(module, ScenePredictionModule)
        assert module.loss_config.assignment == ("marginal" if option == "marginal" else "joint")
        assert module.net.config.num_modes == 6
        expected = {"cpu": (64, 2, 4), "marginal": (64, 2, 4), "cpu_large": (96, 3, 4), "paper": (128, 6, 8),
                    "planner": (32, 2, 2)}[option]
        c = module.net.config
        assert (c.d_model, c.num_fusion_layers, c.num_heads) == expected
    elif group == "logger":
        loggers = [instantiate(c) for c in cfg.logger.values()]
        assert "csv" in cfg.logger  # CSV is always written
        if option == "wandb":
            assert cfg.logger.wandb.offline is True
        assert len(loggers) == (1 if option == "csv" else 2)
    elif group == "trainer":
        assert cfg.trainer._target_ == "lightning.pytorch.Trainer" and cfg.trainer.gradient_clip_val > 0
        if option == "ddp":
            assert cfg.trainer.strategy == "ddp"
    elif group == "callbacks" and option == "default":
        callbacks = [instantiate(c) for c in cfg.callbacks.values()]
        assert {type(c).__name__ for c in callbacks} >= {"ModelCheckpoint", "RollingLastCheckpoint"}
        assert cfg.callbacks.model_checkpoint.monitor == "val/minFDE"


def test_bad_model_key_fails_before_training() -> None:
    cfg = _compose(["+model.net.config.d_modell=3"])
    with pytest.raises(InstantiationException, match="d_modell"):
        instantiate(cfg.model, _recursive_=False)
    cfg = _compose(["model.net.config.num_heads=5"])
    with pytest.raises(InstantiationException, match=r"d_model.*must be divisible.*num_heads"):
        instantiate(cfg.model, _recursive_=False)


TINY = [f"model.net.config.{k}={v}" for k, v in tiny_net(num_fusion_layers=1)["config"].items() if k != "_target_"]


def _run_train(tmp_path: Path, extra: list[str], timeout: float) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": f"{TEST_CONF.parent}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "OMP_NUM_THREADS": "1", "WANDB_MODE": "offline", "WANDB_SILENT": "true"}
    cmd = [sys.executable, str(REPO / "train.py"), f"hydra.searchpath=[file://{TEST_CONF}]", "data=random_scenes",
           f"hydra.run.dir={tmp_path}", "torch_threads=1", "trainer.enable_progress_bar=false",
           "trainer.num_sanity_val_steps=0", "trainer.limit_val_batches=1", "trainer.log_every_n_steps=1",
           "callbacks.last_checkpoint.every_n_train_steps=2", *TINY, *extra]
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.timeout(300)
def test_ddp_two_cpu_processes_train_and_validate(tmp_path: Path) -> None:
    proc = _run_train(tmp_path, ["trainer=ddp", "trainer.devices=2", "trainer.accelerator=cpu",
                                 "trainer.precision=32-true", "trainer.max_steps=4"], timeout=240)
    out = proc.stderr + proc.stdout
    assert proc.returncode == 0, out[-3000:]
    assert "distributed_backend=gloo" in out and "All distributed processes registered" in out
    state = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=True)
    assert state["global_step"] == 4
    assert load_predictor(tmp_path / "checkpoints" / "last.ckpt").config.d_model == 16
    metrics = (tmp_path / "csv" / "version_0" / "metrics.csv").read_text()
    assert "train/loss_nll" in metrics and "train/loss_cls" in metrics and "val/minFDE" in metrics


def _train_module():
    spec = importlib.util.spec_from_file_location("mind_train_entry", REPO / "train.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_train_entry_point_resumes_and_refuses_other_architecture(tmp_path: Path) -> None:
    train = _train_module().train
    base = [f"hydra.searchpath=[file://{TEST_CONF}]", "data=random_scenes", f"paths.output_dir={tmp_path}",
            "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false", "trainer.num_sanity_val_steps=0",
            "trainer.limit_val_batches=1", "callbacks.last_checkpoint.every_n_train_steps=3", *TINY]
    sys.path.insert(0, str(TEST_CONF.parent))
    try:
        first = train(_compose([*base, "trainer.max_steps=5", "logger=tensorboard"]))
        assert "val/minFDE" in first and "train/loss_nll" in first
        assert list((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))
        last = tmp_path / "checkpoints" / "last.ckpt"
        assert torch.load(last, weights_only=True)["global_step"] == 5  # last.ckpt is also written at the end
        assert list((tmp_path / "checkpoints").glob("best-epoch000-minFDE*.ckpt"))
        train(_compose([*base, "trainer.max_steps=7", f"ckpt_path={last}"]))
        assert torch.load(last, weights_only=True)["global_step"] == 7
        with pytest.raises(CheckpointMismatchError, match=r"last\.ckpt.*another architecture"):
            train(_compose([*base, "model.net.config.d_model=32", f"ckpt_path={last}"]))
    finally:
        sys.path.remove(str(TEST_CONF.parent))


@pytest.mark.timeout(300)
def test_wandb_offline_run_writes_its_run_directory(tmp_path: Path) -> None:
    proc = _run_train(tmp_path, ["logger=wandb", "trainer.max_steps=3"], timeout=240)
    assert proc.returncode == 0, (proc.stderr + proc.stdout)[-3000:]
    runs = sorted((tmp_path / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(runs) == 1, "expected one offline run file to `wandb sync`"
    # read the run back with wandb's own reader of the transaction log
    wandb_cli = Path(sys.executable).with_name("wandb")
    out = subprocess.run([str(wandb_cli), "leet", "inspect", "--json", str(runs[0])],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    records = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    history = [r["history"]["item"] for r in records if r.get("type") == "history"]
    losses = [h["train/loss"] for h in history if "train/loss" in h]
    assert losses and all(np.isfinite(losses))
    assert max(h.get("trainer/global_step", 0) for h in history) >= 2
    config = next(r["config"]["update"] for r in records if r.get("type") == "config")
    assert config["net"]["config"]["d_model"] == 16  # the network config is logged with the run
