"""Hydra callbacks at the end of a multirun: the paper's tables, and the sweep's failed jobs.

Add it to an experiment (``conf/experiment/table2.yaml``)::

    hydra:
      callbacks:
        aggregate:
          _target_: mind.report.callbacks.AggregateTablesCallback
          spec: table2                          # conf/report/table2.yaml; null -> the config's `report`
          results_dir: ${hydra:runtime.cwd}/results

At the end of ``python evaluate.py -m experiment=table2 ...`` every job's record under
``hydra.sweep.dir`` is collected and ``results/table2.{md,csv}`` are written (see
:mod:`mind.report.tables`). The jobs have already run by then, so a failing aggregation does not
fail the sweep: the error and its traceback are logged, no table file is left half-written, and
the table can be rebuilt with ``python -m mind.report.tables <sweep_dir> --spec table2``. With
``strict: true`` the command ends with exit status 1 after logging the error.

Into the committed ``results/`` folder a table is written only from a checkout whose code and
configs are committed (:mod:`mind.report.commit_guard`): ``on_multirun_start`` checks it before any
job runs and ends the command with the reason and exit status 1 otherwise, and the aggregation
checks it again (an edit during the sweep: the table is refused, the records stay). ``allow_dirty:
true`` writes the table anyway and its header says so; other folders are never checked.

:class:`SweepStatusCallback` (``hydra.callbacks.job_status`` in ``conf/evaluate.yaml`` and
``conf/train.yaml``) ends every multirun with one summary line of its failed jobs and exit status 1
when any failed (``fail_on_job_errors=false``: the summary only, exit status 0). A job that raises
is recorded as failed by :func:`mind.tasks.runner.run_task` and the sweep goes on, so Hydra itself
would return normally.

Hydra calls ``on_multirun_end`` in the reverse order of ``hydra.callbacks`` and turns an exception
raised there into a warning; these callbacks therefore end the command with ``SystemExit``, and
``job_status`` is the first entry of ``hydra.callbacks`` so that it runs after the aggregation.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, ListConfig, OmegaConf

from mind.report.records import REPO_ROOT

if TYPE_CHECKING:
    from mind.report.sweep_records import JobStatus
    from mind.report.table_files import TablePaths
    from mind.report.table_spec import TableSpec

log = logging.getLogger(__name__)


class AggregateTablesCallback(Callback):
    """Build the table(s) of a multirun sweep in ``on_multirun_end``.

    Args:
        spec: a spec name in ``report_dir`` (``table2``), a YAML path, a spec mapping, or a list of
            these. ``None`` uses the composed config's ``report`` node (a name or a mapping).
        results_dir: folder of the outputs; a relative path is taken from the directory the
            command was started in (``hydra.runtime.cwd``).
        report_dir: folder of the spec YAML files (default ``conf/report`` of this checkout).
        strict: end the command with exit status 1 after logging an aggregation error.
        allow_dirty: write into the committed ``results/`` folder even from uncommitted changes to
            the code or configs (the table's header then says so); ``False`` refuses such a table
            (:mod:`mind.report.commit_guard`), which counts as an aggregation error.
    """

    def __init__(
        self,
        spec: str | os.PathLike | Mapping[str, Any] | TableSpec | Sequence[Any] | None = None,
        results_dir: str | os.PathLike = "results",
        report_dir: str | os.PathLike | None = None,
        strict: bool = False,
        allow_dirty: bool = False,
    ) -> None:
        if not isinstance(allow_dirty, bool):
            raise ValueError(f"hydra.callbacks.aggregate.allow_dirty: must be true or false, got {allow_dirty!r}")
        if isinstance(spec, DictConfig | ListConfig):
            spec = OmegaConf.to_container(spec, resolve=True)  # type: ignore[assignment]
        self.spec = spec
        self.results_dir = Path(results_dir)
        self.report_dir = Path(report_dir) if report_dir is not None else REPO_ROOT / "conf" / "report"
        self.strict = bool(strict)
        self.allow_dirty = allow_dirty
        self.written: list[TablePaths] = []

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Refuse the sweep before any job runs when its table could not go into ``results/``."""
        from mind.report.commit_guard import UncommittedChangesError, check_committed_table

        try:
            _, results_dir = self._paths(config)
            names = [spec.name for spec in self._specs(config)]
        except Exception:  # noqa: BLE001 - reported by on_multirun_end, where the tables are built
            return
        for name in names:
            try:
                check_committed_table(name, results_dir, self.allow_dirty)
            except UncommittedChangesError as err:
                log.error("%s; no job was started", err)
                # SystemExit, not an exception: Hydra would turn that into a warning and run the sweep
                raise SystemExit(f"{err}; no job was started") from err

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        # imported here so that pandas is loaded only when a sweep ends, not at every Hydra start
        from mind.report.commit_guard import UncommittedChangesError
        from mind.report.records import git_info
        from mind.report.tables import write_table

        self.written = []
        errors: list[BaseException] = []
        try:
            sweep_dir, results_dir = self._paths(config)
            specs = self._specs(config)
        except Exception as err:
            log.exception("table aggregation not possible: %s", err)
            errors.append(err)
            specs = []
        git = git_info()  # the tree before any table was written: one table is not a change to the next
        for spec in specs:
            try:
                self.written.append(write_table(spec, sweep_dir, results_dir, allow_dirty=self.allow_dirty, git=git))
            except UncommittedChangesError as err:
                log.error(
                    "%s; the jobs' records stay in %s: once committed, `python -m mind.report.tables %s --spec %s`",
                    err, sweep_dir, sweep_dir, spec.name,
                )
                errors.append(err)
            except Exception as err:
                log.exception(
                    "table %s: aggregation of %s failed, no table written (%s); rebuild it with "
                    "`python -m mind.report.tables %s --spec %s`",
                    spec.name,
                    sweep_dir,
                    err,
                    sweep_dir,
                    spec.name,
                )
                errors.append(err)
        if errors and self.strict:
            # SystemExit, not an exception: Hydra would turn that into a warning and exit 0
            raise SystemExit(f"{len(errors)} table aggregation(s) failed; first: {errors[0]}") from errors[0]

    def _paths(self, config: DictConfig) -> tuple[Path, Path]:
        sweep_dir = sweep_dir_of(config)
        cwd = Path(OmegaConf.select(config, "hydra.runtime.cwd", default=None) or os.getcwd())
        results_dir = self.results_dir if self.results_dir.is_absolute() else cwd / self.results_dir
        return sweep_dir, results_dir

    def _specs(self, config: DictConfig) -> list[TableSpec]:
        from mind.report.table_spec import load_table_spec

        spec: Any = self.spec
        if spec is None:
            node = OmegaConf.select(config, "report", default=None)
            if node is None:
                raise ValueError(
                    "AggregateTablesCallback: no `spec` given and the config has no `report` key"
                )
            spec = OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node
        items = list(spec) if isinstance(spec, list | tuple) else [spec]
        return [load_table_spec(item, self.report_dir) for item in items]


def sweep_dir_of(config: DictConfig) -> Path:
    """``hydra.sweep.dir`` of a multirun config as an absolute path (relative: from ``hydra.runtime.cwd``)."""
    cwd = Path(OmegaConf.select(config, "hydra.runtime.cwd", default=None) or os.getcwd())
    sweep = OmegaConf.select(config, "hydra.sweep.dir", default=None)
    if sweep is None:
        raise ValueError("hydra.sweep.dir is not set in the config")
    sweep_dir = Path(sweep)
    return sweep_dir if sweep_dir.is_absolute() else cwd / sweep_dir


class SweepStatusCallback(Callback):
    """Log a summary line of a multirun's failed jobs and exit with status 1 when any failed.

    The jobs are those this multirun set up under ``hydra.sweep.dir`` (see
    :func:`mind.report.sweep_records.sweep_job_statuses`); a job counts as failed unless its
    ``record.json`` says ``complete`` (a job killed while running, or with an unreadable record,
    fails too).

    Args:
        fail_on_job_errors: end the command with exit status 1 when a job failed; ``False`` only
            logs the summary.
        mtime_slack_s: a job folder written up to this many seconds before the multirun started
            still counts as this multirun's (file systems that store times in whole seconds).
    """

    def __init__(self, fail_on_job_errors: bool = True, mtime_slack_s: float = 2.0) -> None:
        if not isinstance(fail_on_job_errors, bool):
            raise ValueError(f"fail_on_job_errors: must be true or false, got {fail_on_job_errors!r}")
        self.fail_on_job_errors = fail_on_job_errors
        self.mtime_slack_s = float(mtime_slack_s)
        self.started: float | None = None
        self.failed: list[JobStatus] = []

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self.started = time.time()

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from mind.report.sweep_records import sweep_job_statuses

        sweep_dir = sweep_dir_of(config)
        since = None if self.started is None else self.started - self.mtime_slack_s
        jobs = sweep_job_statuses(sweep_dir, since=since) if sweep_dir.is_dir() else []
        self.failed = [j for j in jobs if not j.complete]
        if not self.failed:
            log.info("sweep %s: all %d jobs complete", sweep_dir, len(jobs))
            return
        details = "; ".join(
            f"{j.job}: {j.status}: {' '.join(str(j.error or '').split())[:200]}" for j in self.failed
        )
        log.error("sweep %s: %d of %d jobs failed -- %s", sweep_dir, len(self.failed), len(jobs), details)
        if self.fail_on_job_errors:
            raise SystemExit(
                f"{len(self.failed)} of {len(jobs)} jobs failed in {sweep_dir} (see the log above; "
                "fail_on_job_errors=false ends such a sweep with exit status 0)"
            )
