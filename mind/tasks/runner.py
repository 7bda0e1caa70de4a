"""Task wrapper shared by ``train.py`` and ``evaluate.py``.

Every run writes ``record.json`` (resolved config, git revision, versions, host, times, status,
metrics) into its Hydra output dir, and ``metrics.json`` on success. In a multirun a job that
raises is recorded as failed and the sweep goes on; a job whose record is already complete is
skipped, so re-running a sweep resumes it.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from mind.report.records import RunRecord, atomic_write_json, read_record

log = logging.getLogger(__name__)

TaskFn = Callable[[DictConfig, Path], dict[str, Any]]


def hydra_output_dir() -> Path:
    return Path(HydraConfig.get().runtime.output_dir)


def is_multirun() -> bool:
    try:
        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:
        return False


def run_task(cfg: DictConfig, fn: TaskFn, task_name: str, out_dir: Path | None = None) -> dict[str, Any] | None:
    """Run ``fn(cfg, out_dir)`` with a record; see the module docstring for the failure rules."""
    out_dir = Path(out_dir) if out_dir is not None else hydra_output_dir()
    record_path = out_dir / "record.json"
    multirun = is_multirun()
    if multirun and cfg.get("skip_complete", True) and record_path.is_file():
        try:
            previous = read_record(record_path)
        except (OSError, ValueError):
            previous = {}
        if previous.get("status") == "complete":
            # a job dir reused by a different sweep (same job number, other overrides) is re-run
            if previous.get("config") == json.loads(json.dumps(OmegaConf.to_container(cfg, resolve=True), default=str)):
                log.info("skipping %s: complete record in %s", task_name, out_dir)
                return previous.get("metrics")
            log.info("re-running %s: the complete record in %s has another config", task_name, out_dir)
    record = RunRecord(
        task=task_name,
        config=OmegaConf.to_container(cfg, resolve=True),  # type: ignore[arg-type]
        seed=cfg.get("seed"),
    )
    record.write(out_dir)
    try:
        metrics = fn(cfg, out_dir)
    except Exception as err:
        log.exception("%s failed in %s", task_name, out_dir)
        record.fail(out_dir, err)
        if not multirun:
            raise
        return None
    atomic_write_json(out_dir / "metrics.json", metrics)
    record.finish(out_dir, metrics)
    return metrics
