"""Multirun records -> tidy pandas frame -> the paper's tables (``results/<name>.md`` and ``.csv``).

A Hydra multirun leaves one folder per job under the sweep dir (``<sweep_dir>/<subdir>/``) with
``record.json`` (written by :func:`mind.tasks.runner.run_task`), ``metrics.json`` on success and
``.hydra/{overrides,hydra}.yaml``. This module reads them without rerunning anything:

1. :func:`collect_records` -> a tidy long-format :class:`pandas.DataFrame`, one row per
   job x metric (columns ``job``, one column per override key, ``status``, ``error``, ``metric``,
   ``value``). Nested metric dicts are flattened with ``/`` (``{"overall": {"avg_min_ade6": 0.7}}``
   -> ``overall/avg_min_ade6``); non-numeric metric values (names, lists) are left out. A job that
   did not complete (failed, killed while running, with no record at all, or whose ``record.json``
   is truncated or corrupt) appears as one row with its status and error and no metric; the table
   is built from the other jobs.
2. :func:`build_table` pivots that frame into a paper table described by a :class:`TableSpec`:
   one row per combination of the spec's row keys, our value (mean or median over the complete
   jobs of that row) beside the paper's for every column.
3. :func:`write_table` renders ``<results_dir>/<name>.md`` (header with the exact command, git
   revision, date; failed rows marked ``failed``; a list of failed jobs with their errors) and
   ``<results_dir>/<name>.csv``, replaced together through temporary files, then
   ``<name>.manifest.json`` with the hash of both (:func:`write_table_files`); a failed
   aggregation leaves the previous pair as it was, and :func:`check_table_files` tells whether
   the pair on disk is the one the manifest names.

Table specs (row keys, columns, the paper's reference values) live in YAML under ``conf/report/``
(``table1.yaml`` ...), loaded with :func:`load_table_spec`. Re-aggregate a sweep by hand with
``python -m mind.report.tables <sweep_dir> --spec table2 [--results-dir results]``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import json
import logging
import math
import os
import shlex
import sys
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

from mind.report.records import REPO_ROOT, atomic_write_text, git_info
from mind.utils.locks import lock_directory

log = logging.getLogger(__name__)

DEFAULT_REPORT_DIR = REPO_ROOT / "conf" / "report"
RESERVED_COLUMNS = ("job", "status", "error", "metric", "value")
ROW_KEY_SEPARATOR = "/"
NOT_RUN = "—"
FAILED = "failed"
_AGGREGATES = ("mean", "median")
_COMPLETE = "complete"


# --------------------------------------------------------------------------------------------
# Table specification
# --------------------------------------------------------------------------------------------


class TableSpecError(ValueError):
    """A table spec (YAML file or mapping) is malformed; the message names the file and key."""


@dataclass(frozen=True)
class RowKey:
    """One key that identifies a table row.

    Attributes:
        name: column header in the table and CSV (``kind``, ``method``).
        source: where a job's value is read: an override key as typed on the command line
            (``data.kind``, ``planner``), else the Hydra group choice of that name
            (``hydra.runtime.choices``), else the dotted path in the job's resolved config.
        labels: raw value -> display label, in display order (``{ss: SS, aime: AIME}``); rows
            are ordered by it, unlabelled values follow in sorted order.
    """

    name: str
    source: str
    labels: Mapping[str, str] = field(default_factory=dict)

    def label(self, value: str) -> str:
        return self.labels.get(value, value)

    def rank(self, value: str) -> tuple[int, list[Any]]:
        """Sort key: labelled values in label order, then the others in natural order."""
        order = list(self.labels)
        return (order.index(value), []) if value in self.labels else (len(order), _natural_key(value))


@dataclass(frozen=True)
class ColumnSpec:
    """One metric column of a table.

    Attributes:
        key: short id, used for the CSV column and as the key of the paper's values.
        metric: flattened metric name in ``metrics.json`` (``overall/avg_min_ade6``).
        header: display name in the markdown table.
        fmt: ``format`` spec of both our value and the paper's (``.2f``).
        scale: our value is multiplied by this before display and CSV (fraction -> percent: 100).
        relative_to: when set, our value is divided by the value of the row that has these row-key
            values and the same others (``{method: ss}``: cost relative to single shot).
    """

    key: str
    metric: str
    header: str
    fmt: str = ".2f"
    scale: float = 1.0
    relative_to: Mapping[str, str] | None = None


@dataclass(frozen=True)
class TableSpec:
    """A paper table: rows, metric columns and the paper's reference values.

    Attributes:
        name: file stem of the outputs (``results/<name>.md``); letters, digits, ``_`` and ``-``.
        title: heading of the markdown file.
        rows: the row keys, outermost first.
        columns: the metric columns.
        paper: row-key values joined by ``/`` in ``rows`` order (``highway/aime``) -> column key ->
            the paper's number (``None`` where the paper gives none). Rows listed here appear in
            the table even when no job ran them.
        reference: where the paper's numbers come from (shown in the header).
        aggregate: how the complete jobs of one row combine: ``mean`` or ``median``.
    """

    name: str
    title: str
    rows: tuple[RowKey, ...]
    columns: tuple[ColumnSpec, ...]
    paper: Mapping[tuple[str, ...], Mapping[str, float | None]] = field(default_factory=dict)
    reference: str = ""
    aggregate: str = "mean"

    def __post_init__(self) -> None:
        if not self.name or not all(c.isalnum() or c in "_-" for c in self.name):
            raise TableSpecError(f"name: {self.name!r} must be non-empty letters, digits, '_' or '-'")
        if not self.rows:
            raise TableSpecError("rows: at least one row key is needed")
        if not self.columns:
            raise TableSpecError("columns: at least one column is needed")
        row_names = [r.name for r in self.rows]
        _check_unique(row_names, "rows[].name")
        _check_unique([c.key for c in self.columns], "columns[].key")
        clash = set(row_names) & set(RESERVED_COLUMNS + ("status", "jobs_complete", "jobs_total"))
        if clash:
            raise TableSpecError(f"rows[].name: {sorted(clash)} clash with the table's own columns")
        for i, col in enumerate(self.columns):
            try:
                format(1.0, col.fmt)
            except (ValueError, TypeError) as err:
                raise TableSpecError(f"columns[{i}].fmt: {col.fmt!r} is not a float format ({err})") from err
            if not math.isfinite(col.scale) or col.scale == 0:
                raise TableSpecError(f"columns[{i}].scale: {col.scale!r} must be finite and non-zero")
            unknown = set(col.relative_to or {}) - set(row_names)
            if unknown:
                raise TableSpecError(
                    f"columns[{i}].relative_to: {sorted(unknown)} are not row keys (rows: {row_names})"
                )
        col_keys = {c.key for c in self.columns}
        for row, values in self.paper.items():
            where = f"paper.{ROW_KEY_SEPARATOR.join(row)}"
            if len(row) != len(self.rows):
                raise TableSpecError(
                    f"{where}: needs {len(self.rows)} row values joined by '/' ({row_names})"
                )
            unknown = set(values) - col_keys
            if unknown:
                raise TableSpecError(f"{where}: {sorted(unknown)} are not column keys ({sorted(col_keys)})")
        if self.aggregate not in _AGGREGATES:
            raise TableSpecError(f"aggregate: {self.aggregate!r} is not one of {_AGGREGATES}")

    @property
    def row_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.rows)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "<mapping>") -> TableSpec:
        """Build from the YAML layout of ``conf/report/*.yaml``; errors name ``source`` and the key."""
        if isinstance(data, DictConfig):
            data = OmegaConf.to_container(data, resolve=True)  # type: ignore[assignment]
        if not isinstance(data, Mapping):
            raise TableSpecError(f"{source}: a table spec must be a mapping, got {type(data).__name__}")
        try:
            known = {"name", "title", "rows", "columns", "paper", "reference", "aggregate"}
            unknown = set(data) - known
            if unknown:
                raise TableSpecError(f"{sorted(unknown)}: unknown keys (expected some of {sorted(known)})")
            for key in ("name", "rows", "columns"):
                if key not in data:
                    raise TableSpecError(f"{key}: missing")
            rows = tuple(
                _build(RowKey, r, f"rows[{i}]", convert={"labels": _str_mapping})
                for i, r in enumerate(_as_list(data["rows"], "rows"))
            )
            columns = tuple(
                _build(ColumnSpec, c, f"columns[{i}]", convert={"relative_to": _str_mapping, "scale": float})
                for i, c in enumerate(_as_list(data["columns"], "columns"))
            )
            paper: dict[tuple[str, ...], dict[str, float | None]] = {}
            for row, values in (data.get("paper") or {}).items():
                if not isinstance(values, Mapping):
                    raise TableSpecError(f"paper.{row}: expected a mapping column key -> number")
                paper[tuple(str(row).split(ROW_KEY_SEPARATOR))] = {
                    str(k): _paper_number(v, f"paper.{row}.{k}") for k, v in values.items()
                }
            return cls(
                name=str(data["name"]),
                title=str(data.get("title", data["name"])),
                rows=rows,
                columns=columns,
                paper=paper,
                reference=str(data.get("reference", "")),
                aggregate=str(data.get("aggregate", "mean")),
            )
        except TableSpecError as err:
            raise TableSpecError(f"{source}: {err}") from None


def load_table_spec(
    spec: str | os.PathLike | Mapping[str, Any], report_dir: str | os.PathLike | None = None
) -> TableSpec:
    """A :class:`TableSpec` from a name (``table2`` -> ``<report_dir>/table2.yaml``), a path or a mapping.

    ``report_dir`` defaults to ``conf/report`` of this checkout.
    """
    if isinstance(spec, TableSpec):
        return spec
    if isinstance(spec, Mapping | DictConfig):
        return TableSpec.from_mapping(spec, source="<config>")
    path = Path(spec)
    if path.suffix not in (".yaml", ".yml") and len(path.parts) == 1:
        path = Path(report_dir if report_dir is not None else DEFAULT_REPORT_DIR) / f"{path.name}.yaml"
    if not path.is_file():
        available = sorted(p.stem for p in path.parent.glob("*.yaml")) if path.parent.is_dir() else []
        raise FileNotFoundError(f"table spec {path} not found (available in {path.parent}: {available})")
    try:
        data = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    except Exception as err:
        raise TableSpecError(f"{path}: cannot read YAML ({err})") from err
    return TableSpec.from_mapping(data, source=str(path))  # type: ignore[arg-type]


def _check_unique(names: Sequence[str], where: str) -> None:
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise TableSpecError(f"{where}: duplicated {dupes}")


def _as_list(value: Any, where: str) -> list[Any]:
    if not isinstance(value, list | tuple):
        raise TableSpecError(f"{where}: expected a list, got {type(value).__name__}")
    return list(value)


def _str_mapping(value: Any) -> dict[str, str] | None:
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise TableSpecError(f"expected a mapping, got {type(value).__name__}")
    return {_as_text(k): str(v) for k, v in value.items()}


def _paper_number(value: Any, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TableSpecError(f"{where}: {value!r} is not a number (use null where the paper has none)")
    return float(value)


def _build(cls: type, data: Any, where: str, convert: Mapping[str, Any]) -> Any:
    if not isinstance(data, Mapping):
        raise TableSpecError(f"{where}: expected a mapping, got {type(data).__name__}")
    names = set(cls.__dataclass_fields__)  # type: ignore[attr-defined]
    unknown = set(data) - names
    if unknown:
        raise TableSpecError(f"{where}: unknown keys {sorted(unknown)} (expected some of {sorted(names)})")
    kwargs = {}
    for key, value in data.items():
        try:
            kwargs[key] = convert[key](value) if key in convert else str(value)
        except (TypeError, ValueError) as err:
            raise TableSpecError(f"{where}.{key}: {err}") from None
    if cls is RowKey and kwargs.get("labels") is None:
        kwargs.pop("labels", None)
    try:
        return cls(**kwargs)
    except TypeError as err:
        raise TableSpecError(f"{where}: {err}") from None


# --------------------------------------------------------------------------------------------
# Records -> tidy frame
# --------------------------------------------------------------------------------------------


def find_job_dirs(sweep_dir: str | os.PathLike) -> list[Path]:
    """Job folders under ``sweep_dir``: those holding ``record.json`` or ``.hydra/overrides.yaml``.

    Hidden folders below the sweep dir (``.submitit``, ``.hydra`` itself) are not searched. The
    result is in natural order of the job path (``2`` before ``10``).
    """
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"sweep dir {sweep_dir} does not exist")
    found: set[Path] = set()
    for pattern in ("record.json", ".hydra/overrides.yaml"):
        for path in sweep_dir.rglob(pattern):
            job = path.parent if path.name == "record.json" else path.parent.parent
            rel = job.relative_to(sweep_dir)
            if not any(part.startswith(".") for part in rel.parts):
                found.add(job)
    return sorted(found, key=lambda p: _natural_key(p.relative_to(sweep_dir).as_posix()))


def collect_records(sweep_dir: str | os.PathLike, keys: Iterable[str] = ()) -> pd.DataFrame:
    """Tidy long-format frame of every job under ``sweep_dir`` (see the module docstring).

    Args:
        sweep_dir: the multirun sweep dir (``hydra.sweep.dir``).
        keys: extra sources (``planner``, ``data.kind``) to add as columns for every job, read from
            its overrides, else its Hydra group choices, else its resolved config (see
            :class:`RowKey`). A key found nowhere for some job raises ``KeyError`` naming it.

    Returns:
        Columns ``job`` (job folder relative to the sweep dir), every override key, every extra
        key, ``status`` (``complete`` | ``failed`` | ``running`` | ``missing``; ``failed`` also for an
        unreadable ``record.json``, with the parse error as ``error``), ``error``,
        ``metric`` and ``value`` (float). Override and key values are strings.
    """
    sweep_dir = Path(sweep_dir)
    keys = list(dict.fromkeys(keys))
    rows: list[dict[str, Any]] = []
    for job_dir in find_job_dirs(sweep_dir):
        job = job_dir.relative_to(sweep_dir).as_posix() or "."
        overrides = _read_overrides(job_dir)
        clash = set(overrides) & set(RESERVED_COLUMNS)
        if clash:
            raise ValueError(f"{job_dir}: override keys {sorted(clash)} clash with the frame's own columns")
        record, status, error = _job_status(job_dir, job)
        base: dict[str, Any] = {"job": job, **overrides}
        for key in keys:
            if key not in base:
                base[key] = _lookup(job_dir, key, overrides, record)
        metrics: dict[str, float] = {}
        if status == _COMPLETE:
            try:
                raw = _read_json(job_dir / "metrics.json")
            except ValueError as err:
                raw = None
                if not (record or {}).get("metrics"):
                    status, error = FAILED, str(err)
                fallback = "using the record's metrics" if status == _COMPLETE else "counted as failed"
                log.warning("job %s: %s; %s", job, err, fallback)
            metrics = flatten_metrics(raw if raw is not None else (record or {}).get("metrics") or {})
        if not metrics:
            rows.append({**base, "status": status, "error": error, "metric": None, "value": np.nan})
        for name, value in metrics.items():
            rows.append({**base, "status": status, "error": error, "metric": name, "value": value})
    columns = ["job", *sorted({k for r in rows for k in r} - set(RESERVED_COLUMNS) - set(keys)), *keys]
    columns += [c for c in RESERVED_COLUMNS if c != "job"]
    frame = pd.DataFrame(rows, columns=list(dict.fromkeys(columns)))
    frame["value"] = frame["value"].astype(float)
    return frame


@dataclass(frozen=True)
class JobStatus:
    """How one job of a sweep ended, read from its folder.

    Attributes:
        job: the job folder relative to the sweep dir.
        status: ``complete`` | ``failed`` (also for an unreadable ``record.json``) | ``running``
            (killed or still going) | ``missing`` (no record) | another status a record states.
        error: the recorded error, or what is wrong with the folder; ``None`` when complete.
    """

    job: str
    status: str
    error: str | None

    @property
    def complete(self) -> bool:
        return self.status == _COMPLETE


def sweep_job_statuses(sweep_dir: str | os.PathLike, since: float | None = None) -> list[JobStatus]:
    """The status of every job under ``sweep_dir`` (:func:`find_job_dirs`), by the rules of :func:`collect_records`.

    Args:
        sweep_dir: the multirun sweep dir.
        since: Unix time in s; when given, only the jobs set up at or after it are returned: those
            whose ``.hydra/overrides.yaml`` or ``record.json`` was written since (Hydra rewrites
            the former for every job it launches, also one that :func:`mind.tasks.runner.run_task`
            then skips as complete). Folders of earlier sweeps into the same dir are left out.
    """
    sweep_dir = Path(sweep_dir)
    out = []
    for job_dir in find_job_dirs(sweep_dir):
        if since is not None and _last_setup_time(job_dir) < since:
            continue
        job = job_dir.relative_to(sweep_dir).as_posix() or "."
        _, status, error = _job_status(job_dir, job)
        out.append(JobStatus(job=job, status=status, error=error))
    return out


def _last_setup_time(job_dir: Path) -> float:
    times = [p.stat().st_mtime for p in (job_dir / ".hydra" / "overrides.yaml", job_dir / "record.json") if p.is_file()]
    return max(times, default=-math.inf)


def _job_status(job_dir: Path, job: str) -> tuple[dict[str, Any] | None, str, str | None]:
    """``(record or None, status, error)`` of one job folder."""
    try:
        record = _read_json(job_dir / "record.json")
    except ValueError as err:  # truncated or corrupt: this job failed, the others still count
        log.warning("job %s counted as failed: %s", job, err)
        return None, FAILED, str(err)
    if record is None:
        return None, "missing", "no record.json (the job never started or was killed before)"
    status = str(record.get("status", "missing"))
    error = record.get("error")
    if status == "running":
        error = "job did not finish (record still 'running': killed, timed out, or still running)"
    return record, status, None if status == _COMPLETE else error


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """Nested metric dict -> ``{"a/b": float}``; non-numeric leaves are left out."""
    out: dict[str, float] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, prefix=f"{name}/"))
        elif isinstance(value, bool | int | float | np.number) and not isinstance(value, str):
            out[name] = float(value)
        else:
            log.debug("metric %s is not a number (%s); left out of the tables", name, type(value).__name__)
    return out


def _read_overrides(job_dir: Path) -> dict[str, str]:
    path = job_dir / ".hydra" / "overrides.yaml"
    if not path.is_file():
        return {}
    try:
        lines = OmegaConf.to_container(OmegaConf.load(path))
        parsed = OverridesParser.create().parse_overrides([str(x) for x in lines or []])  # type: ignore[union-attr]
    except Exception as err:
        raise ValueError(f"{path}: cannot parse the job's overrides ({err})") from err
    out = {}
    for override in parsed:
        if override.is_delete():
            continue
        value = override.value()
        out[override.key_or_group] = (
            _as_text(value) if _is_scalar(value) else override.get_value_element_as_str()
        )
    return out


def _lookup(job_dir: Path, key: str, overrides: Mapping[str, str], record: Mapping[str, Any] | None) -> str:
    if key in overrides:
        return overrides[key]
    choices = _read_choices(job_dir)
    if key in choices and choices[key] is not None:
        return _as_text(choices[key])
    config = (record or {}).get("config")
    if config is None:
        config_path = job_dir / ".hydra" / "config.yaml"
        if config_path.is_file():
            config = OmegaConf.to_container(OmegaConf.load(config_path), resolve=False)
    node: Any = config
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise KeyError(
                f"{job_dir}: key {key!r} is in neither the job's overrides, its Hydra group choices, nor its config"
            )
        node = node[part]
    if not _is_scalar(node):
        raise KeyError(f"{job_dir}: key {key!r} is a {type(node).__name__} in the job's config, not a value")
    return _as_text(node)


def _read_choices(job_dir: Path) -> dict[str, Any]:
    path = job_dir / ".hydra" / "hydra.yaml"
    if not path.is_file():
        return {}
    try:
        node = OmegaConf.load(path)
        return OmegaConf.to_container(node.hydra.runtime.choices, resolve=False)  # type: ignore[return-value]
    except Exception as err:
        log.warning("%s: no Hydra group choices (%s)", path, err)
        return {}


def _read_json(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: unreadable JSON ({err})") from err
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def _is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, str | bool | int | float)


def _as_text(value: Any) -> str:
    """Canonical text of a scalar so that override and config values compare equal."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _natural_key(text: str) -> list[Any]:
    parts: list[Any] = []
    digits = ""
    for ch in text + "\0":
        if ch.isdigit():
            digits += ch
            continue
        if digits:
            parts.append((0, int(digits)))
            digits = ""
        if ch != "\0":
            parts.append((1, ch))
    return parts


# --------------------------------------------------------------------------------------------
# Tidy frame -> paper table
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TableResult:
    """A built table.

    Attributes:
        spec: the spec it was built from.
        table: one row per table row: the row keys (raw values), for every column ``<key>`` (ours,
            scaled, NaN when not available) and ``<key>_paper``, then ``jobs_complete``,
            ``jobs_total`` and ``status`` (``complete`` | ``partial`` | ``failed`` | ``not_run``).
        failed_jobs: the jobs that did not complete: ``job``, the row keys, ``status``, ``error``.
        revisions: distinct git revisions recorded by the jobs.
    """

    spec: TableSpec
    table: pd.DataFrame
    failed_jobs: pd.DataFrame
    revisions: tuple[str, ...] = ()

    @property
    def num_jobs(self) -> int:
        return int(self.table["jobs_total"].sum())

    @property
    def num_complete(self) -> int:
        return int(self.table["jobs_complete"].sum())


def build_table(spec: TableSpec, frame: pd.DataFrame) -> TableResult:
    """Pivot a :func:`collect_records` frame (with the spec's row sources as columns) into ``spec``."""
    sources = [r.source for r in spec.rows]
    missing = [s for s in sources if s not in frame.columns]
    if missing:
        raise KeyError(f"table {spec.name}: row sources {missing} are not columns of the records frame")
    names = list(spec.row_names)
    frame = frame.rename(columns=dict(zip(sources, names)))
    jobs = frame.drop_duplicates("job")[["job", *names, "status", "error"]]
    complete = frame[(frame["status"] == _COMPLETE) & frame["metric"].notna()]

    known_metrics = set(complete["metric"].unique())
    for col in spec.columns:
        if len(complete) and col.metric not in known_metrics:
            log.warning(
                "table %s: metric %r (column %s) is in no complete job; recorded metrics: %s",
                spec.name,
                col.metric,
                col.key,
                sorted(known_metrics),
            )

    wanted = complete[complete["metric"].isin([c.metric for c in spec.columns])]
    grouped = wanted.groupby([*names, "metric"], sort=False)["value"].agg(spec.aggregate)
    ours: dict[tuple[str, ...], dict[str, float]] = {}
    for index, value in grouped.items():
        *row, metric = _as_tuple(index)
        ours.setdefault(tuple(row), {})[metric] = float(value)
    counts: dict[tuple[str, ...], tuple[int, int]] = {}
    for index, statuses in jobs.groupby(names, sort=False)["status"]:
        counts[_as_tuple(index)] = (len(statuses), int((statuses == _COMPLETE).sum()))

    ordered = sorted(
        set(counts) | set(spec.paper), key=lambda row: tuple(k.rank(v) for k, v in zip(spec.rows, row))
    )
    records = []
    for row in ordered:
        entry: dict[str, Any] = dict(zip(names, row))
        for col in spec.columns:
            value = ours.get(row, {}).get(col.metric, math.nan)
            if col.relative_to:
                base = tuple(col.relative_to.get(n, v) for n, v in zip(names, row))
                value = value / ours.get(base, {}).get(col.metric, math.nan)
            entry[col.key] = value * col.scale if math.isfinite(value) else math.nan
            paper = spec.paper.get(row, {}).get(col.key)
            entry[f"{col.key}_paper"] = math.nan if paper is None else paper
        total, done = counts.get(row, (0, 0))
        entry["jobs_complete"], entry["jobs_total"] = done, total
        entry["status"] = (
            "not_run" if total == 0 else _COMPLETE if done == total else "failed" if done == 0 else "partial"
        )
        records.append(entry)
    columns = [*names, *(k for c in spec.columns for k in (c.key, f"{c.key}_paper"))]
    table = pd.DataFrame(records, columns=[*columns, "jobs_complete", "jobs_total", "status"])
    failed = jobs[jobs["status"] != _COMPLETE].reset_index(drop=True)
    return TableResult(spec=spec, table=table, failed_jobs=failed)


def _as_tuple(index_value: Any) -> tuple[str, ...]:
    return tuple(index_value) if isinstance(index_value, tuple) else (index_value,)


# --------------------------------------------------------------------------------------------
# Rendering and writing
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TableProvenance:
    """What the header of a table file states."""

    command: str
    git_revision: str
    date: str
    sweep_dir: str

    @classmethod
    def current(cls, sweep_dir: str | os.PathLike, command: str | None = None) -> TableProvenance:
        info = git_info()
        return cls(
            command=command if command is not None else current_command(),
            git_revision=info.revision + (" (uncommitted changes)" if info.dirty else ""),
            date=dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
            sweep_dir=str(sweep_dir),
        )


def current_command() -> str:
    """The command line of this process, as it can be pasted into a shell."""
    return "python " + shlex.join(sys.argv)


def render_markdown(result: TableResult, provenance: TableProvenance) -> str:
    """The markdown file: header, the table (ours beside the paper's), the failed jobs."""
    spec = result.spec
    lines = [
        f"# {spec.title}",
        "",
        f"- command: `{provenance.command}`",
        f"- git revision: `{provenance.git_revision}`",
        f"- date: {provenance.date}",
        f"- sweep dir: `{provenance.sweep_dir}`",
        f"- jobs: {result.num_jobs} ({result.num_complete} complete, {result.num_jobs - result.num_complete} failed)",
    ]
    if result.revisions:
        lines.append(f"- job revisions: {', '.join(f'`{r}`' for r in result.revisions)}")
    if spec.reference:
        lines.append(f"- paper values: {spec.reference}")
    lines.append(
        f"- ours: {spec.aggregate} over the complete jobs of each row; {NOT_RUN} = not run / not reported"
    )
    lines.append("")
    header = [spec.rows[i].name for i in range(len(spec.rows))]
    for col in spec.columns:
        header += [f"{col.header} (ours)", f"{col.header} (paper)"]
    header.append("jobs")
    align = ["---"] * len(spec.rows) + ["---:"] * (2 * len(spec.columns) + 1)
    lines += [_md_row(header), _md_row(align)]
    for _, row in result.table.iterrows():
        cells = [key.label(str(row[key.name])) for key in spec.rows]
        for col in spec.columns:
            cells.append(_our_cell(row, col))
            cells.append(_number(row[f"{col.key}_paper"], col.fmt))
        cells.append(f"{row['jobs_complete']}/{row['jobs_total']}")
        lines.append(_md_row(cells))
    if len(result.failed_jobs):
        lines += ["", "Failed jobs:", ""]
        for _, job in result.failed_jobs.iterrows():
            keys = ", ".join(f"{k.name}={k.label(str(job[k.name]))}" for k in spec.rows)
            error = " ".join(str(job["error"] or job["status"]).split())[:300]
            lines.append(f"- `{job['job']}` ({keys}): {job['status']}: {error}")
    return "\n".join(lines) + "\n"


def render_csv(result: TableResult) -> str:
    return result.table.to_csv(index=False, lineterminator="\n")


def _our_cell(row: pd.Series, col: ColumnSpec) -> str:
    return FAILED if row["status"] == "failed" else _number(row[col.key], col.fmt)


def _number(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return NOT_RUN
    return format(float(value), fmt)


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


@dataclass(frozen=True)
class TablePaths:
    markdown: Path
    csv: Path

    @property
    def manifest(self) -> Path:
        """``<name>.manifest.json`` beside the two files (see :func:`check_table_files`)."""
        return self.csv.with_name(self.csv.stem + MANIFEST_SUFFIX)


MANIFEST_SUFFIX = ".manifest.json"


class TableFilesError(ValueError):
    """A table's ``.csv`` and ``.md`` are not the pair its manifest names; the message says which file."""


def table_paths(results_dir: str | os.PathLike, name: str) -> TablePaths:
    results_dir = Path(results_dir)
    return TablePaths(markdown=results_dir / f"{name}.md", csv=results_dir / f"{name}.csv")


def write_table(
    spec: TableSpec,
    sweep_dir: str | os.PathLike,
    results_dir: str | os.PathLike,
    command: str | None = None,
) -> TablePaths:
    """Collect ``sweep_dir``, build ``spec`` and write ``<results_dir>/<name>.{csv,md}`` as a pair.

    See :func:`write_table_files` for how the two files are replaced together.
    """
    frame = collect_records(sweep_dir, keys=[r.source for r in spec.rows])
    result = build_table(spec, frame)
    revisions = _job_revisions(Path(sweep_dir), frame["job"].unique())
    result = replace(result, revisions=revisions)
    provenance = TableProvenance.current(Path(sweep_dir).resolve(), command)
    paths = write_table_files(
        results_dir, spec.name, csv=render_csv(result), markdown=render_markdown(result, provenance)
    )
    log.info(
        "table %s: %d jobs (%d complete) -> %s, %s",
        spec.name,
        result.num_jobs,
        result.num_complete,
        paths.markdown,
        paths.csv,
    )
    return paths


def write_table_files(results_dir: str | os.PathLike, name: str, *, csv: str, markdown: str) -> TablePaths:
    """Replace ``<name>.csv`` and ``<name>.md`` in ``results_dir`` together, then their manifest.

    Under a lock on ``results_dir`` (two aggregations of one folder take turns):

    1. temporary files ``.<name>.{csv,md,manifest.json}.*.tmp`` left by a writer that was killed
       are removed (no live writer can own them while the lock is held);
    2. both texts are written to temporary files in ``results_dir`` and flushed to disk; a
       failure here leaves the previous pair untouched;
    3. ``os.replace`` puts the CSV in place, then the markdown file;
    4. ``<name>.manifest.json`` is written (atomically) with the SHA-256 of both files.

    An error in steps 3-4 restores the files already replaced to their previous content (or
    removes them if there were none). Only a process killed between the two renames of step 3
    (microseconds) can leave the new CSV beside the old markdown file; a reader can tell, because
    the manifest still names the previous pair until step 4: :func:`check_table_files` then
    raises, and the next write puts a matching pair in place. A reader who opens the files
    between steps 3 and 4 is told the same about a pair that is in fact new and whole.
    """
    results_dir = Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    paths = table_paths(results_dir, name)
    texts = ((paths.csv, csv), (paths.markdown, markdown))
    with lock_directory(results_dir) as locked:
        if locked:
            _remove_stray_temps(results_dir, (paths.csv, paths.markdown, paths.manifest))
        temps: list[Path] = []
        previous = {path: path.read_text() if path.is_file() else None for path, _ in texts}
        previous[paths.manifest] = paths.manifest.read_text() if paths.manifest.is_file() else None
        replaced: list[Path] = []
        try:
            for path, text in texts:
                temps.append(_write_temp(path, text))
            for tmp, (path, _) in zip(temps, texts):
                os.replace(tmp, path)
                replaced.append(path)
            manifest = {
                "table": name,
                "files": {path.name: hashlib.sha256(text.encode()).hexdigest() for path, text in texts},
            }
            atomic_write_text(paths.manifest, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
            replaced.append(paths.manifest)
        except BaseException:
            for tmp in temps:
                tmp.unlink(missing_ok=True)
            for path in reversed(replaced):
                try:
                    if previous[path] is None:
                        path.unlink(missing_ok=True)
                    else:
                        atomic_write_text(path, previous[path])  # type: ignore[arg-type]
                except BaseException:  # noqa: BLE001 - the original error is the one to report
                    log.exception("could not restore %s", path)
            raise
        _fsync_directory(results_dir)
    return paths


def check_table_files(results_dir: str | os.PathLike, name: str) -> TablePaths:
    """Check that ``<name>.csv`` and ``<name>.md`` are the pair ``<name>.manifest.json`` names.

    Raises:
        FileNotFoundError: one of the three files is missing.
        TableFilesError: a file's content is not the one the manifest records (a write of the pair
            was cut short, or a file was edited by hand), or the manifest is unreadable.
    """
    paths = table_paths(results_dir, name)
    for path in (paths.csv, paths.markdown, paths.manifest):
        if not path.is_file():
            raise FileNotFoundError(f"table {name}: {path} not found")
    try:
        recorded = json.loads(paths.manifest.read_text())["files"]
    except (ValueError, KeyError, TypeError) as err:
        raise TableFilesError(f"{paths.manifest}: unreadable manifest ({err!r})") from err
    for path in (paths.csv, paths.markdown):
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if recorded.get(path.name) != digest:
            raise TableFilesError(
                f"{path}: content differs from {paths.manifest.name} (a write of the pair was cut short "
                f"or the file was edited); rebuild the table to get a matching pair"
            )
    return paths


def _write_temp(path: Path, text: str) -> Path:
    """``text`` in a new temporary file ``.<path.name>.*.tmp`` beside ``path``, flushed to disk."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o644)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return Path(tmp)


def _remove_stray_temps(folder: Path, targets: Iterable[Path]) -> None:
    for target in targets:
        for stray in folder.glob(f".{target.name}.*.tmp"):
            log.info("removing %s, left by an interrupted write of %s", stray, target.name)
            stray.unlink(missing_ok=True)


def _fsync_directory(folder: Path) -> None:
    """Make the renames in ``folder`` durable (where the platform allows it)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _job_revisions(sweep_dir: Path, jobs: Iterable[str]) -> tuple[str, ...]:
    revisions: list[str] = []
    for job in jobs:
        try:
            record = _read_json(sweep_dir / job / "record.json")
        except ValueError:  # an unreadable record is a failed job (collect_records), with no revision
            continue
        if record and record.get("git_revision"):
            rev = str(record["git_revision"]) + (" (uncommitted changes)" if record.get("git_dirty") else "")
            if rev not in revisions:
                revisions.append(rev)
    return tuple(revisions)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mind.report.tables SWEEP_DIR --spec NAME``: rebuild tables from a finished sweep."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_dir", type=Path)
    parser.add_argument(
        "--spec", action="append", required=True, help="spec name in conf/report or a YAML path"
    )
    parser.add_argument("--results-dir", type=Path, default=REPO_ROOT / "results")
    parser.add_argument("--report-dir", type=Path, default=DEFAULT_REPORT_DIR)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    command = "python -m mind.report.tables " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    for name in args.spec:
        write_table(load_table_spec(name, args.report_dir), args.sweep_dir, args.results_dir, command=command)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
