"""Multirun records -> tidy pandas frame -> the paper's tables (``results/<name>.md`` and ``.csv``).

The pipeline, one module per step:

1. :func:`mind.report.sweep_records.collect_records` reads a sweep's job folders into a tidy
   long-format :class:`pandas.DataFrame`, one row per job x metric; a job that did not complete
   appears as one row with its status and error and no metric, and the table is built from the
   other jobs.
2. :func:`build_table` (here) pivots that frame into a paper table described by a
   :class:`~mind.report.table_spec.TableSpec` (``conf/report/*.yaml``): one row per combination of
   the spec's row keys, our value (mean or median over the complete jobs of that row) beside the
   paper's for every column.
3. :func:`render_markdown` / :func:`render_csv` (here) give the two files' texts: the markdown
   header states the exact command, git revision and date, failed rows are marked ``failed`` and
   the failed jobs are listed with their errors.
4. :func:`mind.report.table_files.write_table_files` replaces ``<results_dir>/<name>.csv`` and
   ``.md`` together, then ``<name>.manifest.json`` with the hash of both.

:func:`write_table` runs the four steps. Re-aggregate a sweep by hand with
``python -m mind.report.tables <sweep_dir> --spec table2 [--results-dir results]``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import logging
import math
import os
import shlex
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mind.metrics.intervals import paired_mean_test, paired_ratio_difference, paired_share_test
from mind.report.commit_guard import UncommittedChangesError, check_committed_table
from mind.report.records import CODE_PATHS, REPO_ROOT, GitInfo, git_info
from mind.report.sweep_records import COMPLETE, FAILED, collect_records, read_json
from mind.report.table_files import TablePaths, write_table_files
from mind.report.table_spec import DEFAULT_REPORT_DIR, ColumnSpec, TableSpec, load_table_spec

log = logging.getLogger(__name__)

#: Cell of a value that was not run or not reported.
NOT_RUN = "—"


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
        code_fingerprints: distinct fingerprints of the code the jobs ran
            (:func:`mind.report.records.code_fingerprint`; one: every job ran the same code, even when
            their revisions differ in results or checkpoints only).
    """

    spec: TableSpec
    table: pd.DataFrame
    failed_jobs: pd.DataFrame
    revisions: tuple[str, ...] = ()
    code_fingerprints: tuple[str, ...] = ()
    paired: pd.DataFrame | None = None  # paired_comparisons(), when the spec asks for one

    @property
    def num_jobs(self) -> int:
        return int(self.table["jobs_total"].sum())

    @property
    def num_complete(self) -> int:
        return int(self.table["jobs_complete"].sum())


def selected_rows(spec: TableSpec, frame: pd.DataFrame) -> pd.DataFrame:
    """The rows of ``frame`` (row keys under their names) whose values pass every row key's ``only``."""
    for row in spec.rows:
        if row.only:
            frame = frame[frame[row.name].astype(str).isin(row.only)]
    return frame


def build_table(spec: TableSpec, frame: pd.DataFrame) -> TableResult:
    """Pivot a :func:`collect_records` frame (with the spec's row sources as columns) into ``spec``."""
    sources = [r.source for r in spec.rows]
    missing = [s for s in sources if s not in frame.columns]
    if missing:
        raise KeyError(f"table {spec.name}: row sources {missing} are not columns of the records frame")
    names = list(spec.row_names)
    frame = selected_rows(spec, frame.rename(columns=dict(zip(sources, names))))
    jobs = frame.drop_duplicates("job")[["job", *names, "status", "error"]]
    complete = frame[(frame["status"] == COMPLETE) & frame["metric"].notna()]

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

    metrics = [m for c in spec.columns for m in (c.metric, *(c.interval_metrics if c.interval else ()))]
    wanted = complete[complete["metric"].isin(metrics)]
    grouped = wanted.groupby([*names, "metric"], sort=False)["value"].agg(spec.aggregate)
    ours: dict[tuple[str, ...], dict[str, float]] = {}
    for index, value in grouped.items():
        *row, metric = _as_tuple(index)
        ours.setdefault(tuple(row), {})[metric] = float(value)
    counts: dict[tuple[str, ...], tuple[int, int]] = {}
    for index, statuses in jobs.groupby(names, sort=False)["status"]:
        counts[_as_tuple(index)] = (len(statuses), int((statuses == COMPLETE).sum()))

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
            if col.interval:
                for bound, metric in zip(("ci95_lo", "ci95_hi"), col.interval_metrics):
                    b = ours.get(row, {}).get(metric, math.nan)
                    entry[f"{col.key}_{bound}"] = b * col.scale if math.isfinite(b) else math.nan
            paper = spec.paper.get(row, {}).get(col.key)
            entry[f"{col.key}_paper"] = math.nan if paper is None else paper
        total, done = counts.get(row, (0, 0))
        entry["jobs_complete"], entry["jobs_total"] = done, total
        entry["status"] = (
            "not_run" if total == 0 else COMPLETE if done == total else "failed" if done == 0 else "partial"
        )
        records.append(entry)
    columns = [*names, *(k for c in spec.columns
                         for k in (c.key, *((f"{c.key}_ci95_lo", f"{c.key}_ci95_hi") if c.interval else ()),
                                   f"{c.key}_paper"))]
    table = pd.DataFrame(records, columns=[*columns, "jobs_complete", "jobs_total", "status"])
    failed = jobs[jobs["status"] != COMPLETE].reset_index(drop=True)
    return TableResult(spec=spec, table=table, failed_jobs=failed)


def _as_tuple(index_value: Any) -> tuple[str, ...]:
    return tuple(index_value) if isinstance(index_value, tuple) else (index_value,)


@dataclass(frozen=True)
class TableProvenance:
    """What the header of a table file states."""

    command: str
    git_revision: str
    date: str
    sweep_dir: str
    # why the table was written from uncommitted changes (mind.report.commit_guard); "" if not
    note: str = ""

    @classmethod
    def current(cls, sweep_dir: str | os.PathLike, command: str | None = None, note: str = "",
                git: GitInfo | None = None) -> TableProvenance:
        """``git``: the tree state to state (default: now); a command writing several tables takes it
        once, before the first, so that a table it wrote is not read as an uncommitted change."""
        info = git if git is not None else git_info()
        return cls(
            command=command if command is not None else current_command(),
            git_revision=info.revision + (" (uncommitted changes)" if info.dirty else ""),
            date=dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
            sweep_dir=str(sweep_dir),
            note=note,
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
    if provenance.note:
        lines.append(f"- note: {provenance.note}")
    if result.revisions:
        lines.append(f"- job revisions: {', '.join(f'`{r}`' for r in result.revisions)}")
    if len(result.code_fingerprints) == 1:
        lines.append(f"- job code: one fingerprint of {', '.join(CODE_PATHS)} for every job "
                     f"(`{result.code_fingerprints[0][:12]}`)"
                     + (": the revisions differ outside the code only" if len(result.revisions) > 1 else ""))
    elif result.code_fingerprints:
        lines.append(f"- job code: {len(result.code_fingerprints)} different fingerprints of {', '.join(CODE_PATHS)} "
                     f"({', '.join(f'`{c[:12]}`' for c in result.code_fingerprints)}): the jobs ran different code")
    if spec.reference:
        lines.append(f"- paper values: {spec.reference}")
    lines.append(
        f"- ours: {spec.aggregate} over the complete jobs of each row; {NOT_RUN} = not run / not reported"
    )
    if any(c.interval for c in spec.columns):
        lines.append("- [lo, hi]: 95 % intervals of each cell over its episodes (Wilson for shares, percentile "
                     "bootstrap for means; `mind.metrics.intervals`)")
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
    lines += _render_paired(result)
    return "\n".join(lines) + "\n"


def paired_comparisons(spec: TableSpec, frame: pd.DataFrame, sweep_dir: str | os.PathLike) -> pd.DataFrame:
    """The :class:`~mind.report.table_spec.PairedSpec` section: for every value of the other row keys
    and every value of ``paired.by`` that has a reference (:meth:`PairedSpec.reference_of`), the
    episodes both ran (inner join on ``paired.keys`` of the complete jobs' ``paired.file``) and per
    metric the reference's and the other's mean and the paired test's p-value (``<metric>_ref``,
    ``<metric>_other``, ``<metric>_p``; the compared value in ``reference``). Jobs without the file,
    and values whose reference has no job in the same group, are left out."""
    ps = spec.paired
    if ps is None:
        raise ValueError(f"table {spec.name}: no paired comparison in the spec")
    names = list(spec.row_names)
    jobs = selected_rows(spec, frame.rename(columns={r.source: r.name for r in spec.rows}))
    jobs = jobs[jobs["status"] == COMPLETE].drop_duplicates("job")[["job", *names]]
    episodes: dict[tuple[str, ...], list[pd.DataFrame]] = {}
    for _, job in jobs.iterrows():
        path = Path(sweep_dir) / str(job["job"]) / ps.file
        if path.is_file():
            episodes.setdefault(tuple(str(job[n]) for n in names), []).append(pd.read_csv(path))
    # one outcome per episode and row (a rerun's copy replaces the earlier one)
    tables = {row: pd.concat(parts, ignore_index=True).drop_duplicates(list(ps.keys), keep="last")
              for row, parts in episodes.items()}
    by = names.index(ps.by)
    out = []
    for other_row, other in tables.items():
        reference = ps.reference_of(other_row[by])
        if reference is None:
            continue
        ref_row = (*other_row[:by], reference, *other_row[by + 1:])
        if ref_row not in tables:
            continue
        pairs = tables[ref_row].merge(other, on=list(ps.keys), suffixes=("_ref", "_other"))
        entry: dict[str, Any] = dict(zip(names, other_row))
        entry["reference"] = reference
        entry["pairs"] = len(pairs)
        for metric, kind in ps.metrics.items():
            if kind == "ratio":
                num, den = metric.split("/")
                cols = [pairs[f"{c}_{side}"].to_numpy(dtype=np.float64) for side in ("ref", "other") for c in (num, den)]
                d, lo, hi, p = paired_ratio_difference(*cols)
                entry[f"{metric}_ref"] = float(cols[0].sum() / cols[1].sum()) if cols[1].sum() > 0 else math.nan
                entry[f"{metric}_other"] = float(cols[2].sum() / cols[3].sum()) if cols[3].sum() > 0 else math.nan
                entry[f"{metric}_p"], entry[f"{metric}_lo"], entry[f"{metric}_hi"] = p, lo, hi
                continue
            a = pairs[f"{metric}_ref"].to_numpy(dtype=np.float64)
            b = pairs[f"{metric}_other"].to_numpy(dtype=np.float64)
            finite = np.isfinite(a) & np.isfinite(b)  # a pair with a missing outcome is left out
            a, b = a[finite], b[finite]
            entry[f"{metric}_ref"] = float(np.mean(a)) if len(a) else math.nan
            entry[f"{metric}_other"] = float(np.mean(b)) if len(b) else math.nan
            if kind == "share":
                entry[f"{metric}_p"] = paired_share_test(a > 0.5, b > 0.5) if len(a) else math.nan
            else:
                entry[f"{metric}_p"] = paired_mean_test(a, b)
        out.append(entry)
    columns = [*names, "reference", "pairs", *(f"{m}_{s}" for m, k in ps.metrics.items()
                                   for s in ("ref", "other", "p", *(("lo", "hi") if k == "ratio" else ())))]
    order = [i for i in range(len(names)) if i != by] + [by]
    out.sort(key=lambda e: tuple(spec.rows[i].rank(e[names[i]]) for i in order))
    return pd.DataFrame(out, columns=columns)


def _render_paired(result: TableResult) -> list[str]:
    ps, df = result.spec.paired, result.paired
    if ps is None or df is None:
        return []
    by = next(r for r in result.spec.rows if r.name == ps.by)
    others = [r for r in result.spec.rows if r.name != ps.by]
    one = not isinstance(ps.reference, Mapping)
    whom = f"{by.label(ps.reference)} against each other {ps.by}" if one else f"each {ps.by} against its reference"
    lines = ["", f"Paired comparison on the same {Path(ps.file).stem}: {whom} "
             f"(reference vs other, two-sided p: exact McNemar for shares, Wilcoxon signed-rank for means, "
             f"paired bootstrap for ratios, with the 95 % interval of the difference reference - other):", ""]
    header = [r.name for r in others] + [ps.by] + ([] if one else ["reference"]) + ["pairs"]
    header += [f"{m} ({k})" for m, k in ps.metrics.items()]
    lines += [_md_row(header), _md_row(["---"] * (len(header) - len(ps.metrics) - 1) + ["---:"] * (1 + len(ps.metrics)))]
    for _, row in df.iterrows():
        cells = [r.label(str(row[r.name])) for r in others] + [by.label(str(row[ps.by]))]
        cells += ([] if one else [by.label(str(row["reference"]))]) + [str(int(row["pairs"]))]
        for m, kind in ps.metrics.items():
            p = row[f"{m}_p"]
            diff = (f"difference [{_number(row[f'{m}_lo'], '.4f')}, {_number(row[f'{m}_hi'], '.4f')}], "
                    if kind == "ratio" else "")
            cells.append(f"{_number(row[f'{m}_ref'], '.4f' if kind == 'ratio' else '.3f')} vs "
                         f"{_number(row[f'{m}_other'], '.4f' if kind == 'ratio' else '.3f')} ({diff}p = {_number(p, '.3g')})")
        lines.append(_md_row(cells))
    if not len(df):
        lines.append("(no pairs: no complete job wrote " + ps.file + ")")
    return lines


def render_csv(result: TableResult) -> str:
    return result.table.to_csv(index=False, lineterminator="\n")


def _our_cell(row: pd.Series, col: ColumnSpec) -> str:
    if row["status"] == "failed":
        return FAILED
    cell = _number(row[col.key], col.fmt)
    if col.interval and cell != NOT_RUN:
        lo, hi = row[f"{col.key}_ci95_lo"], row[f"{col.key}_ci95_hi"]
        if math.isfinite(lo) and math.isfinite(hi):
            cell += f" [{format(float(lo), col.fmt)}, {format(float(hi), col.fmt)}]"
    return cell


def _number(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return NOT_RUN
    return format(float(value), fmt)


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def write_table(
    spec: TableSpec,
    sweep_dir: str | os.PathLike,
    results_dir: str | os.PathLike,
    command: str | None = None,
    allow_dirty: bool = False,
    git: GitInfo | None = None,
) -> TablePaths:
    """Collect ``sweep_dir``, build ``spec`` and write ``<results_dir>/<name>.{csv,md}`` as a pair.

    See :func:`write_table_files` for how the two files are replaced together. Into the committed
    ``results/`` folder the table is refused from uncommitted code or configs unless ``allow_dirty``
    (:func:`mind.report.commit_guard.check_committed_table`; the header then says so).

    Raises:
        UncommittedChangesError: the refusal, before anything is read or written.
    """
    note = check_committed_table(spec.name, results_dir, allow_dirty) or ""
    frame = collect_records(sweep_dir, keys=[r.source for r in spec.rows])
    result = build_table(spec, frame)
    revisions, codes = _job_provenance(Path(sweep_dir), frame["job"].unique())
    result = replace(result, revisions=revisions, code_fingerprints=codes,
                     paired=paired_comparisons(spec, frame, sweep_dir) if spec.paired is not None else None)
    provenance = TableProvenance.current(Path(sweep_dir).resolve(), command, note=note, git=git)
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


def _job_provenance(sweep_dir: Path, jobs: Iterable[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The distinct git revisions and code fingerprints the jobs' records hold, in job order."""
    revisions: list[str] = []
    codes: list[str] = []
    for job in jobs:
        try:
            record = read_json(sweep_dir / job / "record.json")
        except ValueError:  # an unreadable record is a failed job (collect_records), with no revision
            continue
        if not record:
            continue
        if record.get("git_revision"):
            rev = str(record["git_revision"]) + (" (uncommitted changes)" if record.get("git_dirty") else "")
            if rev not in revisions:
                revisions.append(rev)
        code = (record.get("inputs") or {}).get("code")
        if code and code not in codes:
            codes.append(str(code))
    return tuple(revisions), tuple(codes)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mind.report.tables SWEEP_DIR --spec NAME``: rebuild tables from a finished sweep."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_dir", type=Path)
    parser.add_argument(
        "--spec", action="append", required=True, help="spec name in conf/report or a YAML path"
    )
    parser.add_argument("--results-dir", type=Path, default=REPO_ROOT / "results")
    parser.add_argument("--report-dir", type=Path, default=DEFAULT_REPORT_DIR)
    parser.add_argument(
        "--allow-dirty", action="store_true", help="write into results/ from uncommitted changes (said in the header)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    command = "python -m mind.report.tables " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    git = git_info()  # the tree before this command wrote any table
    for name in args.spec:
        spec = load_table_spec(name, args.report_dir)
        try:
            write_table(spec, args.sweep_dir, args.results_dir, command=command, allow_dirty=args.allow_dirty, git=git)
        except UncommittedChangesError as err:
            log.error("%s", err)
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
