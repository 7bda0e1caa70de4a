"""Evaluation runs on dashboards (mind/report/dashboard.py) and the closed-loop tuning experiment.

Real ``evaluate.py`` runs in subprocesses; the offline wandb runs are read back with wandb's own
reader (``wandb leet inspect --json``), TensorBoard event files with its EventAccumulator.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from mind.report.dashboard import collect_artifacts, flatten_metrics, log_evaluation, markdown_table
from mind.report.records import REPO_ROOT
from mind.tasks.closed_loop import compose_closed_loop, resolve_study

CONF_DIR = REPO_ROOT / "conf"
WANDB_CLI = Path(sys.executable).with_name("wandb")


def _evaluate(args: list[str], cwd: Path, timeout: float = 90.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "WANDB_MODE": "offline", "WANDB_SILENT": "true", "OMP_NUM_THREADS": "1",
           "MPLBACKEND": "Agg", "HYDRA_FULL_ERROR": "1", "PYTHONPATH": str(REPO_ROOT)}
    proc = subprocess.run([sys.executable, str(REPO_ROOT / "evaluate.py"), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    return proc


def _wandb_records(run_dir: Path) -> list[dict]:
    runs = sorted((run_dir / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(runs) == 1, f"expected one offline wandb run under {run_dir}"
    out = subprocess.run([str(WANDB_CLI), "leet", "inspect", "--json", str(runs[0])],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def _history(records: list[dict]) -> dict:
    items = [r["history"]["item"] for r in records if r.get("type") == "history"]
    assert len(items) == 1, "scalars, tables and media are logged as one history step"
    return items[0]


def _run_info(records: list[dict]) -> dict:
    return next(r["run"] for r in records if r.get("type") == "run")


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------


def test_flatten_metrics_keeps_the_numbers_under_slash_keys() -> None:
    metrics = {"overall": {"avg_min_fde6": 1.5, "num_actors": 3}, "per_kind": {"highway": {"actor_mr6": 0.25}},
               "sim/collisions": 0.0, "collision": True, "planner": "aime", "scenario_ids": ["a", "b"],
               "n": np.int64(4)}
    assert flatten_metrics(metrics) == {"overall/avg_min_fde6": 1.5, "overall/num_actors": 3.0,
                                        "per_kind/highway/actor_mr6": 0.25, "sim/collisions": 0.0,
                                        "collision": 1.0, "n": 4.0}


def test_markdown_table_lists_rows_and_counts_the_rest() -> None:
    frame = pd.DataFrame({"scenario_id": ["s0", "s1", "s2"], "min_fde": [1.0, 2.5, 4.0]})
    text = markdown_table(frame, max_rows=2)
    lines = text.splitlines()
    assert lines[:4] == ["| scenario_id | min_fde |", "|---|---|", "| s0 | 1.0 |", "| s1 | 2.5 |"]
    assert "(1 more rows in the CSV file)" in text


def test_tensorboard_gets_scalars_table_and_png_and_a_broken_logger_only_warns(tmp_path: Path, caplog) -> None:
    run_dir = tmp_path / "run"
    (run_dir / "figures").mkdir(parents=True)
    pd.DataFrame({"scenario_id": ["x", "y"], "avg_speed_mps": [3.0, 4.0]}).to_csv(run_dir / "episodes.csv", index=False)
    image = np.zeros((12, 20, 4), dtype=np.uint8)
    image[..., 0], image[..., 3] = 200, 255
    iio.imwrite(run_dir / "figures" / "fig.png", image)
    metrics = {"sim/avg_speed_mps": 3.5, "planner": "aime"}
    art = collect_artifacts(metrics, run_dir)
    assert set(art.tables) == {"episodes"} and [p.name for p in art.images] == ["fig.png"] and not art.videos
    cfg = OmegaConf.create({
        "task_name": "evaluate", "task": {"name": "closed_loop"},
        "logger": {
            "broken": {"_target_": "mind.report.dashboard.no_such_logger"},
            "tensorboard": {"_target_": "lightning.pytorch.loggers.TensorBoardLogger",
                            "save_dir": str(run_dir / "tensorboard"), "name": None, "default_hp_metric": False},
        },
    })
    with caplog.at_level(logging.WARNING, logger="mind.report.dashboard"):
        written = log_evaluation(cfg, metrics, run_dir)
    assert written == ["tensorboard"]
    assert any("logger broken failed" in r.getMessage() for r in caplog.records)
    events = EventAccumulator(str(run_dir / "tensorboard" / "version_0"), size_guidance={"images": 0, "tensors": 0})
    events.Reload()
    assert events.Scalars("sim/avg_speed_mps")[0].value == pytest.approx(3.5)
    png = events.Images("media/fig")[0]
    assert (png.width, png.height) == (20, 12)
    assert any(tag.startswith("table/episodes") for tag in events.Tags()["tensors"])
    assert log_evaluation(cfg, None, run_dir) == []  # a failed job logs nothing


# ------------------------------------------------------------------------------------------------
# evaluate.py runs
# ------------------------------------------------------------------------------------------------


def test_prediction_run_logs_metrics_and_scenarios_to_wandb_and_tensorboard(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    _evaluate(["predictor=constant_velocity", "data.synthetic.num_test=8", "logger=[wandb,tensorboard]",
               f"hydra.run.dir={run_dir}"], cwd=tmp_path)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    scenarios = pd.read_csv(run_dir / "scenarios.csv")
    records = _wandb_records(run_dir)
    item = _history(records)
    assert item["overall/avg_min_fde6"] == pytest.approx(metrics["overall"]["avg_min_fde6"], rel=1e-12)
    assert item["per_kind/highway/actor_mr6"] == pytest.approx(metrics["per_kind"]["highway"]["actor_mr6"])
    assert item["ego/min_fde6_route"] == pytest.approx(metrics["ego"]["min_fde6_route"])
    assert item["table/scenarios._type"] == "table-file"
    assert item["table/scenarios.nrows"] == len(scenarios) == metrics["overall"]["num_scenarios"]
    run = _run_info(records)
    assert run["run_group"] == "evaluate" and run["job_type"] == "prediction"
    assert run["display_name"] == "data.synthetic.num_test=8,predictor=constant_velocity"
    config = next(r["config"]["update"] for r in records if r.get("type") == "config")
    assert config["data"]["synthetic"]["num_test"] == 8  # the resolved config goes with the run

    events = EventAccumulator(str(run_dir / "tensorboard" / "version_0"))
    events.Reload()
    logged = events.Scalars("overall/avg_min_fde6")
    assert len(logged) == 1 and logged[0].value == pytest.approx(metrics["overall"]["avg_min_fde6"], rel=1e-6)


TREE_KNOBS = ("planner.tree.beta", "planner.tree.delta_rad", "planner.tree.max_depth")
SHARED_WEIGHTS = ("planner.optim.ilqr.costs.decision", "planner.optim.ilqr.costs.collision",
                  "planner.optim.reward.lambda_safe", "planner.optim.reward.lambda_eff")


def test_every_planner_is_tuned_with_the_same_procedure() -> None:
    """experiment=tune_<planner>: one sampler, trial budget, objective, seeds and weight space; only
    the planner's own structural knobs differ."""
    cfgs = {}
    for planner in ("aime", "nn_cp", "mb_cp"):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfgs[planner] = compose(config_name="evaluate", overrides=[f"experiment=tune_{planner}"],
                                    return_hydra_config=True)
    own = {"aime": set(TREE_KNOBS), "nn_cp": set(),
           "mb_cp": {f"planner.model.{k}" for k in ("num_key_agents", "hypotheses_per_key_agent", "interaction_radius_m",
                                                     "max_scenarios", "branch_divergence_m")}
           | {"planner.optim.reward.cvar_alpha"}}
    for planner, cfg in cfgs.items():
        sw = cfg.hydra.sweeper
        assert cfg.planner.name == planner and cfg.scenario == "tune_both" and cfg.objective == "sim/score"
        assert (sw.n_trials, sw.direction, sw.sampler.seed, sw.sampler.n_startup_trials) == (40, "maximize", 0, 10)
        assert cfg.task.num_episodes == 5 and sw.study_name == f"tune_{planner}"
        assert set(sw.params) == set(SHARED_WEIGHTS) | own[planner]
        for key in SHARED_WEIGHTS:
            assert sw.params[key] == cfgs["aime"].hydra.sweeper.params[key]


def test_tune_aime_composes_a_maximising_closed_loop_study() -> None:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=["experiment=tune_aime"], return_hydra_config=True)
    sweeper = cfg.hydra.sweeper
    assert sweeper._target_ == "hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper"
    assert sweeper.direction == "maximize" and sweeper.n_trials == 40
    assert set(sweeper.params) == {*TREE_KNOBS, *SHARED_WEIGHTS}
    assert cfg.task.name == "closed_loop" and cfg.planner.name == "aime" and cfg.objective == "sim/score"
    study = resolve_study(compose_closed_loop(["experiment=tune_aime", "task.num_episodes=3"]))
    seeds = [e.seed for e in study.episodes]
    # 3 `tune` and the first 3 slow `tune_slow` seeds: none of Table III's suites (3,000,000.., 3,100,000..)
    assert seeds[:3] == [3_500_000, 3_500_001, 3_500_002] and len(seeds) == 6
    assert all(3_600_000 <= s < 3_700_000 for s in seeds[3:]) and seeds[3:] == sorted(seeds[3:])
    assert {e.source for e in study.episodes} == {"synthetic"}


@pytest.mark.timeout(120)
def test_tune_aime_two_trials_write_the_best_values_and_grouped_wandb_runs(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = _evaluate(["-m", "experiment=tune_aime", "hydra.sweeper.n_trials=2", "task.num_episodes=1",
                      "sim.synthetic.config.episode_length_s=5.4", "render=true", "logger=wandb",
                      f"ckpt_path={REPO_ROOT / 'checkpoints' / 'mind_cpu.ckpt'}",
                      f"hydra.sweep.dir={sweep}"], cwd=tmp_path, timeout=110)
    best = OmegaConf.load(sweep / "optimization_results.yaml")
    scores = {}
    for job in ("0", "1"):
        m = json.loads((sweep / job / "metrics.json").read_text())
        assert m["sim/num_steps"] == 6.0  # 4.9 s -> 5.4 s: the hand-over state and 5 planned steps
        penalty = OmegaConf.load(sweep / job / ".hydra" / "config.yaml").task.score_collision_penalty
        assert m["sim/score"] == pytest.approx(
            m["sim/avg_speed_mps"] - penalty * m["sim/collisions"] - m["sim/rms_acc_mps2"])
        episodes = pd.read_csv(sweep / job / "episodes.csv")
        assert episodes["seed"].tolist()[0] == 3_500_000 and len(episodes) == 2  # one `tune`, one `tune_slow`
        assert episodes["avg_speed_mps"].mean() == pytest.approx(m["sim/avg_speed_mps"])
        scores[job] = m["sim/score"]
        records = _wandb_records(sweep / job)
        item, run = _history(records), _run_info(records)
        assert run["run_group"] == str(sweep) and run["job_type"] == "closed_loop"
        assert item["sim/score"] == pytest.approx(m["sim/score"])
        assert item["media/episode._type"] == "video-file" and item["media/speed_accel._type"] == "image-file"
        assert item["table/episodes.nrows"] == 2
    assert best.best_value == pytest.approx(max(scores.values()))
    assert set(best.best_params) == {*TREE_KNOBS, *SHARED_WEIGHTS}
    assert 3.0 <= best.best_params["planner.tree.beta"] <= 15.0 and 3 <= best.best_params["planner.tree.max_depth"] <= 6
    assert "Best parameters" in proc.stdout + proc.stderr


@pytest.mark.timeout(200)
def test_a_stopped_tuning_study_resumes_where_it_stopped(tmp_path: Path) -> None:
    """A study's sweep dir is fixed (``multirun/<task_name>``): run again after a stop, the seeded sampler
    proposes the same trials, finished ones are read back from their records, and the lost one is re-run
    with the parameters it had (MB+CP: no network; one trial per batch, so that trials 1 and 2 are the
    sampler's TPE proposals from the trials before them)."""
    args = ["-m", "experiment=tune_mb_cp", "hydra.sweeper.n_trials=3", "hydra.sweeper.n_jobs=1",
            "hydra.sweeper.sampler.n_startup_trials=1", "task.num_episodes=1", "sim.synthetic.config.episode_length_s=5.2"]
    _evaluate(args, cwd=tmp_path, timeout=90)
    sweep = tmp_path / "multirun" / "tune_mb_cp"
    first = OmegaConf.load(sweep / "optimization_results.yaml")
    lost = OmegaConf.load(sweep / "2" / ".hydra" / "overrides.yaml")
    assert lost != OmegaConf.load(sweep / "1" / ".hydra" / "overrides.yaml")
    score = json.loads((sweep / "2" / "metrics.json").read_text())["sim/score"]
    shutil.rmtree(sweep / "2")  # as if the study had stopped before its last trial
    proc = _evaluate(args, cwd=tmp_path, timeout=90)
    log = proc.stdout + proc.stderr
    assert log.count("skipping closed_loop: complete record") == 2
    assert OmegaConf.load(sweep / "2" / ".hydra" / "overrides.yaml") == lost
    assert json.loads((sweep / "2" / "metrics.json").read_text())["sim/score"] == score  # the same plans
    assert OmegaConf.load(sweep / "optimization_results.yaml") == first
