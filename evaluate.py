"""Evaluation entry point: ``python evaluate.py task=<prediction|aime_effectiveness|closed_loop> ...``.

Each run writes ``record.json`` and ``metrics.json`` into its Hydra run dir
(``hydra.run.dir=DIR`` places it); ``logger=wandb`` / ``logger=tensorboard`` also logs it to a
dashboard (:mod:`mind.report.dashboard`). Paper tables: ``python evaluate.py -m experiment=tableN``.
"""

from __future__ import annotations

import logging
from typing import Any

import hydra
from hydra.utils import instantiate
from omegaconf import DictConfig

from mind.report.dashboard import log_evaluation
from mind.tasks.runner import run_task

log = logging.getLogger(__name__)


@hydra.main(config_path="conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    if cfg.get("print_config", False):
        from mind.utils.printing import print_config_tree

        print_config_tree(cfg)
        return None
    task_fn = instantiate(cfg.task.runner)
    metrics = run_task(cfg, task_fn, task_name=str(cfg.task.name))
    log_evaluation(cfg, metrics)  # logger=wandb|tensorboard (conf/logger); never fails the job
    return objective_value(metrics, cfg.get("objective"))


def objective_value(metrics: dict[str, Any] | None, key: str | None) -> float | None:
    """The metric a sweeper optimises; ``key`` may name a nested entry as ``a.b`` (e.g. ``overall.avg_min_fde6``)."""
    if metrics is None or key is None:
        return None
    value: Any = metrics
    for part in str(key).split("."):
        if not isinstance(value, dict) or part not in value:
            raise KeyError(f"objective {key!r} not among the run's metrics ({sorted(metrics)})")
        value = value[part]
    return float(value)


if __name__ == "__main__":
    main()
