"""The tuning-study report (:mod:`mind.report.tuning`) on a study dir laid out as the Optuna sweep writes it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mind.report.tuning import describe_alias, main, read_study

# as conf/task/closed_loop.yaml's task.aliases resolve in a trial's record
ALIASES = {"tune": {"suite": True, "first_seed": 3500000, "kind": "intersection"},
           "tune_slow": {"suite": True, "first_seed": 3600000, "kind": "intersection", "max_handover_speed_mps": 5.0},
           "tune_both": {"parts": ["tune", "tune_slow"]}}


def _trial(sweep: Path, n: int, params: dict, metrics: dict | None, status: str = "complete",
           dirty: bool = False, code: str | None = None, penalty: float | None = None) -> None:
    job = sweep / str(n)
    (job / ".hydra").mkdir(parents=True)
    lines = [f"- {k}={v}" for k, v in params.items()] + ["- experiment=tune_toy"]
    (job / ".hydra" / "overrides.yaml").write_text("\n".join(lines) + "\n")
    record = {"status": status, "git_revision": "abc1234def", "git_dirty": dirty,
              "config": {"scenario": "tune_both", "task": {"aliases": ALIASES}}}
    if code is not None:
        record["inputs"] = {"code": code}
    if penalty is not None:
        record["config"]["task"]["score_collision_penalty"] = penalty
    (job / "record.json").write_text(json.dumps(record))
    if metrics is not None:
        (job / "metrics.json").write_text(json.dumps(metrics))


def _metrics(score: float, collisions: float) -> dict:
    return {"sim/score": score, "sim/collisions": collisions, "sim/avg_speed_mps": score + 1.0,
            "sim/rms_acc_mps2": 0.5, "sim/num_episodes": 5}


def test_report_names_the_best_trial_and_draws_the_study(tmp_path: Path, capsys) -> None:
    sweep = tmp_path / "multirun" / "tune_toy"
    _trial(sweep, 0, {"planner.a": 1.5, "planner.k": 3}, _metrics(2.0, 0.2))
    _trial(sweep, 1, {"planner.a": 0.25, "planner.k": 4}, _metrics(4.5, 0.0))
    _trial(sweep, 2, {"planner.a": 9.0, "planner.k": 1}, None, status="interrupted")
    (sweep / "optimization_results.yaml").write_text(
        "name: optuna\nbest_params:\n  planner.a: 0.25\n  planner.k: 4\nbest_value: 4.5\n")
    frame = read_study(sweep)
    assert frame["trial"].tolist() == [0, 1, 2] and frame["planner.a"].tolist() == [1.5, 0.25, 9.0]
    assert frame["status"].tolist() == ["complete", "complete", "interrupted"] and "experiment" not in frame
    assert frame.attrs["experiment"] == "tune_toy"  # the study's experiment, kept beside the trials
    assert frame.attrs["scenario"] == "tune_both"  # and the episodes its trials ran
    main([str(sweep), "--out", str(tmp_path / "out")])
    md = (tmp_path / "out" / "tune_toy.md").read_text()
    assert (tmp_path / "out" / "tune_toy.png").stat().st_size > 1000
    chosen = md.split("## Chosen values")[1].split("##")[0]
    assert "| `planner.a` | 0.25 |" in chosen and "| `planner.k` | 4 |" in chosen
    assert "2 complete of 3" in md and "`abc1234def`" in md and "best value 4.500" in md
    # the episodes, in words from the records' config
    assert ("5 episodes each of `scenario=tune_both` (as many of each part: `tune` (synthetic intersection scenes with "
            "reactive agents, seeds from 3,500,000); `tune_slow` (synthetic intersection scenes with reactive agents, "
            "seeds from 3,600,000 whose ego is handed over at <= 5 m/s); apart from") in md
    best_rows = [line for line in md.splitlines() if line.startswith("| 1 |") or line.startswith("| 0 |")]
    assert best_rows[0].startswith("| 1 | 4.500 | 0.00 [0.00, 0.43]")  # best first, with its Wilson interval
    assert "tune_toy.md" in capsys.readouterr().out
    assert len((tmp_path / "out" / "tune_toy.csv").read_text().splitlines()) == 1 + 3


def test_report_refuses_a_dir_without_trials_or_with_another_studys_trials(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no trial dirs"):
        read_study(tmp_path)
    sweep = tmp_path / "tune_toy"
    _trial(sweep, 0, {"planner.a": 1.5, "task.num_episodes": 5}, _metrics(2.0, 0.0))
    _trial(sweep, 1, {"planner.a": 3.0, "task.num_episodes": 5}, _metrics(4.0, 0.0))  # left by another study
    (sweep / "optimization_results.yaml").write_text("name: optuna\nbest_params:\n  planner.a: 1.5\nbest_value: 2.0\n")
    with pytest.raises(ValueError, match="is not the study's best_params"):
        main([str(sweep), "--out", str(tmp_path / "out")])
    (sweep / "1" / "metrics.json").unlink()
    main([str(sweep), "--out", str(tmp_path / "out")])
    chosen = (tmp_path / "out" / "tune_toy.md").read_text().split("## Chosen values")[1].split("##")[0]
    assert "planner.a" in chosen and "num_episodes" not in chosen  # a command's setting is not a tuned value


def test_a_grid_study_chooses_the_best_cell_among_the_values_it_varies(tmp_path: Path) -> None:
    """A basic-sweeper grid (no optimization_results.yaml): the chosen values are the best complete
    trial's swept overrides; an override every trial shares (the planner) is a setting, not a choice."""
    sweep = tmp_path / "tune_toy_grid"
    for n, (a, score) in enumerate([(0.25, 3.0), (0.5, 5.0), (1.0, 4.0)]):
        _trial(sweep, n, {"planner": "toy_margin", "planner.a": a}, _metrics(score, 0.05))
    main([str(sweep), "--out", str(tmp_path / "out")])
    md = (tmp_path / "out" / "tune_toy_grid.md").read_text()
    chosen = md.split("## Chosen values")[1].split("##")[0]
    assert "| `planner.a` | 0.5 |" in chosen and "toy_margin" not in chosen
    assert "over the grid" in md and "TPE" not in md
    assert "`python evaluate.py -m experiment=tune_toy planner=toy_margin`" in md  # the study's own command


def test_a_grid_study_with_tied_best_cells_names_the_tie(tmp_path: Path) -> None:
    """Cells with exactly the best score (a cap no episode reaches) are named as a tie: the chosen values
    list every tied value of the parameters they differ in, and the parameters they share stay single."""
    sweep = tmp_path / "tune_toy_budget"
    cells = [((16, 48), 5.0), ((16, 96), 4.0), ((32, 48), 5.0), ((32, 96), 4.0)]
    for n, ((agents, lanes), score) in enumerate(cells):
        _trial(sweep, n, {"planner": "toy_budget", "planner.agents": agents, "planner.lanes": lanes},
               _metrics(score, 0.05))
    main([str(sweep), "--out", str(tmp_path / "out")])
    md = (tmp_path / "out" / "tune_toy_budget.md").read_text()
    chosen = md.split("## Chosen values")[1].split("##")[0]
    assert "| `planner.agents` | 16 or 32 |" in chosen and "| `planner.lanes` | 48 |" in chosen
    assert "trials 0 (`planner.agents` 16), 2 (`planner.agents` 32) tie at the best score" in md
    # two parameters that differ across the tie: the sentence names each tied trial's pair of values
    pair = tmp_path / "tune_toy_pair"
    for n, ((agents, lanes), score) in enumerate([((16, 48), 5.0), ((32, 48), 4.0), ((32, 96), 5.0)]):
        _trial(pair, n, {"planner": "toy_budget", "planner.agents": agents, "planner.lanes": lanes},
               _metrics(score, 0.05))
    main([str(pair), "--out", str(tmp_path / "out")])
    assert ("trials 0 (`planner.agents` 16, `planner.lanes` 48), 2 (`planner.agents` 32, `planner.lanes` 96) "
            "tie at the best score") in (tmp_path / "out" / "tune_toy_pair.md").read_text()
    # without a tie the line says nothing of one
    (sweep / "2").rename(tmp_path / "gone")
    main([str(sweep), "--out", str(tmp_path / "out")])
    assert "tie at the best score" not in (tmp_path / "out" / "tune_toy_budget.md").read_text()


def test_an_alias_is_described_from_the_config_it_ran_with() -> None:
    changed = {**ALIASES, "tune": {**ALIASES["tune"], "first_seed": 4200000}}
    assert "seeds from 4,200,000" in describe_alias(changed, "tune_both")  # not a restated constant
    assert describe_alias(ALIASES, "missing") == "see the trials config"
    assert describe_alias({"scen1": {"av2": "24520ce8", "synthetic_seed": 3000101}}, "scen1") == \
        "av2 24520ce8, synthetic_seed 3000101"


def test_the_header_names_the_code_the_trials_ran_beside_a_dirty_tree(tmp_path: Path) -> None:
    """A trial from a dirty tree whose code fingerprint is the clean trials' ran the same code (the edits
    lay outside mind/, conf/ and the entry points); the header says both, and a trial of other code shows
    as a second fingerprint."""
    sweep = tmp_path / "tune_toy"
    _trial(sweep, 0, {"planner.a": 1.5}, _metrics(2.0, 0.0), code="7ba4e7405230" + "0" * 52)
    _trial(sweep, 1, {"planner.a": 3.0}, _metrics(4.0, 0.0), dirty=True, code="7ba4e7405230" + "0" * 52)
    (sweep / "optimization_results.yaml").write_text("name: optuna\nbest_params:\n  planner.a: 3.0\nbest_value: 4.0\n")
    main([str(sweep), "--out", str(tmp_path / "out")])
    header = (tmp_path / "out" / "tune_toy.md").read_text().split("## Chosen values")[0]
    assert "(some trials from a dirty tree; code fingerprint `7ba4e7405230`)" in header
    assert "code" not in (tmp_path / "out" / "tune_toy.md").read_text().split("## Best")[1].split("\n")[2]  # not a tuned column
    _trial(sweep, 2, {"planner.a": 0.5}, _metrics(1.0, 0.0), code="ffff" + "0" * 60)
    main([str(sweep), "--out", str(tmp_path / "out")])
    header = (tmp_path / "out" / "tune_toy.md").read_text().split("## Chosen values")[0]
    assert "code fingerprint `7ba4e7405230`, `ffff00000000`" in header


def test_the_objective_line_names_the_collision_penalty_the_trials_ran_with(tmp_path: Path) -> None:
    """The penalty comes from the records' ``task.score_collision_penalty``; records that predate the key
    maximised avgSpd - 10 x collision share - rmsAcc."""
    lines = {}
    for penalty, name in ((100.0, "new"), (None, "old")):
        sweep = tmp_path / name / "tune_toy"
        _trial(sweep, 0, {"planner.a": 1.5}, _metrics(2.0, 0.0), penalty=penalty)
        (sweep / "optimization_results.yaml").write_text("name: optuna\nbest_params:\n  planner.a: 1.5\nbest_value: 2.0\n")
        assert read_study(sweep).attrs["score_collision_penalty"] == (penalty or 10.0)
        main([str(sweep), "--out", str(tmp_path / name / "out")])
        md = (tmp_path / name / "out" / "tune_toy.md").read_text()
        lines[name] = next(line for line in md.splitlines() if line.startswith("- objective:"))
    assert "avgSpd - 100 × collision share - rmsAcc" in lines["new"]
    assert "avgSpd - 10 × collision share - rmsAcc" in lines["old"]
