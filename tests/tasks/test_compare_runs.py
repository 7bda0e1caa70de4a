"""mind.tasks.compare_runs: closed-loop job dirs side by side, paired on their common seeds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mind.metrics.intervals import paired_mean_test, paired_share_test, wilson_interval
from mind.tasks.closed_loop import EPISODE_LOG, EpisodeRecord, EpisodeSpec
from mind.tasks.compare_runs import compare, load_run, main
from mind.types import ScenarioKind


def _job(path: Path, seeds, collision, speed, partial: bool = False, revision: str = "abc1234567") -> Path:
    path.mkdir(parents=True)
    (path / ".hydra").mkdir()
    (path / ".hydra" / "overrides.yaml").write_text("- task=closed_loop\n- planner=aime\n")
    (path / "record.json").write_text(json.dumps({"git_revision": revision, "git_dirty": False,
                                                  "status": "running" if partial else "complete"}))
    if partial:
        lines = [json.dumps({"fingerprint": "x"})]
        for s, c, v in zip(seeds, collision, speed):
            spec = EpisodeSpec("synthetic", None, int(s), ScenarioKind.INTERSECTION)
            rec = EpisodeRecord(spec, f"synthetic-intersection-{s}", {"collision": float(c), "avg_speed_mps": float(v),
                                                                       "rms_acc_mps2": 1.0}, {}, [])
            lines.append(json.dumps(rec.to_json()))
        (path / EPISODE_LOG).write_text("\n".join(lines) + "\n" + '{"spec": {"sou')  # the last line cut by a kill
    else:
        pd.DataFrame({"scenario_id": [f"synthetic-intersection-{s}" for s in seeds], "seed": seeds,
                      "collision": np.asarray(collision, dtype=float), "avg_speed_mps": speed,
                      "rms_acc_mps2": 1.0}).to_csv(path / "episodes.csv", index=False)
    return path


def test_compare_pairs_on_common_seeds_and_matches_the_interval_functions(tmp_path):
    rng = np.random.default_rng(0)
    seeds = np.arange(100, 140)
    ca, cb = rng.random(40) < 0.3, rng.random(40) < 0.1
    va, vb = rng.normal(6.0, 0.5, 40), rng.normal(5.5, 0.5, 40)
    ref = load_run("ref", _job(tmp_path / "a", seeds, cb, vb))
    # the other job ran 30 of those seeds, in another order, after 5 the reference did not
    order = rng.permutation(30)
    other_seeds = np.concatenate([np.arange(900, 905), seeds[:30][order]])
    other = load_run("other", _job(tmp_path / "b", other_seeds, np.concatenate([[True] * 5, ca[:30][order]]),
                                   np.concatenate([[7.0] * 5, va[:30][order]])))
    table = compare([ref, other]).set_index("run")
    assert table.loc["other", "episodes"] == 35 and table.loc["other", "collisions"] == ca[:30].sum() + 5
    lo, hi = wilson_interval(int(ca[:30].sum()) + 5, 35)
    assert table.loc["other", "collision_lo"] == pytest.approx(lo) and table.loc["other", "collision_hi"] == pytest.approx(hi)
    assert table.loc["other", "paired_episodes"] == 30
    assert table.loc["other", "only_this"] == int((ca[:30] & ~cb[:30]).sum())
    assert table.loc["other", "only_reference"] == int((cb[:30] & ~ca[:30]).sum())
    assert table.loc["other", "collision_p"] == pytest.approx(paired_share_test(ca[:30], cb[:30]))
    assert table.loc["other", "avg_spd_p"] == pytest.approx(paired_mean_test(va[:30], vb[:30]))
    assert np.isnan(table.loc["ref", "collision_p"])  # the reference is not paired with itself


def test_a_running_job_is_read_from_its_episode_log(tmp_path):
    run = load_run("running", _job(tmp_path / "r", [1, 2, 3], [0, 1, 0], [5.0, 6.0, 7.0], partial=True))
    assert not run.complete and list(run.episodes["seed"]) == [1, 2, 3]  # the cut line is not an episode
    assert run.episodes["collision"].sum() == 1 and run.episodes["avg_speed_mps"].mean() == pytest.approx(6.0)


def test_bad_inputs_name_the_problem(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="empty"):
        load_run("x", tmp_path / "empty")
    job = _job(tmp_path / "j", [1, 1], [0, 0], [5.0, 5.0])
    with pytest.raises(ValueError, match="episodes repeat"):
        load_run("x", job)
    broken = _job(tmp_path / "k", [1, 2], [0, 1], [5.0, 5.0])
    pd.read_csv(broken / "episodes.csv").drop(columns="rms_acc_mps2").to_csv(broken / "episodes.csv", index=False)
    with pytest.raises(ValueError, match="rms_acc_mps2"):
        load_run("x", broken)
    pd.read_csv(broken / "episodes.csv").assign(rms_acc_mps2=1.0, collision=[0.0, np.nan]).to_csv(
        broken / "episodes.csv", index=False)
    with pytest.raises(ValueError, match="without a collision value"):
        load_run("x", broken)
    corrupt = _job(tmp_path / "c", [1], [0], [5.0])
    (corrupt / "record.json").write_text("{not json")
    with pytest.raises(ValueError, match="record.json"):
        load_run("x", corrupt)
    good = load_run("g", _job(tmp_path / "g", [1], [0], [5.0]))
    with pytest.raises(ValueError, match="reference"):
        compare([good], reference="nope")


def test_main_writes_the_report_with_provenance(tmp_path):
    a = _job(tmp_path / "a", [1, 2, 3, 4], [0, 0, 1, 0], [5.0, 5.0, 5.0, 5.0], revision="1111111111aa")
    b = _job(tmp_path / "b", [1, 2, 3, 4], [1, 1, 1, 0], [6.0, 6.0, 6.0, 6.0], partial=True)
    out = tmp_path / "out" / "cmp.md"
    assert main(["--run", f"A={a}", "--run", f"B={b}", "--reference", "A", "--out", str(out)]) == 0
    text = out.read_text()
    assert "2 / 0 of 4" in text  # B collided on seeds 1 and 2 only
    assert "`1111111111`" in text and "not complete" in text and "planner=aime" in text
    assert pd.read_csv(out.with_suffix(".csv"))["collisions"].tolist() == [1, 3]
