"""The tuning procedure's second stage (mind.tasks.rescore): a study's best trials scored again."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mind.report.tuning import read_study
from mind.tasks.rescore import best_trials, main, rescore_command


def _trial(study: Path, n: int, overrides: list[str], score: float | None, planner: str | None = "nn_cp",
           status: str = "complete") -> None:
    job = study / str(n)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in [*overrides, "experiment=tune_nn_cp"]))
    config = {"scenario": "tune_both", "planner": {"name": planner} if planner else {}}
    (job / "record.json").write_text(json.dumps({"status": status, "config": config}))
    if score is not None:
        (job / "metrics.json").write_text(json.dumps({"sim/score": score, "sim/collisions": 0.0,
                                                      "sim/avg_speed_mps": 6.0, "sim/rms_acc_mps2": 0.5,
                                                      "sim/num_episodes": 10}))


def test_the_best_trials_by_score_with_their_own_overrides(tmp_path: Path) -> None:
    study = tmp_path / "tune_nn_cp"
    _trial(study, 0, ["planner.optim.reward.lambda_eff=0.5"], 3.0)
    _trial(study, 1, ["+tuning=rescore", "planner.optim.reward.lambda_eff=2.0", "task.num_episodes=5", "planner=nn_cp"],
           5.0)  # (a second-stage trial: scored again by a third stage, its +tuning is set anew)
    _trial(study, 2, ["planner.optim.reward.lambda_eff=1.0"], 5.0)  # a tie: the earlier trial first
    _trial(study, 3, ["planner.optim.reward.lambda_eff=9.0"], None, status="interrupted")
    picked = best_trials(study, 2)
    assert [c.trial for c in picked] == [1, 2] and [c.score for c in picked] == [5.0, 5.0]
    # what the second stage sets itself (planner, episodes) and the study's experiment are not carried over
    assert picked[0].overrides == ("planner.optim.reward.lambda_eff=2.0",) and picked[0].planner == "nn_cp"
    cmd = rescore_command(picked[0], tmp_path / "out", 25, ("sim.synthetic.config.episode_length_s=5.4",))
    assert cmd[2:5] == ["-m", "+tuning=rescore", "planner=nn_cp"] and cmd.count("+tuning=rescore") == 1
    assert "task.num_episodes=25" in cmd and f"hydra.sweep.dir={(tmp_path / 'out' / '1').as_posix()}" in cmd
    assert cmd[-1] == "sim.synthetic.config.episode_length_s=5.4" and len(best_trials(study, 10)) == 3


def test_a_study_without_complete_trials_or_planner_is_refused(tmp_path: Path) -> None:
    study = tmp_path / "tune_x"
    _trial(study, 0, ["planner.optim.reward.lambda_eff=0.5"], None, status="failed")
    with pytest.raises(ValueError, match="no complete trial"):
        best_trials(study, 2)
    _trial(study, 1, ["planner.optim.reward.lambda_eff=0.5"], 2.0, planner=None)
    with pytest.raises(ValueError, match="names no planner"):
        best_trials(study, 2)
    with pytest.raises(ValueError, match="--top"):
        best_trials(study, 0)


def test_two_trials_scored_again_and_reported_and_a_second_run_reads_them_back(tmp_path: Path) -> None:
    study = tmp_path / "tune_nn_cp"
    _trial(study, 4, ["planner.optim.reward.lambda_eff=0.5"], 6.0)
    _trial(study, 7, ["planner.optim.reward.lambda_eff=3.0"], 5.5)
    out, report = tmp_path / "rescore_tune_nn_cp", tmp_path / "report"
    argv = [str(study), "--top", "2", "--episodes", "1", "--out", str(out), "--report", str(report),
            "sim.synthetic.config.episode_length_s=5.4"]  # 5 planning cycles per episode
    assert main(argv) == 0
    frame = read_study(out)
    assert sorted(frame["trial"]) == [4, 7] and set(frame["status"]) == {"complete"}
    assert (frame["sim/num_episodes"] == 2).all()  # one `rescore` and one `rescore_slow` episode each
    assert frame.attrs["scenario"] == "rescore_both"
    md = (report / "rescore_tune_nn_cp.md").read_text()
    best = int(frame.sort_values(["sim/score", "trial"], ascending=[False, True]).iloc[0]["trial"])
    value = {4: "0.5", 7: "3"}[best]
    assert f"| `planner.optim.reward.lambda_eff` | {value} |" in md  # chosen by the second stage's score
    assert f"python -m mind.tasks.rescore {study} --top 2 --episodes 1 --out {out}" in md
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/metrics.json")}
    assert main(argv) == 0  # resumes: every complete trial is read back, none runs again
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/metrics.json")} == stamps
