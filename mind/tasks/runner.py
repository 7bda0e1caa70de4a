"""Task wrapper shared by ``train.py`` and ``evaluate.py``.

Every run writes ``record.json`` (resolved config, git revision, versions, host, times, status,
metrics) into its Hydra output dir, and ``metrics.json`` on success. In a multirun a job that
raises is recorded as failed and the sweep goes on; a job whose record is already complete is
skipped, so re-running a sweep resumes it.
"""

from __future__ import annotations

import contextlib
import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from mind.report.records import RunRecord, atomic_write_json, read_record
from mind.utils.locks import LockHeldError, hold_lock_file

log = logging.getLogger(__name__)

TaskFn = Callable[[DictConfig, Path], dict[str, Any]]


def hydra_output_dir() -> Path:
    return Path(HydraConfig.get().runtime.output_dir)


def is_multirun() -> bool:
    try:
        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:
        return False


class RunDirInUseError(RuntimeError):
    """Another live process runs a task in this output dir (it holds :data:`RUN_LOCK` there)."""


RUN_LOCK = ".run.lock"


def run_task(cfg: DictConfig, fn: TaskFn, task_name: str, out_dir: Path | None = None) -> dict[str, Any] | None:
    """Run ``fn(cfg, out_dir)`` with a record; see the module docstring for the failure rules.

    The run holds an OS lock on ``<out_dir>/.run.lock`` (:func:`mind.utils.locks.hold_lock_file`)
    from before it reads ``record.json`` until it has written its last file; the kernel drops the
    lock when the process ends, however it ends, so a ``running`` record left by a killed run
    never blocks the next one. A second run started into the dir of a live one is refused before
    it writes a file of its own there (Hydra has already added its ``.hydra/`` files and log):
    :class:`RunDirInUseError` names the dir and the holder's pid and host; in a multirun the job is
    logged as refused and returns ``None``, and the sweep goes on.
    """
    out_dir = Path(out_dir) if out_dir is not None else hydra_output_dir()
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(hold_lock_file(out_dir / RUN_LOCK))
        except LockHeldError as err:
            holder = ", ".join(f"{k} {v}" for k, v in err.holder.items() if k in ("pid", "host")) or "unknown"
            message = (
                f"{task_name}: output dir {out_dir} is in use by another run ({holder}); refusing to start "
                "there so that its record and metrics are kept (choose another hydra.run.dir)"
            )
            if is_multirun():
                log.error("%s", message)
                return None
            raise RunDirInUseError(message) from None
        return _run_task(cfg, fn, task_name, out_dir)


def _run_task(cfg: DictConfig, fn: TaskFn, task_name: str, out_dir: Path) -> dict[str, Any] | None:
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
