"""Table specifications: the rows, metric columns and the paper's values of a paper table.

Table specs live in YAML under ``conf/report/`` (``table1.yaml`` ...) and are loaded with
:func:`load_table_spec`; a malformed spec raises :class:`TableSpecError` naming the file and key.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from mind.report.labels import register_resolver
from mind.report.records import REPO_ROOT
from mind.report.sweep_records import RESERVED_COLUMNS, as_text, natural_key

DEFAULT_REPORT_DIR = REPO_ROOT / "conf" / "report"
ROW_KEY_SEPARATOR = "/"
_AGGREGATES = ("mean", "median")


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
        only: when given, the table keeps only the jobs whose value is one of these (Table III's
            main rows: the paper's planners of a sweep that also runs their ablation variants).
    """

    name: str
    source: str
    labels: Mapping[str, str] = field(default_factory=dict)
    only: tuple[str, ...] = ()

    def label(self, value: str) -> str:
        return self.labels.get(value, value)

    def rank(self, value: str) -> tuple[int, list[Any]]:
        """Sort key: labelled values in label order, then the others in natural order."""
        order = list(self.labels)
        return (order.index(value), []) if value in self.labels else (len(order), natural_key(value))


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
        interval: show the 95 % interval ``[lo, hi]`` beside our value, from the job metrics
            ``<metric>_ci95_lo`` / ``<metric>_ci95_hi`` (scaled like the value; a row of several
            jobs shows the aggregate of their bounds).
    """

    key: str
    metric: str
    header: str
    fmt: str = ".2f"
    scale: float = 1.0
    relative_to: Mapping[str, str] | None = None
    interval: bool = False

    @property
    def interval_metrics(self) -> tuple[str, str]:
        return f"{self.metric}_ci95_lo", f"{self.metric}_ci95_hi"


PAIRED_KINDS: tuple[str, ...] = ("share", "mean", "ratio")


@dataclass(frozen=True)
class PairedSpec:
    """A paired comparison below the table: one value of a row key against each other value, or each
    value against its own reference, on the episodes both ran (the same ``keys`` in each job's ``file``).

    Attributes:
        by: the row key whose values are compared (``method``).
        reference: the value compared with every other one (``aime``), or a mapping value -> the
            value it is compared with (Table III's ablations: each ablation row -> the paper planner it
            extends, ``${planner_ablations:}``); values the mapping leaves out are not compared.
        metrics: column of ``file`` -> ``share`` (a 0/1 outcome: exact McNemar test), ``mean``
            (Wilcoxon signed-rank test), or for ``NUM/DEN`` (two columns) ``ratio``: the ratio of
            their sums with a paired bootstrap interval of the difference (Table I's actorCR6 from
            ``num_collided/num_actors``); :mod:`mind.metrics.intervals`.
        keys: the columns that identify an episode in both jobs.
        file: the per-episode table each job writes.
    """

    by: str
    reference: str | Mapping[str, str]
    metrics: Mapping[str, str]
    keys: tuple[str, ...] = ("scenario_id", "seed")
    file: str = "episodes.csv"

    def __post_init__(self) -> None:
        bad = {k: v for k, v in self.metrics.items() if v not in PAIRED_KINDS}
        if not self.metrics or bad:
            raise TableSpecError(f"paired.metrics: column -> one of {PAIRED_KINDS}, got {dict(self.metrics)}")
        for metric, kind in self.metrics.items():
            if (kind == "ratio") != (metric.count("/") == 1):
                raise TableSpecError(f"paired.metrics.{metric}: a ratio is NUM/DEN (two columns), and only a ratio has '/'")
        if not self.keys:
            raise TableSpecError("paired.keys: at least one episode key column is needed")
        if isinstance(self.reference, Mapping):
            if not self.reference or any(o == r for o, r in self.reference.items()):
                raise TableSpecError(f"paired.reference: a mapping value -> another value, got {dict(self.reference)}")
        elif not isinstance(self.reference, str) or not self.reference:
            raise TableSpecError(f"paired.reference: a row value or a mapping value -> reference, got {self.reference!r}")

    def reference_of(self, value: str) -> str | None:
        """The value ``value`` is compared with; ``None`` for a reference or a value left out."""
        if isinstance(self.reference, Mapping):
            return self.reference.get(value)
        return None if value == self.reference else self.reference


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
        paired: optional :class:`PairedSpec` (a section below the table).
    """

    name: str
    title: str
    rows: tuple[RowKey, ...]
    columns: tuple[ColumnSpec, ...]
    paper: Mapping[tuple[str, ...], Mapping[str, float | None]] = field(default_factory=dict)
    reference: str = ""
    aggregate: str = "mean"
    paired: PairedSpec | None = None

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
            if col.interval and col.relative_to:
                raise TableSpecError(f"columns[{i}]: interval and relative_to do not combine (the bounds are not ratios)")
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
        if self.paired is not None and self.paired.by not in row_names:
            raise TableSpecError(f"paired.by: {self.paired.by!r} is not a row key (rows: {row_names})")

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
            known = {"name", "title", "rows", "columns", "paper", "reference", "aggregate", "paired"}
            unknown = set(data) - known
            if unknown:
                raise TableSpecError(f"{sorted(unknown)}: unknown keys (expected some of {sorted(known)})")
            for key in ("name", "rows", "columns"):
                if key not in data:
                    raise TableSpecError(f"{key}: missing")
            rows = tuple(
                _build(RowKey, r, f"rows[{i}]", convert={
                    "labels": _str_mapping, "only": lambda v, i=i: tuple(str(x) for x in _as_list(v, f"rows[{i}].only"))})
                for i, r in enumerate(_as_list(data["rows"], "rows"))
            )
            columns = tuple(
                _build(ColumnSpec, c, f"columns[{i}]",
                       convert={"relative_to": _str_mapping, "scale": float, "interval": _strict_bool})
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
                paired=None if data.get("paired") is None else _build(
                    PairedSpec, data["paired"], "paired",
                    convert={"metrics": _str_mapping, "keys": lambda v: tuple(str(x) for x in _as_list(v, "paired.keys")),
                             "reference": lambda v: _str_mapping(v) if isinstance(v, Mapping) else str(v)}),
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
    register_resolver()  # ${planner_labels:...} of conf/report/*.yaml: method labels of mind.report.labels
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
    return {as_text(k): str(v) for k, v in value.items()}


def _paper_number(value: Any, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TableSpecError(f"{where}: {value!r} is not a number (use null where the paper has none)")
    return float(value)


def _strict_bool(value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"expected true or false, got {value!r}")
    return value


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
