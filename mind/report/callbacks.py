"""Hydra callback that turns a finished multirun into the paper's tables.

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
``strict: true`` the error is re-raised after logging (the command then exits non-zero).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, ListConfig, OmegaConf

from mind.report.records import REPO_ROOT

if TYPE_CHECKING:
    from mind.report.tables import TablePaths, TableSpec

log = logging.getLogger(__name__)


class AggregateTablesCallback(Callback):
    """Build the table(s) of a multirun sweep in ``on_multirun_end``.

    Args:
        spec: a spec name in ``report_dir`` (``table2``), a YAML path, a spec mapping, or a list of
            these. ``None`` uses the composed config's ``report`` node (a name or a mapping).
        results_dir: folder of the outputs; a relative path is taken from the directory the
            command was started in (``hydra.runtime.cwd``).
        report_dir: folder of the spec YAML files (default ``conf/report`` of this checkout).
        strict: re-raise an aggregation error after logging it.
    """

    def __init__(
        self,
        spec: str | os.PathLike | Mapping[str, Any] | TableSpec | Sequence[Any] | None = None,
        results_dir: str | os.PathLike = "results",
        report_dir: str | os.PathLike | None = None,
        strict: bool = False,
    ) -> None:
        if isinstance(spec, DictConfig | ListConfig):
            spec = OmegaConf.to_container(spec, resolve=True)  # type: ignore[assignment]
        self.spec = spec
        self.results_dir = Path(results_dir)
        self.report_dir = Path(report_dir) if report_dir is not None else REPO_ROOT / "conf" / "report"
        self.strict = bool(strict)
        self.written: list[TablePaths] = []

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        # imported here so that pandas is loaded only when a sweep ends, not at every Hydra start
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
        for spec in specs:
            try:
                self.written.append(write_table(spec, sweep_dir, results_dir))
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
            raise RuntimeError(f"{len(errors)} table aggregation(s) failed; first: {errors[0]}") from errors[
                0
            ]

    def _paths(self, config: DictConfig) -> tuple[Path, Path]:
        cwd = Path(OmegaConf.select(config, "hydra.runtime.cwd", default=None) or os.getcwd())
        sweep = OmegaConf.select(config, "hydra.sweep.dir", default=None)
        if sweep is None:
            raise ValueError("hydra.sweep.dir is not set in the config")
        sweep_dir = Path(sweep)
        sweep_dir = sweep_dir if sweep_dir.is_absolute() else cwd / sweep_dir
        results_dir = self.results_dir if self.results_dir.is_absolute() else cwd / self.results_dir
        return sweep_dir, results_dir

    def _specs(self, config: DictConfig) -> list[TableSpec]:
        from mind.report.tables import load_table_spec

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
