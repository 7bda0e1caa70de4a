"""Task wrapper shared by ``train.py`` and ``evaluate.py``.

Every run writes ``record.json`` (resolved config, git revision, versions, host, times, status,
metrics) into its Hydra output dir, and ``metrics.json`` on success. In a multirun a job that
raises is recorded as failed and the sweep goes on; a job whose record is already complete, with
the same config, code and predictor checkpoint (:func:`run_inputs`), is skipped, so re-running a
sweep resumes it.

SIGTERM and SIGINT (:class:`InterruptWatch`) mark the record ``interrupted`` and exit with status
``128 + signal number`` (143, 130), a sweep included. During ``Trainer.fit`` both stop training
after the current batch, where ``last.ckpt`` is written (Lightning's SIGTERM convention; see
:class:`mind.model.lit_module.RollingLastCheckpoint`); elsewhere they stop the task at once. A
second SIGINT stops at once in any case.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import threading
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from mind.report.records import RunRecord, atomic_write_json, code_fingerprint, file_fingerprint, read_record
from mind.utils.locks import LockHeldError, hold_lock_file
from mind.utils.memory import reset_peak_rss

log = logging.getLogger(__name__)

TaskFn = Callable[[DictConfig, Path], dict[str, Any]]


def hydra_output_dir() -> Path:
    return Path(HydraConfig.get().runtime.output_dir)


def is_multirun() -> bool:
    try:
        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:
        return False


class RunInterrupted(SystemExit):
    """A task stopped by a signal; the process exits with status ``128 + signum`` (shell convention)."""

    def __init__(self, signum: int) -> None:
        super().__init__(128 + int(signum))
        self.signum = int(signum)

    def __str__(self) -> str:
        return f"interrupted by {signal.Signals(self.signum).name}"


class InterruptWatch:
    """Handlers for SIGTERM and SIGINT while a task runs (main thread only; elsewhere a no-op).

    The first signal is kept in :attr:`signum`. A loop that stops cleanly on SIGTERM installs its
    own handler on top of this one and chains to it, as Lightning's ``Trainer.fit`` does; then a
    SIGTERM is left to that loop (it stops after the current batch), and a first SIGINT is handed
    to the same handler so that Ctrl-C stops training the same way. With no such handler, or on a
    second SIGINT, :class:`RunInterrupted` is raised at once. The previous handlers come back on exit.
    """

    _SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> InterruptWatch:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.getsignal(s) for s in self._SIGNALS}
            signal.signal(signal.SIGTERM, self._on_sigterm)
            signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        self._previous = {}

    def _record(self, signum: int) -> bool:
        """Keep the first signal; True if this is it."""
        if self.signum is not None:
            return False
        self.signum = int(signum)
        log.warning("received %s: stopping", signal.Signals(signum).name)
        return True

    def _sigterm_is_chained(self) -> bool:
        return signal.getsignal(signal.SIGTERM) != self._on_sigterm

    def _on_sigterm(self, signum: int, frame: FrameType | None) -> None:
        self._record(signum)
        if not self._sigterm_is_chained():
            raise RunInterrupted(signum)
        # called by the loop's own handler, which stops it at the next safe point

    def _on_sigint(self, signum: int, frame: FrameType | None) -> None:
        first = self._record(signum)
        handler = signal.getsignal(signal.SIGTERM)
        if first and self._sigterm_is_chained() and callable(handler):
            handler(signum, frame)  # stop the loop as on SIGTERM
            return
        raise RunInterrupted(signum)


class RunDirInUseError(RuntimeError):
    """Another live process runs a task in this output dir (it holds :data:`RUN_LOCK` there)."""


RUN_LOCK = ".run.lock"
#: Environment variables by which launchers (Lightning's DDP, torchrun, SLURM) number processes.
RANK_VARIABLES = ("RANK", "LOCAL_RANK", "NODE_RANK", "SLURM_PROCID")


def is_rank_zero() -> bool:
    """Whether this process is the first of its run (no launcher numbered it otherwise)."""
    return all(os.environ.get(k, "0") in ("", "0") for k in RANK_VARIABLES)


def run_task(cfg: DictConfig, fn: TaskFn, task_name: str, out_dir: Path | None = None) -> dict[str, Any] | None:
    """Run ``fn(cfg, out_dir)`` with a record; see the module docstring for the failure rules.

    The run holds an OS lock on ``<out_dir>/.run.lock`` (:func:`mind.utils.locks.hold_lock_file`)
    from before it reads ``record.json`` until it has written its last file; the kernel drops the
    lock when the process ends, however it ends, so a ``running`` record left by a killed run
    never blocks the next one. Only the first process of a run does this: the other processes of
    a distributed run (:func:`is_rank_zero` false) just run ``fn``. A second run started into the dir of a live one is refused before
    it writes a file of its own there (Hydra has already added its ``.hydra/`` files and log):
    :class:`RunDirInUseError` names the dir and the holder's pid and host; in a multirun the job is
    logged as refused and returns ``None``, and the sweep goes on.
    """
    out_dir = Path(out_dir) if out_dir is not None else hydra_output_dir()
    if not is_rank_zero():  # a DDP worker process: rank 0 holds the lock and writes the record
        return fn(cfg, out_dir)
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


def run_inputs(cfg: DictConfig) -> dict[str, str]:
    """What a run's results depend on besides its config: the code (:func:`code_fingerprint`) and the
    bytes of the predictor checkpoint it reads (``predictor.ckpt_path``; empty when it reads none)."""
    ckpt = OmegaConf.select(cfg, "predictor.ckpt_path", default=None)
    return {"code": code_fingerprint(), "checkpoint": file_fingerprint(ckpt)}


def _run_task(cfg: DictConfig, fn: TaskFn, task_name: str, out_dir: Path) -> dict[str, Any] | None:
    record_path = out_dir / "record.json"
    multirun = is_multirun()
    inputs = run_inputs(cfg)
    if multirun and cfg.get("skip_complete", True) and record_path.is_file():
        try:
            previous = read_record(record_path)
        except (OSError, ValueError):
            previous = {}
        if previous.get("status") == "complete":
            # a job dir reused by a different sweep (same job number, other overrides), or reached again
            # after the code or the predictor checkpoint changed, is re-run
            if previous.get("config") != json.loads(json.dumps(OmegaConf.to_container(cfg, resolve=True), default=str)):
                log.warning("re-running %s: the complete record in %s has another config", task_name, out_dir)
            elif previous.get("inputs") != inputs:
                log.warning("re-running %s: the complete record in %s was made by other code or another "
                            "predictor checkpoint", task_name, out_dir)
            else:
                log.info("skipping %s: complete record in %s", task_name, out_dir)
                return previous.get("metrics")
    record = RunRecord(
        task=task_name,
        config=OmegaConf.to_container(cfg, resolve=True),  # type: ignore[arg-type]
        seed=cfg.get("seed"),
        inputs=inputs,
    )
    record.write(out_dir)
    reset_peak_rss()  # the record's peak memory is this run's, also in a worker process reused across jobs
    watch = InterruptWatch()
    try:
        with watch:
            metrics = fn(cfg, out_dir)
    except BaseException as err:
        signum = watch.signum if watch.signum is not None else signal.SIGINT if isinstance(err, KeyboardInterrupt) else None
        if signum is not None:  # whatever the interrupt raised on its way out
            log.warning("%s interrupted by %s in %s", task_name, signal.Signals(signum).name, out_dir)
            record.interrupt(out_dir, signum)
            if isinstance(err, RunInterrupted) and err.signum == signum:
                raise
            raise RunInterrupted(signum) from err
        if not isinstance(err, Exception):
            raise
        log.exception("%s failed in %s", task_name, out_dir)
        record.fail(out_dir, err)
        if not multirun:
            raise
        return None
    if watch.signum is not None:
        log.warning("%s received %s but had finished its work: recorded complete", task_name,
                    signal.Signals(watch.signum).name)
    atomic_write_json(out_dir / "metrics.json", metrics)
    record.finish(out_dir, metrics)
    return metrics
