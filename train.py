"""Train the scene predictor: ``python train.py [group=option ...] [key=value ...]``.

Examples::

    python train.py                                   # CPU default on synthetic scenes
    python train.py logger=wandb                      # + offline wandb run
    python train.py model=paper trainer=gpu
    python train.py trainer=ddp trainer.devices=2 trainer.accelerator=cpu
    python train.py ckpt_path=outputs/train/.../checkpoints/last.ckpt   # resume a killed run

SIGTERM or SIGINT stops training after the current batch, writes ``checkpoints/last.ckpt``, marks
``record.json`` ``interrupted`` and exits with 128 + the signal number; resuming from that file
gives the parameters of an uninterrupted run of the same seed exactly (train order, loader position,
optimiser, schedule and RNG states are all in the checkpoint).
"""

from __future__ import annotations

import logging

import hydra
import lightning as L
import torch
from hydra.utils import instantiate
from lightning.pytorch.utilities.exceptions import SIGTERMException
from omegaconf import DictConfig, OmegaConf

from mind.model.lit_module import ScenePredictionModule, check_state_dict, load_checkpoint_file
from mind.tasks.runner import RunInterrupted, run_task

log = logging.getLogger(__name__)


def build(cfg: DictConfig) -> tuple[L.LightningDataModule, ScenePredictionModule, L.Trainer]:
    """Instantiate data module, model and trainer (with callbacks and loggers) from ``cfg``."""
    datamodule = instantiate(cfg.data)
    module = instantiate(cfg.model, _recursive_=False)
    callbacks = [instantiate(c) for c in (cfg.get("callbacks") or {}).values() if c is not None]
    loggers = [instantiate(c) for c in (cfg.get("logger") or {}).values() if c is not None]
    trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False)
    return datamodule, module, trainer


def train(cfg: DictConfig) -> dict[str, float]:
    """Fit (or resume, with ``cfg.ckpt_path``); returns the final logged metrics."""
    if cfg.get("torch_threads"):
        torch.set_num_threads(int(cfg.torch_threads))
    L.seed_everything(int(cfg.seed), workers=True)
    datamodule, module, trainer = build(cfg)
    ckpt_path = cfg.get("ckpt_path")
    if ckpt_path:
        ckpt = load_checkpoint_file(ckpt_path)  # clear errors before Lightning touches the file
        check_state_dict(module.state_dict(), ckpt["state_dict"], ckpt_path,
                         ckpt["hyper_parameters"]["net"], module.hparams.net)
        log.info("resuming from %s (global step %s)", ckpt_path, ckpt.get("global_step"))
    try:
        trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path)
    except (SIGTERMException, RunInterrupted, KeyboardInterrupt):
        last = [cb.last_model_path for cb in trainer.checkpoint_callbacks if getattr(cb, "last_model_path", "")]
        log.warning("training interrupted at global step %d%s", trainer.global_step,
                    f"; resume with ckpt_path={last[0]}" if last else "")
        for lg in trainer.loggers:
            lg.finalize("finished")  # what Lightning's SLURM requeue handler does: keep the metrics logged so far
        raise
    except BaseException:
        log.exception("training failed")
        for lg in trainer.loggers:
            lg.finalize("failed")
        raise
    best = [cb.best_model_path for cb in trainer.checkpoint_callbacks if getattr(cb, "best_model_path", "")]
    if best:
        log.info("best checkpoint: %s", best[0])
    return {k: float(v) for k, v in trainer.callback_metrics.items() if torch.is_tensor(v) and v.numel() == 1}


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    if cfg.get("print_config", False):
        from mind.utils.printing import print_config_tree

        print_config_tree(cfg)
        return None
    log.debug("config:\n%s", OmegaConf.to_yaml(cfg))
    metrics = run_task(cfg, lambda c, _out: train(c), task_name="train")
    objective = cfg.get("objective")
    return None if metrics is None or objective is None else metrics.get(objective)


if __name__ == "__main__":
    main()
