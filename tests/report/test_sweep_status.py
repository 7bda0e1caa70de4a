"""The end of a multirun: a summary line of the failed jobs and a non-zero exit (SweepStatusCallback)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf

from mind.report.callbacks import SweepStatusCallback
from mind.report.records import REPO_ROOT
from mind.report.sweep_records import sweep_job_statuses


@dataclass(frozen=True)
class EvaluateSweep:
    sweep_dir: Path
    returncode: int
    stdout: str
    stderr: str

    def job(self, beta: str) -> Path:
        (found,) = [p for p in self.sweep_dir.iterdir() if p.name.startswith(f"planner.tree.beta={beta},")]
        return found


@pytest.fixture(scope="module")
def beta_sweep(tmp_path_factory) -> EvaluateSweep:
    """``evaluate.py -m`` over three tiny Table II jobs; beta=abc and beta=0.5 are refused by TreeConfig."""
    root = tmp_path_factory.mktemp("beta_sweep")
    cmd = [
        sys.executable, str(REPO_ROOT / "evaluate.py"), "-m", "task=aime_effectiveness",
        "predictor=constant_velocity", "planner.tree.beta=3,abc,0.5", "task.num_sequences=1",
        "planner.tree.max_depth=1", "task.reference.max_depth=1", "planner.tree.horizon_steps=10",
        "task.warmup_calls=0", f"hydra.sweep.dir={root / 'sweep'}", f"results_dir={root / 'results'}",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MIND_CACHE_DIR": str(root / "cache")}
    env.pop("HYDRA_FULL_ERROR", None)
    proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=180)
    return EvaluateSweep(root / "sweep", proc.returncode, proc.stdout, proc.stderr)


def test_a_sweep_with_failed_jobs_exits_non_zero_with_a_summary(beta_sweep: EvaluateSweep) -> None:
    assert beta_sweep.returncode == 1, beta_sweep.stdout[-3000:] + beta_sweep.stderr[-3000:]
    assert f"2 of 3 jobs failed in {beta_sweep.sweep_dir}" in beta_sweep.stderr
    (summary,) = [line for line in beta_sweep.stdout.splitlines() if "jobs failed --" in line]
    assert "2 of 3 jobs failed" in summary
    assert "planner.tree.beta=abc," in summary and "tree.beta: must be a number, got 'abc'" in summary
    assert "planner.tree.beta=0.5," in summary and "tree.beta: must be > 1" in summary
    assert "planner.tree.beta=3," not in summary
    statuses = {beta: json.loads((beta_sweep.job(beta) / "record.json").read_text())["status"]
                for beta in ("3", "abc", "0.5")}
    assert statuses == {"3": "complete", "abc": "failed", "0.5": "failed"}
    assert json.loads((beta_sweep.job("3") / "metrics.json").read_text())["tree/num_leaves"] >= 1


def test_opting_out_keeps_the_summary_and_does_not_exit(beta_sweep: EvaluateSweep, caplog) -> None:
    with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
        cfg = compose(
            config_name="evaluate",
            overrides=["fail_on_job_errors=false", f"hydra.sweep.dir={beta_sweep.sweep_dir}"],
            return_hydra_config=True,
        )
    assert list(cfg.hydra.callbacks)[0] == "job_status"  # first: Hydra ends a multirun in reverse order
    callback = instantiate(cfg.hydra.callbacks.job_status)
    assert isinstance(callback, SweepStatusCallback) and callback.fail_on_job_errors is False
    with caplog.at_level("ERROR", logger="mind.report.callbacks"):
        callback.on_multirun_end(cfg)  # no SystemExit
    assert sorted(j.job.split(",")[0] for j in callback.failed) == ["planner.tree.beta=0.5", "planner.tree.beta=abc"]
    assert "2 of 3 jobs failed" in caplog.text
    with pytest.raises(SystemExit, match="2 of 3 jobs failed"):
        SweepStatusCallback().on_multirun_end(cfg)


def test_only_the_jobs_of_this_sweep_count(tmp_path: Path) -> None:
    """A failed job folder left in the sweep dir by an earlier sweep does not fail the next one."""
    sweep = tmp_path / "sweep"

    def job(name: str, status: str) -> Path:
        (sweep / name / ".hydra").mkdir(parents=True)
        (sweep / name / ".hydra" / "overrides.yaml").write_text(OmegaConf.to_yaml([f"x={name}"]))
        (sweep / name / "record.json").write_text(json.dumps({"status": status, "error": "E"}))
        return sweep / name

    old = job("old", "failed")
    past = time.time() - 3600.0
    for path in (old / ".hydra" / "overrides.yaml", old / "record.json"):
        os.utime(path, (past, past))
    cfg = OmegaConf.create({"hydra": {"sweep": {"dir": str(sweep)}, "runtime": {"cwd": str(tmp_path)}}})
    callback = SweepStatusCallback()
    callback.on_multirun_start(cfg)
    job("new", "complete")
    truncated = job("cut", "complete")
    (truncated / "record.json").write_text('{"status": "compl')
    with pytest.raises(SystemExit, match="1 of 2 jobs failed"):
        callback.on_multirun_end(cfg)
    assert [(j.job, j.status) for j in callback.failed] == [("cut", "failed")]
    assert [j.job for j in sweep_job_statuses(sweep)] == ["cut", "new", "old"]  # without `since`: all
