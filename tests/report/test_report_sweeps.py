"""Real Hydra multiruns of the toy app (subprocesses): aggregation, failures, resume, joblib, Optuna."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest
from omegaconf import OmegaConf

from mind.report.records import REPO_ROOT, git_info

APP_DIR = Path(__file__).parent / "fixtures" / "toy_app"
_spec = importlib.util.spec_from_file_location("mind_report_toy_app", APP_DIR / "app.py")
_toy_app = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_toy_app)
toy_metrics = _toy_app.toy_metrics

CONF_DIR = REPO_ROOT / "conf"


@dataclass(frozen=True)
class Sweep:
    root: Path
    sweep_dir: Path
    results: Path
    counter: Path
    args: tuple[str, ...]
    stdout: str = ""
    stderr: str = ""

    def counted(self) -> list[str]:
        return self.counter.read_text().splitlines() if self.counter.exists() else []


def run_app(
    root: Path, *overrides: str, spec: str = "toy", timeout: float = 60.0, returncode: int = 0
) -> Sweep:
    """``python app.py -m <overrides>`` with its sweep dir, counter file and results under ``root``."""
    root.mkdir(parents=True, exist_ok=True)
    cmd = [
        sys.executable,
        str(APP_DIR / "app.py"),
        "-m",
        *overrides,
        f"counter_file={root / 'counter.txt'}",
        f"hydra.sweep.dir={root / 'sweep'}",
        f"hydra.callbacks.aggregate.spec={APP_DIR / 'report' / f'{spec}.yaml'}",
        f"hydra.searchpath=[file://{CONF_DIR}]",
    ]
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT), "OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "1"}
    proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == returncode, proc.stdout[-3000:] + proc.stderr[-3000:]
    return Sweep(
        root, root / "sweep", root / "results", root / "counter.txt", tuple(overrides), proc.stdout, proc.stderr
    )


def expected_score(x: int, kind: str) -> float:
    return toy_metrics(x, kind, 9.0, 0.5236, 5)["score"]


@pytest.fixture(scope="module")
def failing_sweep(tmp_path_factory) -> Sweep:
    """x in {1, 2, 3} x kind in {a, b} on the joblib launcher (2 processes); the jobs with x = 3 raise."""
    return run_app(
        tmp_path_factory.mktemp("failing"),
        "hydra/launcher=joblib",
        "x=1,2,3",
        "kind=a,b",
        "fail_x=3",
        returncode=1,  # after the table is written: fail_on_job_errors
    )


def test_sweep_with_a_failing_value_finishes_and_aggregates(failing_sweep: Sweep) -> None:
    assert sorted(failing_sweep.counted()) == sorted(f"{x} {k}" for x in (1, 2, 3) for k in "ab")
    csv = pd.read_csv(failing_sweep.results / "toy.csv", dtype={"x": str}).set_index(["kind", "x"])
    for x in (1, 2):
        for kind in "ab":
            assert csv.loc[(kind, str(x)), "score"] == pytest.approx(expected_score(x, kind))
            assert csv.loc[(kind, str(x)), "half"] == pytest.approx(x / 2)
            assert csv.loc[(kind, str(x)), "rel"] == pytest.approx(
                expected_score(x, kind) / expected_score(x, "a")
            )
            assert csv.loc[(kind, str(x)), "status"] == "complete"
    for kind in "ab":
        row = csv.loc[(kind, "3")]
        assert row["status"] == "failed" and pd.isna(row["score"]) and row["jobs_total"] == 1
    assert csv.loc[("a", "1"), "score_paper"] == 10.0
    assert csv.loc[("b", "9"), "status"] == "not_run" and csv.loc[("b", "9"), "score_paper"] == 99.0
    assert list(csv.index) == [
        ("a", "1"),
        ("a", "2"),
        ("a", "3"),
        ("b", "1"),
        ("b", "2"),
        ("b", "3"),
        ("b", "9"),
    ]


def test_failed_jobs_are_summed_up_and_fail_the_command(failing_sweep: Sweep) -> None:
    assert f"2 of 6 jobs failed in {failing_sweep.sweep_dir}" in failing_sweep.stderr
    (summary,) = [line for line in failing_sweep.stdout.splitlines() if "jobs failed --" in line]
    assert "4: failed: ValueError: x=3 is the failing value" in summary
    assert "5: failed: ValueError: x=3 is the failing value" in summary


def test_opt_out_of_the_failing_exit(tmp_path: Path) -> None:
    sweep = run_app(tmp_path / "opt_out", "x=1,3", "kind=a", "fail_x=3", "fail_on_job_errors=false")
    assert "1 of 2 jobs failed --" in sweep.stdout
    assert pd.read_csv(sweep.results / "toy.csv", dtype={"x": str}).set_index("x").loc["3", "status"] == "failed"


def test_a_strict_aggregation_error_fails_the_command(tmp_path: Path) -> None:
    sweep = run_app(tmp_path / "strict", "x=1", "kind=a", spec="no_such_table", returncode=1)
    assert "1 table aggregation(s) failed" in sweep.stderr and "no_such_table.yaml not found" in sweep.stderr
    assert not sweep.results.exists()


def test_markdown_header_and_failure_marks(failing_sweep: Sweep) -> None:
    md = (failing_sweep.results / "toy.md").read_text()
    lines = md.splitlines()
    assert lines[0] == "# Toy table"
    command = next(line for line in lines if line.startswith("- command: "))
    assert "app.py -m hydra/launcher=joblib x=1,2,3 kind=a,b fail_x=3" in command
    assert f"- git revision: `{git_info().revision}" in md
    assert "| A | 1 | 10.0 | 10.0 | 0.50 | 0.50 | 1.000 | — | 1/1 |" in md
    assert "| B | 3 | failed | — | failed | — | failed | — | 0/1 |" in md
    assert "- jobs: 6 (4 complete, 2 failed)" in md
    assert "- `5` (kind=B, x=3): failed: ValueError: x=3 is the failing value" in md
    record = OmegaConf.load(failing_sweep.sweep_dir / "4" / "record.json")
    assert record.status == "failed" and "failing value" in record.error


def test_rerun_of_a_complete_sweep_runs_nothing(tmp_path: Path) -> None:
    first = run_app(tmp_path / "ok", "x=1,2", "kind=b")
    assert sorted(first.counted()) == ["1 b", "2 b"]
    records = sorted(first.sweep_dir.glob("*/record.json"))
    assert len(records) == 2
    stamps = [(p.stat().st_mtime_ns, p.read_text()) for p in records]
    table_before = pd.read_csv(first.results / "toy.csv")
    second = run_app(tmp_path / "ok", "x=1,2", "kind=b")
    assert sorted(second.counted()) == ["1 b", "2 b"]  # no task ran again
    assert [(p.stat().st_mtime_ns, p.read_text()) for p in records] == stamps
    pd.testing.assert_frame_equal(pd.read_csv(second.results / "toy.csv"), table_before)


def test_optuna_aime_sweeper_searches_the_tree_parameters(tmp_path: Path) -> None:
    sweep = run_app(
        tmp_path / "optuna",
        "hydra/sweeper=optuna_aime",
        "hydra.sweeper.n_trials=4",
        "objective=tree_score",
        spec="toy_tree",
    )
    jobs = sorted(sweep.sweep_dir.glob("*/metrics.json"))
    assert len(jobs) == 4 and len(sweep.counted()) == 4
    values = {}
    for metrics_path in jobs:
        cfg = OmegaConf.load(metrics_path.parent / ".hydra" / "config.yaml").planner.tree
        assert 3.0 <= cfg.beta <= 15.0 and 0.26 <= cfg.delta_rad <= 1.05 and cfg.max_depth in (3, 4, 5, 6)
        expected = toy_metrics(1, "a", cfg.beta, cfg.delta_rad, cfg.max_depth)["tree_score"]
        assert OmegaConf.load(metrics_path).tree_score == pytest.approx(expected)
        values[str(cfg.beta)] = expected
    best = OmegaConf.load(sweep.sweep_dir / "optimization_results.yaml")
    assert best.best_value == pytest.approx(max(values.values()))  # direction: maximize
    assert set(best.best_params) == {"planner.tree.beta", "planner.tree.delta_rad", "planner.tree.max_depth"}
    table = pd.read_csv(sweep.results / "toy_tree.csv", dtype={"beta": str})
    assert dict(zip(table["beta"], table["tree_score"])) == pytest.approx(values)
