"""Closed-loop task: evaluate.py end to end, scenario resolution, the Table III experiment."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra.utils import instantiate

from mind.data.synthetic import generate_scenario
from mind.tasks.closed_loop import (
    compose_closed_loop,
    handover_speed_mps,
    resolve_study,
    run_study,
    slow_handover_seeds,
)
from mind.types import ScenarioKind

REPO = Path(__file__).resolve().parents[2]
FAST = ["predictor=constant_velocity", "planner.optim.ilqr.solver.max_iterations=5", "task.num_threads=1"]


def _evaluate(args: list[str], timeout: int = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "evaluate.py", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)


def test_av2_episode_via_evaluate(av2_samples_dir, tmp_path):
    run_dir = tmp_path / "run"
    proc = _evaluate(["task=closed_loop", "planner=nn_cp", "data=av2", f"data.root={av2_samples_dir}",
                      "scenario=08a8b0c9-f93f-4ade-bcaa-e5348aeca381", "sim.av2.config.episode_length_s=4.4",
                      f"hydra.run.dir={run_dir}", *FAST])
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["planner"] == "nn_cp" and metrics["source"] == "av2"
    assert metrics["scenario"] == "08a8b0c9-f93f-4ade-bcaa-e5348aeca381"
    assert metrics["sim/num_steps"] == 5.0  # 4.0 s -> 4.4 s: the hand-over state and 4 steps
    assert metrics["sim/avg_speed_mps"] > 0.5  # the logged ego enters at ~4.7 m/s
    for key in ("sim/max_abs_acc_mps2", "sim/rms_acc_mps2", "sim/collisions", "sim/tree_building_ms"):
        assert key in metrics and metrics[key] == metrics[key]  # present and not NaN
    # one episode: the Wilson interval of 0 or 1 collision in 1 trial; no bootstrap interval of one value
    lo, hi = metrics["sim/collisions_ci95_lo"], metrics["sim/collisions_ci95_hi"]
    assert 0.0 <= lo <= metrics["sim/collisions"] <= hi <= 1.0 and hi - lo > 0.5
    assert metrics["sim/avg_speed_mps_ci95_lo"] != metrics["sim/avg_speed_mps_ci95_lo"]  # NaN


def test_synthetic_episode_renders(tmp_path):
    run_dir = tmp_path / "run"
    proc = _evaluate(["task=closed_loop", "planner=mb_cp", "data=synthetic", "scenario=3", "render=true",
                      "sim.synthetic.config.episode_length_s=5.4", f"hydra.run.dir={run_dir}", *FAST])
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["scenario_ids"] == ["synthetic-intersection-000003"] and metrics["planner"] == "mb_cp"
    gif, png = run_dir / "episode.gif", run_dir / "speed_accel.png"
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a") and png.read_bytes()[:4] == b"\x89PNG"


def test_unknown_av2_scenario_fails_with_the_id(av2_samples_dir, tmp_path):
    cfg = compose_closed_loop(["data=av2", f"data.root={av2_samples_dir}", "scenario=not-a-scenario", *FAST])
    with pytest.raises(FileNotFoundError, match="not-a-scenario"):
        run_study(cfg, tmp_path)


def test_aliases_resolve_to_av2_samples_or_synthetic_stand_ins(av2_samples_dir, tmp_path):
    cfg = compose_closed_loop(["data=av2", f"data.root={av2_samples_dir}", "scenario=scen1"])
    plan = resolve_study(cfg)
    assert plan.label == "scen1" and plan.episodes[0].source == "av2"
    assert plan.episodes[0].scenario_id == "24520ce8-038f-4e5e-a455-8c06877504ab"
    cfg = compose_closed_loop(["data=av2", f"data.root={tmp_path / 'absent'}", "scenario=scen2"])
    spec = resolve_study(cfg).episodes[0]
    assert spec.source == "synthetic" and spec.seed == 3000102
    cfg = compose_closed_loop(["data=synthetic", "scenario=suite", "task.num_episodes=3", "seed=1"])
    assert [e.seed for e in resolve_study(cfg).episodes] == [3000001, 3000002, 3000003]
    cfg = compose_closed_loop(["data=synthetic", "scenario=17", "data.kind=street"])
    spec = resolve_study(cfg).episodes[0]
    assert (spec.seed, spec.kind.value) == (17, "street")
    with pytest.raises(ValueError, match="scenario"):
        resolve_study(compose_closed_loop(["data=synthetic"]))


def test_slow_handover_alias_keeps_the_first_seeds_with_a_slow_ego():
    cfg = compose_closed_loop(["data=synthetic", "scenario=tune_slow", "task.num_episodes=3"])
    seeds = [e.seed for e in resolve_study(cfg).episodes]
    handover = instantiate(cfg.sim.synthetic.config).handover_step  # 4.9 s -> step 49
    kind = ScenarioKind.INTERSECTION
    speeds = {s: handover_speed_mps(generate_scenario(kind, s), handover) for s in range(3600000, seeds[-1] + 1)}
    # exactly the seeds at <= 5 m/s, in order, and the ego's logged speed at step 49 is what is compared
    assert seeds == [s for s, v in speeds.items() if v <= 5.0] and seeds[0] >= 3600000
    scen = generate_scenario(kind, seeds[0])
    assert speeds[seeds[0]] == pytest.approx(float(np.hypot(*scen.tracks.velocities[scen.ego_index, 49])))
    assert sum(v > 5.0 for v in speeds.values()) > 0  # the filter dropped faster hand-overs
    with pytest.raises(ValueError, match="max_handover_speed_mps"):
        slow_handover_seeds(kind, 0, 1, 0.0, handover, "task.aliases.x")



def test_an_alias_of_parts_runs_each_suite_in_turn():
    both = resolve_study(compose_closed_loop(["data=synthetic", "scenario=tune_both", "task.num_episodes=2"]))
    parts = [resolve_study(compose_closed_loop(["data=synthetic", f"scenario={p}", "task.num_episodes=2"]))
             for p in ("tune", "tune_slow")]
    assert both.label == "tune_both" and len(both.episodes) == 4
    assert both.episodes == parts[0].episodes + parts[1].episodes
    assert [e.seed for e in both.episodes[:2]] == [3500000, 3500001] and both.episodes[2].seed >= 3600000
    for bad in ("[scen1]", "[tune, nowhere]", "[]"):
        cfg = compose_closed_loop(["data=synthetic", "scenario=tune_both", f"task.aliases.tune_both.parts={bad}"])
        with pytest.raises(ValueError, match="task.aliases.tune_both.parts"):
            resolve_study(cfg)

def test_table3_sweep_aggregates_into_a_table(av2_samples_dir, tmp_path):
    sweep, results = tmp_path / "sweep", tmp_path / "results"
    proc = _evaluate(["-m", "experiment=table3", "planner=mb_cp", "hydra.sweeper.params.scenario=scen3",
                      f"data.root={av2_samples_dir}", "sim.av2.config.episode_length_s=4.3",
                      f"hydra.sweep.dir={sweep}", f"hydra.callbacks.aggregate.results_dir={results}", *FAST], timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    md = (results / "table3.md").read_text()
    assert "Scen. III" in md and "MB+CP" in md and "2.24" in md  # our row beside the paper's
    csv = (results / "table3.csv").read_text()
    assert "scen3" in csv or "Scen. III" in csv


def test_a_killed_job_resumes_after_its_last_finished_episode(tmp_path, monkeypatch):
    """A suite job killed during its third episode: the rerun simulates only episodes 3-4 and ends
    with the same episodes and driving metrics as an uninterrupted run."""
    import mind.tasks.closed_loop as cl

    args = ["planner=mb_cp", "data=synthetic", "scenario=suite", "task.num_episodes=4",
            "sim.synthetic.config.episode_length_s=5.4", *FAST]
    straight = run_study(compose_closed_loop(args, tmp_path / "a"), tmp_path / "a")
    simulate, calls = cl.simulate, []

    def killed_at_third(*a, **kw):
        calls.append(a[0].seed)
        if len(calls) == 3:
            raise KeyboardInterrupt  # the kill
        return simulate(*a, **kw)

    monkeypatch.setattr(cl, "simulate", killed_at_third)
    with pytest.raises(KeyboardInterrupt):
        run_study(compose_closed_loop(args, tmp_path / "b"), tmp_path / "b")
    log_lines = (tmp_path / "b" / cl.EPISODE_LOG).read_text().splitlines()
    assert len(log_lines) == 1 + 2  # header + the two finished episodes
    calls.clear()
    monkeypatch.setattr(cl, "simulate", lambda *a, **kw: (calls.append(a[0].seed), simulate(*a, **kw))[1])
    resumed = run_study(compose_closed_loop(args, tmp_path / "b"), tmp_path / "b")
    assert len(calls) == 2  # episodes 3 and 4 only
    assert resumed["scenario_ids"] == straight["scenario_ids"]
    for key in ("sim/avg_speed_mps", "sim/rms_acc_mps2", "sim/collisions", "sim/num_episodes"):
        assert resumed[key] == pytest.approx(straight[key])
    assert not (tmp_path / "b" / cl.EPISODE_LOG).exists()  # complete: the log is gone
    # another config: the log is not reused
    (tmp_path / "c").mkdir()
    cl.EpisodeLog(tmp_path / "c" / cl.EPISODE_LOG, "other").start([])
    calls.clear()
    run_study(compose_closed_loop(args, tmp_path / "c"), tmp_path / "c")
    assert len(calls) == 4
