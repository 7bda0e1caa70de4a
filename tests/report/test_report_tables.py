"""Records -> tidy frame -> paper table, on hand-made job folders (no subprocess)."""

from __future__ import annotations

import json
import logging
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from mind.report.callbacks import AggregateTablesCallback
from mind.report.sweep_records import collect_records, flatten_metrics
from mind.report.table_files import TableFilesError, check_table_files, write_table_files
from mind.report.table_spec import TableSpec, TableSpecError, load_table_spec
from mind.report.tables import build_table, write_table
from mind.tasks import runner

SPEC = {
    "name": "demo",
    "title": "Demo",
    "rows": [
        {"name": "kind", "source": "data.kind", "labels": {"street": "Street", "highway": "Highway"}},
        {"name": "method", "source": "planner", "labels": {"ss": "SS", "aime": "AIME"}},
    ],
    "columns": [
        {"key": "cov", "metric": "tree/coverage", "header": "Coverage (%)", "fmt": ".1f", "scale": 100},
        {
            "key": "cost",
            "metric": "tree/wall_time_s",
            "header": "Cost",
            "fmt": ".2f",
            "relative_to": {"method": "ss"},
        },
    ],
    "paper": {"highway/ss": {"cov": 93.6, "cost": 1.0}, "highway/aime": {"cov": 96.4, "cost": 2.7}},
    "aggregate": "mean",
}


def make_job(
    sweep: Path,
    num: str,
    overrides: list[str],
    status: str = "complete",
    metrics: dict | None = None,
    config: dict | None = None,
    choices: dict | None = None,
    error: str | None = None,
    record: bool = True,
) -> Path:
    job = sweep / num
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(OmegaConf.to_yaml(overrides))
    if choices is not None:
        (job / ".hydra" / "hydra.yaml").write_text(
            OmegaConf.to_yaml({"hydra": {"runtime": {"choices": choices}}})
        )
    if record:
        rec = {
            "status": status,
            "config": config or {},
            "metrics": metrics or {},
            "error": error,
            "git_revision": "abc",
        }
        (job / "record.json").write_text(json.dumps(rec))
    if status == "complete" and metrics is not None:
        (job / "metrics.json").write_text(json.dumps(metrics))
    return job


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    s = tmp_path / "sweep"
    make_job(
        s, "0", ["planner=ss", "data.kind=highway"], metrics={"tree": {"coverage": 0.9, "wall_time_s": 2.0}}
    )
    make_job(
        s,
        "1",
        ["planner=aime", "data.kind=highway"],
        metrics={"tree": {"coverage": 0.96, "wall_time_s": 5.0}},
    )
    make_job(
        s, "2", ["planner=aime", "data.kind=highway"], metrics={"tree": {"coverage": 1.0, "wall_time_s": 6.0}}
    )
    # data.kind comes from the config, planner from the Hydra choices (not overridden)
    make_job(
        s,
        "10",
        ["seed=3"],
        metrics={"tree": {"coverage": 0.5, "wall_time_s": 1.0}},
        config={"data": {"kind": "street"}},
        choices={"planner": "ss"},
    )
    make_job(s, "11", ["planner=aime", "data.kind=street"], status="failed", error="RuntimeError: diverged")
    make_job(s, "12", ["planner=aime", "data.kind=street"], status="running")
    return s


def test_collect_records_is_tidy(sweep: Path) -> None:
    frame = collect_records(sweep, keys=["data.kind", "planner"])
    assert list(frame["job"].unique()) == ["0", "1", "2", "10", "11", "12"]  # natural order
    assert {"job", "planner", "data.kind", "seed", "status", "error", "metric", "value"} <= set(frame.columns)
    done = frame[frame["status"] == "complete"]
    assert len(done) == 4 * 2  # four complete jobs x two metrics
    row = done[(done["job"] == "1") & (done["metric"] == "tree/wall_time_s")]
    assert row["value"].item() == 5.0 and row["planner"].item() == "aime"
    job10 = frame[frame["job"] == "10"].iloc[0]
    assert (job10["data.kind"], job10["planner"], job10["seed"]) == ("street", "ss", "3")
    failed = frame[frame["job"] == "11"]
    assert len(failed) == 1 and failed["status"].item() == "failed" and math.isnan(failed["value"].item())
    assert failed["error"].item() == "RuntimeError: diverged"
    running = frame[frame["job"] == "12"].iloc[0]
    assert running["status"] == "running" and "did not finish" in running["error"]


def test_a_truncated_record_is_a_failed_job_and_the_rest_make_the_table(sweep: Path, tmp_path: Path) -> None:
    record = sweep / "1" / "record.json"
    record.write_text(record.read_text()[:25])  # the writer of job 1 was cut off
    frame = collect_records(sweep, keys=["data.kind", "planner"])
    job1 = frame[frame["job"] == "1"]
    assert len(job1) == 1 and job1["status"].item() == "failed" and math.isnan(job1["value"].item())
    assert str(record) in job1["error"].item() and "unreadable JSON" in job1["error"].item()
    assert job1["planner"].item() == "aime"  # row keys still come from the job's overrides
    paths = write_table(TableSpec.from_mapping(SPEC), sweep, tmp_path / "results", command="c")
    t = pd.read_csv(paths.csv).set_index(["kind", "method"])
    assert t.loc[("highway", "aime"), "cov"] == pytest.approx(100.0)  # job 2 alone
    assert t.loc[("highway", "aime"), ["jobs_complete", "jobs_total"]].tolist() == [1, 2]
    assert t.loc[("highway", "aime"), "status"] == "partial" and t.loc[("highway", "ss"), "status"] == "complete"
    assert "- `1` (kind=Highway, method=AIME): failed: " in paths.markdown.read_text()


def test_a_corrupt_metrics_file_falls_back_to_the_record(tmp_path: Path) -> None:
    s = tmp_path / "s"
    metrics = {"tree": {"coverage": 0.25, "wall_time_s": 1.0}}
    make_job(s, "0", ["planner=ss", "data.kind=street"], metrics=metrics)
    (s / "0" / "metrics.json").write_text('{"tree": {"cov')  # the record still holds the metrics
    bare = make_job(s, "1", ["planner=aime", "data.kind=street"], metrics=metrics)
    (bare / "record.json").write_text(json.dumps({"status": "complete", "metrics": {}}))
    (bare / "metrics.json").write_text("")
    frame = collect_records(s, keys=["data.kind", "planner"])
    job0 = frame[(frame["job"] == "0") & (frame["metric"] == "tree/coverage")]
    assert job0["status"].item() == "complete" and job0["value"].item() == 0.25
    job1 = frame[frame["job"] == "1"]
    assert job1["status"].tolist() == ["failed"] and "metrics.json" in job1["error"].item()


def test_missing_key_names_the_job_and_key(sweep: Path) -> None:
    with pytest.raises(KeyError, match=r"'sim.scenario'.*neither"):
        collect_records(sweep, keys=["sim.scenario"])


def test_build_table_values_order_and_status(sweep: Path) -> None:
    spec = TableSpec.from_mapping(SPEC)
    result = build_table(spec, collect_records(sweep, keys=["data.kind", "planner"]))
    t = result.table.set_index(["kind", "method"])
    # row order: kind labels (street before highway), then method labels
    assert list(t.index) == [("street", "ss"), ("street", "aime"), ("highway", "ss"), ("highway", "aime")]
    assert t.loc[("highway", "aime"), "cov"] == pytest.approx(98.0)  # mean(0.96, 1.0) * 100
    assert t.loc[("highway", "aime"), "cost"] == pytest.approx(5.5 / 2.0)  # relative to highway/ss
    assert t.loc[("highway", "ss"), "cost"] == pytest.approx(1.0)
    assert t.loc[("highway", "aime"), "cov_paper"] == 96.4
    assert math.isnan(t.loc[("street", "aime"), "cov"]) and t.loc[("street", "aime"), "status"] == "failed"
    assert t.loc[("street", "aime"), ["jobs_complete", "jobs_total"]].tolist() == [0, 2]
    assert t.loc[("highway", "aime"), "status"] == "complete"
    assert sorted(result.failed_jobs["job"]) == ["11", "12"]


def test_median_aggregate_and_partial_rows(tmp_path: Path) -> None:
    s = tmp_path / "s"
    for i, v in enumerate([1.0, 2.0, 9.0]):
        make_job(
            s,
            str(i),
            ["planner=ss", "data.kind=street"],
            metrics={"tree": {"coverage": v, "wall_time_s": 1.0}},
        )
    make_job(s, "3", ["planner=ss", "data.kind=street"], status="failed", error="ValueError: bad")
    make_job(s, "4", ["planner=ss", "data.kind=street"], record=False)  # killed before run_task
    spec = TableSpec.from_mapping({**SPEC, "aggregate": "median", "paper": {}})
    result = build_table(spec, collect_records(s, keys=["data.kind", "planner"]))
    t = result.table
    assert t["cov"].tolist() == [200.0] and t["status"].tolist() == ["partial"]
    assert t[["jobs_complete", "jobs_total"]].values.tolist() == [[3, 5]]
    assert result.failed_jobs["status"].tolist() == ["failed", "missing"]


def test_empty_sweep_gives_the_paper_rows_only(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    paths = write_table(TableSpec.from_mapping(SPEC), tmp_path / "empty", tmp_path / "out", command="c")
    csv = pd.read_csv(paths.csv)
    assert csv["status"].tolist() == ["not_run", "not_run"] and csv["cov_paper"].tolist() == [93.6, 96.4]
    assert "- jobs: 0 (0 complete, 0 failed)" in paths.markdown.read_text()


def test_write_table_markdown_and_csv(sweep: Path, tmp_path: Path) -> None:
    spec = TableSpec.from_mapping(SPEC)
    paths = write_table(spec, sweep, tmp_path / "results", command="python evaluate.py -m experiment=demo")
    md = paths.markdown.read_text()
    assert "- command: `python evaluate.py -m experiment=demo`" in md
    assert "| Highway | AIME | 98.0 | 96.4 | 2.75 | 2.70 | 2/2 |" in md
    assert "| Street | AIME | failed | — | failed | — | 0/2 |" in md
    assert "- `11` (kind=Street, method=AIME): failed: RuntimeError: diverged" in md
    assert "- job revisions: `abc`" in md
    csv = pd.read_csv(paths.csv)
    assert list(csv.columns) == [
        "kind",
        "method",
        "cov",
        "cov_paper",
        "cost",
        "cost_paper",
        "jobs_complete",
        "jobs_total",
        "status",
    ]
    assert csv.loc[(csv["kind"] == "highway") & (csv["method"] == "aime"), "cov"].item() == pytest.approx(
        98.0
    )



def test_header_says_whether_the_jobs_ran_the_same_code(sweep: Path, tmp_path: Path) -> None:
    """Jobs resumed at later revisions that touch only records run the same code: one fingerprint."""
    def set_code(num: str, code: str, revision: str) -> None:
        path = sweep / num / "record.json"
        rec = json.loads(path.read_text())
        path.write_text(json.dumps({**rec, "inputs": {"code": code}, "git_revision": revision}))

    spec = TableSpec.from_mapping(SPEC)
    for num, rev in (("0", "abc"), ("1", "def"), ("2", "abc")):
        set_code(num, "f" * 64, rev)
    md = write_table(spec, sweep, tmp_path / "one", command="c").markdown.read_text()
    assert "- job revisions: `abc`, `def`" in md
    assert f"(`{'f' * 12}`): the revisions differ outside the code only" in md
    set_code("2", "e" * 64, "abc")
    md = write_table(spec, sweep, tmp_path / "two", command="c").markdown.read_text()
    assert f"2 different fingerprints of mind, conf, train.py, evaluate.py (`{'f' * 12}`, `{'e' * 12}`)" in md

def test_failed_second_write_rolls_back_first(sweep: Path, tmp_path: Path, monkeypatch, caplog) -> None:
    results = tmp_path / "results"
    results.mkdir()
    (results / "demo.csv").write_text("old csv\n")
    (results / "demo.md").write_text("old md\n")
    real_replace = os.replace
    calls = {"n": 0}

    def flaky_replace(src, dst):
        calls["n"] += 1
        if calls["n"] == 2:  # the markdown file: the writer dies after the CSV went in
            raise OSError("disk full")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky_replace)
    config = OmegaConf.create({"hydra": {"sweep": {"dir": str(sweep)}, "runtime": {"cwd": str(tmp_path)}}})
    callback = AggregateTablesCallback(spec=SPEC, results_dir=results)
    with caplog.at_level(logging.ERROR, logger="mind.report.callbacks"):
        callback.on_multirun_end(config)  # logs, does not raise
    assert "aggregation of" in caplog.text and "disk full" in caplog.text
    assert (results / "demo.csv").read_text() == "old csv\n"  # rolled back
    assert (results / "demo.md").read_text() == "old md\n"
    assert sorted(p.name for p in results.iterdir()) == ["demo.csv", "demo.md"]  # no temp files
    assert callback.written == []


def test_killed_writer_leaves_nothing(sweep: Path, tmp_path: Path, monkeypatch) -> None:
    results = tmp_path / "results"

    def killed(*_a, **_k):
        raise KeyboardInterrupt("killed")

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        write_table(TableSpec.from_mapping(SPEC), sweep, results)
    assert list(results.iterdir()) == []


def test_table_pair_has_a_manifest_and_a_new_write_removes_stray_temps(sweep: Path, tmp_path: Path) -> None:
    results = tmp_path / "results"
    spec = TableSpec.from_mapping(SPEC)
    paths = write_table(spec, sweep, results, command="c")
    assert check_table_files(results, "demo") == paths
    manifest = json.loads(paths.manifest.read_text())
    assert manifest["table"] == "demo" and sorted(manifest["files"]) == ["demo.csv", "demo.md"]
    paths.csv.write_text(paths.csv.read_text().replace("highway", "Highway"))  # no longer the recorded pair
    with pytest.raises(TableFilesError, match=r"demo\.csv: content differs from demo\.manifest\.json"):
        check_table_files(results, "demo")
    stray = results / ".demo.md.k1ll3d.tmp"
    stray.write_text("half a table")
    other = results / ".other.md.k1ll3d.tmp"  # another table's file is not touched
    other.write_text("x")
    write_table(spec, sweep, results, command="c")
    check_table_files(results, "demo")
    assert not stray.exists() and other.exists()


_KILL_BETWEEN_RENAMES = """
import os, sys
from mind.report.table_files import write_table_files
real = os.replace
calls = []
def replace_then_die(src, dst):
    calls.append(dst)
    if len(calls) == 2:  # SIGKILL-like death after the CSV went in, before the markdown file
        os._exit(9)
    real(src, dst)
os.replace = replace_then_die
write_table_files(sys.argv[1], "demo", csv="new csv\\n", markdown="new md\\n")
"""


def test_a_writer_killed_between_the_renames_is_detected_and_repaired(tmp_path: Path) -> None:
    results = tmp_path / "results"
    write_table_files(results, "demo", csv="old csv\n", markdown="old md\n")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.run([sys.executable, "-c", _KILL_BETWEEN_RENAMES, str(results)], env=env, timeout=60)
    assert proc.returncode == 9
    assert (results / "demo.csv").read_text() == "new csv\n" and (results / "demo.md").read_text() == "old md\n"
    assert [p.name for p in results.glob(".demo.md.*.tmp")]  # the killed writer's temporary file
    with pytest.raises(TableFilesError, match=r"demo\.csv: content differs"):
        check_table_files(results, "demo")
    write_table_files(results, "demo", csv="next csv\n", markdown="next md\n")
    check_table_files(results, "demo")
    assert sorted(p.name for p in results.iterdir()) == ["demo.csv", "demo.manifest.json", "demo.md"]


def test_callback_strict_exits_and_uses_config_report(sweep: Path, tmp_path: Path) -> None:
    cfg = {"hydra": {"sweep": {"dir": "sweep"}, "runtime": {"cwd": str(sweep.parent)}}, "report": SPEC}
    callback = AggregateTablesCallback(spec=None, results_dir="out")
    callback.on_multirun_end(OmegaConf.create(cfg))
    assert [p.markdown for p in callback.written] == [sweep.parent / "out" / "demo.md"]
    bad = AggregateTablesCallback(spec="no_such_table", results_dir=tmp_path / "r", strict=True)
    with pytest.raises(SystemExit, match="no_such_table"):  # Hydra would only warn about an exception
        bad.on_multirun_end(OmegaConf.create(cfg))
    assert not (tmp_path / "r").exists()


def test_flatten_metrics_keeps_numbers_only() -> None:
    flat = flatten_metrics({"overall": {"ade": 0.7, "n": 3}, "predictor": "mind", "ok": True, "l": [1, 2]})
    assert flat == {"overall/ade": 0.7, "overall/n": 3.0, "ok": 1.0}


@pytest.mark.parametrize(
    ("patch", "match"),
    [
        ({"columns": [{"key": "c", "metric": "m", "header": "C", "fmt": ".2q"}]}, r"columns\[0\]\.fmt"),
        ({"paper": {"highway/ss": {"nope": 1.0}}}, r"paper\.highway/ss.*not column keys"),
        ({"paper": {"highway": {"cov": 1.0}}}, r"paper\.highway: needs 2 row values"),
        ({"paper": {"highway/ss": {"cov": "93%"}}}, r"paper\.highway/ss\.cov.*not a number"),
        ({"aggregate": "max"}, r"aggregate"),
        ({"colums": []}, r"unknown keys"),
        ({"name": "a/b"}, r"name"),
    ],
    ids=["fmt", "paper-column", "paper-row-arity", "paper-number", "aggregate", "typo", "name"],
)
def test_bad_spec_names_the_key(tmp_path: Path, patch: dict, match: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(OmegaConf.to_yaml({**SPEC, **patch}))
    with pytest.raises(TableSpecError, match=match) as err:
        load_table_spec(path)
    assert str(path) in str(err.value)


def test_paper_specs_hold_the_design_numbers() -> None:
    t1, t2, t3 = (load_table_spec(n) for n in ("table1", "table2", "table3"))
    assert t1.paper[("av2_test", "mind")] == {"ade": 0.70, "fde": 1.62, "mr": 0.20, "cr": 0.009}
    assert t1.paper[("av2_test", "fjmp")]["fde"] == 1.89 and t1.paper[("av2_test", "ffinet")]["cr"] == 0.02
    assert len(t2.paper) == 9 and t2.paper[("intersection", "aime")] == {
        "coverage": 79.5,
        "scen_num": 197.1,
        "cost": 17.2,
    }
    assert t2.paper[("street", "bf_srch")]["cost"] == 2567.7
    assert len(t3.paper) == 9 and t3.paper[("paper_scen1", "aime")] == {
        "avg_spd": 4.25,
        "max_abs_acc": 0.89,
        "rms_acc": 0.59,
    }
    assert t3.paper[("paper_scen3", "mb_cp")] == {"avg_spd": 2.24, "max_abs_acc": 1.22, "rms_acc": 0.67}
    assert [c.key for c in t2.columns if c.relative_to] == ["cost"]


def test_run_task_reruns_a_reused_job_dir_with_another_config(tmp_path: Path, monkeypatch) -> None:
    """A complete record is skipped only when its config is the job's config (runner.run_task)."""
    monkeypatch.setattr(runner, "is_multirun", lambda: True)
    calls: list[int] = []

    def fn(cfg, out_dir):
        calls.append(int(cfg.x))
        return {"x": int(cfg.x)}

    assert runner.run_task(OmegaConf.create({"x": 1}), fn, "toy", out_dir=tmp_path) == {"x": 1}
    assert runner.run_task(OmegaConf.create({"x": 1}), fn, "toy", out_dir=tmp_path) == {"x": 1}
    assert runner.run_task(OmegaConf.create({"x": 2}), fn, "toy", out_dir=tmp_path) == {"x": 2}
    assert calls == [1, 2]
    # the same config, but other code: run again
    monkeypatch.setattr(runner, "code_fingerprint", lambda: "edited")
    assert runner.run_task(OmegaConf.create({"x": 2}), fn, "toy", out_dir=tmp_path) == {"x": 2}
    assert runner.run_task(OmegaConf.create({"x": 2}), fn, "toy", out_dir=tmp_path) == {"x": 2}
    assert calls == [1, 2, 2]
    # ... or another predictor checkpoint at the same path
    ckpt = tmp_path / "net.ckpt"
    ckpt.write_bytes(b"weights A")
    cfg = OmegaConf.create({"x": 3, "predictor": {"ckpt_path": str(ckpt)}})
    runner.run_task(cfg, fn, "toy", out_dir=tmp_path)
    runner.run_task(cfg, fn, "toy", out_dir=tmp_path)
    ckpt.write_bytes(b"weights B")
    runner.run_task(cfg, fn, "toy", out_dir=tmp_path)
    assert calls == [1, 2, 2, 3, 3]


def test_code_fingerprint_follows_the_code_not_the_results(tmp_path: Path) -> None:
    """:func:`code_fingerprint` hashes the tracked files under mind/, conf/ and the entry points with
    their working-tree contents: an edit there changes it, a results or checkpoint commit does not."""
    import subprocess

    from mind.report.records import code_fingerprint

    def git(*args: str) -> None:
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    for name, text in {"mind/a.py": "x = 1\n", "conf/c.yaml": "k: 1\n", "evaluate.py": "", "results/t.md": "1\n"}.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    git("init", "-q")
    git("add", ".")
    git("-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "init")
    fingerprint = code_fingerprint.__wrapped__
    base = fingerprint(tmp_path)
    (tmp_path / "results" / "t.md").write_text("2\n")
    (tmp_path / "mind" / "untracked.py").write_text("y = 2\n")
    assert fingerprint(tmp_path) == base
    (tmp_path / "conf" / "c.yaml").write_text("k: 2\n")  # uncommitted edit
    edited = fingerprint(tmp_path)
    assert edited != base
    git("-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qam", "edit")
    assert fingerprint(tmp_path) == edited  # committing it changes nothing


def test_interval_columns_show_the_jobs_bounds(tmp_path: Path) -> None:
    s = tmp_path / "s"
    make_job(s, "0", ["planner=aime", "data.kind=street"],
             metrics={"tree": {"coverage": 0.9, "coverage_ci95_lo": 0.85, "coverage_ci95_hi": 0.94, "wall_time_s": 1.0}})
    make_job(s, "1", ["planner=ss", "data.kind=street"], metrics={"tree": {"coverage": 0.8, "wall_time_s": 1.0}})
    cols = [{**SPEC["columns"][0], "interval": True}, SPEC["columns"][1]]
    spec = TableSpec.from_mapping({**SPEC, "columns": cols, "paper": {}})
    result = build_table(spec, collect_records(s, keys=["data.kind", "planner"]))
    row = result.table.set_index("method").loc["aime"]
    assert (row["cov_ci95_lo"], row["cov_ci95_hi"]) == pytest.approx((85.0, 94.0))  # scaled like the value
    paths = write_table(spec, s, tmp_path / "results", command="python evaluate.py -m experiment=demo")
    md = paths.markdown.read_text()
    assert "| 90.0 [85.0, 94.0] |" in md and "95 % intervals" in md
    assert "| 80.0 |" in md  # a job without bounds: the value alone
    assert list(pd.read_csv(paths.csv).columns)[2:5] == ["cov", "cov_ci95_lo", "cov_ci95_hi"]
    off = TableSpec.from_mapping({**SPEC, "columns": [{**SPEC["columns"][0], "interval": False}], "paper": {}})
    assert not off.columns[0].interval
    with pytest.raises(TableSpecError, match=r"columns\[0\]\.interval: expected true or false"):
        TableSpec.from_mapping({**SPEC, "columns": [{**SPEC["columns"][0], "interval": "yes"}], "paper": {}})


def test_paired_ratio_on_the_scenarios_both_scored(tmp_path: Path) -> None:
    """Table I's actorCR6 pairing: the ratio of sums per predictor on the common scenarios, and the
    bootstrap interval of the difference."""
    from mind.metrics.intervals import paired_ratio_difference

    s = tmp_path / "s"
    ids = [f"sc{i}" for i in range(60)]
    actors = np.arange(60) % 7 + 1
    collided = {"mind": (np.arange(60) % 10 == 0).astype(int), "marginal": (np.arange(60) % 3 == 0).astype(int)}
    for i, name in enumerate(("mind", "marginal")):
        job = make_job(s, str(i), [f"predictor={name}", "data.kind=street"],
                       metrics={"tree": {"coverage": 0.9, "wall_time_s": 1.0}})
        keep = slice(None) if name == "mind" else slice(0, 50)  # the marginal job scored 50 of them
        pd.DataFrame({"scenario_id": ids[keep], "num_actors": actors[keep], "num_collided": collided[name][keep]}
                     ).to_csv(job / "scenarios.csv", index=False)
    spec = TableSpec.from_mapping({
        **SPEC, "paper": {}, "rows": [SPEC["rows"][0], {"name": "method", "source": "predictor",
                                                        "labels": {"mind": "MIND", "marginal": "marginal"}}],
        "paired": {"by": "method", "reference": "mind", "metrics": {"num_collided/num_actors": "ratio"},
                   "keys": ["scenario_id"], "file": "scenarios.csv"}})
    md = write_table(spec, s, tmp_path / "results", command="python evaluate.py -m experiment=demo").markdown.read_text()
    a, m, n = collided["mind"][:50], collided["marginal"][:50], actors[:50]
    d, lo, hi, p = paired_ratio_difference(a, n, m, n)
    assert f"| Street | marginal | 50 | {a.sum() / n.sum():.4f} vs {m.sum() / n.sum():.4f} (difference [{lo:.4f}, {hi:.4f}], p = {p:.3g}) |" in md
    assert lo < d < hi and "Paired comparison on the same scenarios: MIND against each other method" in md
    with pytest.raises(TableSpecError, match="NUM/DEN"):
        TableSpec.from_mapping({**SPEC, "paired": {"by": "method", "reference": "mind", "metrics": {"num_collided": "ratio"}}})


def test_paired_comparison_on_the_episodes_both_ran(tmp_path: Path) -> None:
    s = tmp_path / "s"
    seeds = np.arange(40)
    outcomes = {"aime": (seeds < 2, 7.0 + 0.01 * seeds), "nn_cp": (seeds < 10, 6.0 + 0.01 * seeds)}
    for i, (planner, (collided, speed)) in enumerate(outcomes.items()):
        job = make_job(s, str(i), [f"planner={planner}", "data.kind=street"],
                       metrics={"tree": {"coverage": 0.9, "wall_time_s": 1.0}})
        keep = seeds if planner == "aime" else seeds[:30]  # the baseline ran 30 of the 40 seeds
        pd.DataFrame({"scenario_id": "x", "seed": keep, "collision": collided[keep].astype(float),
                      "avg_speed_mps": speed[keep]}).to_csv(job / "episodes.csv", index=False)
    spec = TableSpec.from_mapping({
        **SPEC, "paper": {}, "rows": [SPEC["rows"][0], {"name": "method", "source": "planner",
                                                        "labels": {"aime": "MIND", "nn_cp": "NN+CP"}}],
        "paired": {"by": "method", "reference": "aime", "metrics": {"collision": "share", "avg_speed_mps": "mean"}}})
    paths = write_table(spec, s, tmp_path / "results", command="python evaluate.py -m experiment=demo")
    md = paths.markdown.read_text()
    assert "Paired comparison on the same episodes: MIND against each other method" in md
    # 30 common seeds: MIND collides on 2, NN+CP on 10 (8 discordant, all NN+CP's): p = 2 * 0.5^8
    assert f"| Street | NN+CP | 30 | 0.067 vs 0.333 (p = {2 * 0.5**8:.3g}) |" in md
    # a rerun of the baseline in the same sweep (its episodes again): still one pair per episode
    rerun = make_job(s, "2", ["planner=nn_cp", "data.kind=street"], metrics={"tree": {"coverage": 0.9, "wall_time_s": 1.0}})
    (rerun / "episodes.csv").write_text((s / "1" / "episodes.csv").read_text())
    paths = write_table(spec, s, tmp_path / "results2", command="python evaluate.py -m experiment=demo")
    assert f"| Street | NN+CP | 30 | 0.067 vs 0.333 (p = {2 * 0.5**8:.3g}) |" in paths.markdown.read_text()
    with pytest.raises(TableSpecError, match="interval and relative_to"):
        TableSpec.from_mapping({**SPEC, "columns": [{**SPEC["columns"][1], "interval": True}], "paper": {}})
    with pytest.raises(TableSpecError, match="paired.by"):
        TableSpec.from_mapping({**SPEC, "paired": {"by": "planner", "reference": "aime", "metrics": {"x": "mean"}}})
    with pytest.raises(TableSpecError, match="paired.metrics"):
        TableSpec.from_mapping({**SPEC, "paired": {"by": "method", "reference": "aime", "metrics": {"x": "median"}}})


def test_paired_comparison_of_each_row_against_its_own_reference(tmp_path: Path) -> None:
    # Table III's ablations: every ablation row against the paper planner it extends
    s = tmp_path / "s"
    seeds = np.arange(20)
    outcomes = {"aime": seeds < 6, "aime_margin": seeds < 1, "nn_cp": seeds < 3, "nn_cp_margin": seeds < 4}
    for i, (planner, collided) in enumerate(outcomes.items()):
        job = make_job(s, str(i), [f"planner={planner}", "data.kind=street"],
                       metrics={"tree": {"coverage": 0.9, "wall_time_s": 1.0}})
        pd.DataFrame({"scenario_id": "x", "seed": seeds, "collision": collided.astype(float)}).to_csv(
            job / "episodes.csv", index=False)
    labels = {"aime": "MIND", "aime_margin": "MIND + margin", "nn_cp": "NN+CP", "nn_cp_margin": "NN+CP + margin"}
    reference = {"aime_margin": "aime", "nn_cp_margin": "nn_cp"}
    spec = TableSpec.from_mapping({
        **SPEC, "paper": {}, "rows": [SPEC["rows"][0], {"name": "method", "source": "planner", "labels": labels}],
        "paired": {"by": "method", "reference": reference, "metrics": {"collision": "share"}}})
    md = write_table(spec, s, tmp_path / "results", command="python evaluate.py -m experiment=demo").markdown.read_text()
    assert "each method against its reference" in md
    # 5 discordant pairs, all the reference's collisions: p = 2 * 0.5^5; one discordant pair: p = 1
    assert f"| Street | MIND + margin | MIND | 20 | 0.300 vs 0.050 (p = {2 * 0.5**5:.3g}) |" in md
    assert "| Street | NN+CP + margin | NN+CP | 20 | 0.150 vs 0.200 (p = 1) |" in md
    paired = md.split("Paired comparison")[1]
    assert "| Street | NN+CP | " not in paired and "| Street | MIND | " not in paired  # references: no row of their own
    # the shipped spec pairs every ablation row with its planner
    from mind.report.labels import ABLATIONS
    assert load_table_spec("table3_ablations").paired.reference == dict(ABLATIONS)
    with pytest.raises(TableSpecError, match="paired.reference"):
        TableSpec.from_mapping({**SPEC, "paired": {"by": "method", "reference": {"aime": "aime"}, "metrics": {"x": "mean"}}})


def test_tables_of_one_command_state_the_tree_before_any_was_written(sweep: Path, tmp_path: Path, monkeypatch) -> None:
    """The first table a command writes into a tracked results folder is not an uncommitted change of
    the tree the second one states: the tree state is read once, before either is written."""
    from mind.report import tables
    from mind.report.records import GitInfo

    calls = []

    def fake_git_info(*args, **kwargs) -> GitInfo:  # clean before the first table, dirty after it
        calls.append(1)
        return GitInfo(revision="abc123", dirty=len(calls) > 1)

    monkeypatch.setattr(tables, "git_info", fake_git_info)
    for name in ("one", "two"):
        (tmp_path / f"{name}.yaml").write_text(json.dumps({**SPEC, "name": name}))
    out = tmp_path / "out"
    assert tables.main([str(sweep), "--spec", str(tmp_path / "one.yaml"), "--spec", str(tmp_path / "two.yaml"),
                        "--results-dir", str(out)]) == 0
    for name in ("one", "two"):
        assert "- git revision: `abc123`\n" in (out / f"{name}.md").read_text()
    assert len(calls) == 1
    # a table written alone reads the tree when it is written
    paths = tables.write_table(TableSpec.from_mapping(SPEC), sweep, tmp_path / "alone", command="c")
    assert "`abc123 (uncommitted changes)`" in paths.markdown.read_text()
