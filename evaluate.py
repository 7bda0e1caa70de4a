"""Evaluation entry point: ``python evaluate.py task=<prediction|aime_effectiveness|closed_loop> ...``.

Each run writes ``record.json`` and ``metrics.json`` into its Hydra run dir
(``hydra.run.dir=DIR`` places it). Paper tables: ``python evaluate.py -m experiment=tableN``.
"""

from __future__ import annotations

import logging

import hydra
from hydra.utils import instantiate
from omegaconf import DictConfig

from mind.tasks.runner import run_task

log = logging.getLogger(__name__)


@hydra.main(config_path="conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    if cfg.get("print_config", False):
        from mind.utils.printing import print_config_tree

        print_config_tree(cfg)
        return
    task_fn = instantiate(cfg.task.runner)
    run_task(cfg, task_fn, task_name=str(cfg.task.name))


if __name__ == "__main__":
    main()
