"""A multirun sweep's job folders -> one tidy long-format frame (one row per job x metric).

A Hydra multirun leaves one folder per job under the sweep dir (``<sweep_dir>/<subdir>/``) with
``record.json`` (written by :func:`mind.tasks.runner.run_task`), ``metrics.json`` on success and
``.hydra/{overrides,hydra}.yaml``. :func:`collect_records` reads them without rerunning anything:
columns ``job``, one column per override key, ``status``, ``error``, ``metric``, ``value``.
Nested metric dicts are flattened with ``/`` (``{"overall": {"avg_min_ade6": 0.7}}`` ->
``overall/avg_min_ade6``); non-numeric metric values (names, lists) are left out. A job that did
not complete (failed, killed while running, with no record at all, or whose ``record.json`` is
truncated or corrupt) appears as one row with its status and error and no metric.
:func:`sweep_job_statuses` reads only how each job ended.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

log = logging.getLogger(__name__)

#: Columns of the records frame besides the override keys.
RESERVED_COLUMNS = ("job", "status", "error", "metric", "value")
#: Status of a job that completed, and of one that failed (also: an unreadable record).
COMPLETE = "complete"
FAILED = "failed"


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
    return sorted(found, key=lambda p: natural_key(p.relative_to(sweep_dir).as_posix()))


def collect_records(sweep_dir: str | os.PathLike, keys: Iterable[str] = ()) -> pd.DataFrame:
    """Tidy long-format frame of every job under ``sweep_dir`` (see the module docstring).

    Args:
        sweep_dir: the multirun sweep dir (``hydra.sweep.dir``).
        keys: extra sources (``planner``, ``data.kind``) to add as columns for every job, read from
            its overrides, else its Hydra group choices, else its resolved config (see
            :class:`RowKey`). A key found nowhere for some job raises ``KeyError`` naming it.

    Returns:
        Columns ``job`` (job folder relative to the sweep dir), every override key, every extra
        key, ``status`` (``complete`` | ``failed`` | ``running`` | ``interrupted`` | ``missing``; ``failed``
        also for an unreadable ``record.json``, with the parse error as ``error``), ``error``,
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
        if status == COMPLETE:
            try:
                raw = read_json(job_dir / "metrics.json")
            except ValueError as err:
                raw = None
                if not (record or {}).get("metrics"):
                    status, error = FAILED, str(err)
                fallback = "using the record's metrics" if status == COMPLETE else "counted as failed"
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
            (killed or still going) | ``interrupted`` (stopped by SIGTERM / SIGINT: re-run to resume) |
            ``missing`` (no record) | another status a record states.
        error: the recorded error, or what is wrong with the folder; ``None`` when complete.
    """

    job: str
    status: str
    error: str | None

    @property
    def complete(self) -> bool:
        return self.status == COMPLETE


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
        record = read_json(job_dir / "record.json")
    except ValueError as err:  # truncated or corrupt: this job failed, the others still count
        log.warning("job %s counted as failed: %s", job, err)
        return None, FAILED, str(err)
    if record is None:
        return None, "missing", "no record.json (the job never started or was killed before)"
    status = str(record.get("status", "missing"))
    error = record.get("error")
    if status == "running":
        error = "job did not finish (record still 'running': killed, timed out, or still running)"
    return record, status, None if status == COMPLETE else error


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
            as_text(value) if _is_scalar(value) else override.get_value_element_as_str()
        )
    return out


def _lookup(job_dir: Path, key: str, overrides: Mapping[str, str], record: Mapping[str, Any] | None) -> str:
    if key in overrides:
        return overrides[key]
    choices = _read_choices(job_dir)
    if key in choices and choices[key] is not None:
        return as_text(choices[key])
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
    return as_text(node)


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


def read_json(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``, ``None`` when the file is missing; ``ValueError`` naming the
    file when it is unreadable or not an object."""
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


def as_text(value: Any) -> str:
    """Canonical text of a scalar so that override and config values compare equal."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def natural_key(text: str) -> list[Any]:
    """Sort key of ``text`` with digit runs compared as numbers (``2`` before ``10``)."""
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
