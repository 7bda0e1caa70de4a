"""Table I scoring: the scene-frame scoring of SceneInputs agrees with av2 on map-frame tracks."""

import numpy as np
import pytest
from av2.datasets.motion_forecasting.eval import metrics as av2_metrics

from mind.data.features import FeatureConfig, build_scene_inputs
from mind.data.synthetic import generate_scenario
from mind.model.baselines import ConstantVelocityPredictor
from mind.tasks.prediction import evaluate_predictor, score_batch, summarise
from mind.types import DT_S, TrackCategory

CFG = FeatureConfig()


@pytest.fixture(scope="module")
def scenes():
    return [generate_scenario("intersection", 2_000_000 + i) for i in range(2)] + [
        generate_scenario("highway", 2_000_100)
    ]


def _cv_map_frame(sc, idx):
    """Constant-velocity forecast straight from the map-frame tracks (the reference)."""
    t0 = sc.current_step
    pos = sc.tracks.positions[idx, t0]
    vel = sc.tracks.velocities[idx, t0]
    steps = np.arange(1, 61) * DT_S
    return pos[:, None] + vel[:, None] * steps[None, :, None]


def test_scene_frame_scores_equal_av2_on_map_frame(scenes):
    batch = build_scene_inputs(scenes, CFG)
    pred = ConstantVelocityPredictor()(batch)
    records = score_batch(batch, pred, [sc.scenario_id for sc in scenes])
    assert len(records) == len(scenes)
    for sc, rec in zip(scenes, records):
        assert rec.scenario_id == sc.scenario_id
        t = sc.tracks
        scored = np.isin(t.categories, [TrackCategory.SCORED_TRACK, TrackCategory.FOCAL_TRACK])
        scored &= t.valid[:, sc.current_step] & t.valid[:, sc.current_step + 1 :].all(1)
        idx = np.flatnonzero(scored)
        assert rec.num_actors == len(idx)
        forecasts = _cv_map_frame(sc, idx)[:, None]  # [M, 1, 60, 2]
        gt = t.positions[idx, sc.current_step + 1 :]
        assert rec.min_fde == pytest.approx(float(av2_metrics.compute_world_fde(forecasts, gt).min()), abs=1e-3)
        assert rec.min_ade == pytest.approx(float(av2_metrics.compute_world_ade(forecasts, gt).min()), abs=1e-3)
        # constant velocity from the current velocity: every step drivable (K worlds x 60 steps per actor)
        assert rec.num_steps == rec.num_actors * pred.num_modes * 60 and rec.num_plausible == rec.num_steps


def test_summary_groups_by_kind_and_ego_ablation(scenes):
    batch = build_scene_inputs(scenes, CFG)
    run = evaluate_predictor(ConstantVelocityPredictor(), [batch])
    summary = summarise(run.records)
    assert set(summary["per_kind"]) == {"intersection", "highway"}
    assert summary["per_kind"]["highway"]["num_scenarios"] == 1
    assert summary["overall"]["num_actors"] == sum(r.num_actors for r in run.records)
    # constant velocity ignores the route command: both ego errors are identical and finite
    np.testing.assert_allclose(run.ego_fde_route, run.ego_fde_no_route)
    assert np.all(np.isfinite(run.ego_fde_route)) and len(run.ego_fde_route) > 0


def test_metrics_count_skips_and_rows_carry_av2_ids(tmp_path, av2_samples_dir):
    """Table I on a flat AV2 folder with one good, one damaged and one map-only scenario."""
    import json
    import shutil

    import pandas as pd
    from hydra import compose, initialize_config_dir

    from mind.report.records import REPO_ROOT
    from mind.tasks.prediction import run
    from mind.tasks.runner import run_task

    good, damaged, map_only = sorted(p.name for p in av2_samples_dir.iterdir() if p.is_dir())[:3]
    root = tmp_path / "av2"
    for sid in (good, damaged, map_only):
        shutil.copytree(av2_samples_dir / sid, root / sid)
        for f in (root / sid).iterdir():
            f.chmod(0o644)
    bad = root / damaged / f"scenario_{damaged}.parquet"
    bad.write_bytes(bad.read_bytes()[:500])
    (root / map_only / f"scenario_{map_only}.parquet").unlink()
    overrides = [
        "task=prediction", "predictor=constant_velocity", "data=av2_samples", f"data.av2.root={root}",
        f"data.cache_dir={tmp_path / 'cache'}", "data.features.max_agents=8", "data.features.max_lanes=24",
        f"paths.root_dir={REPO_ROOT}", f"paths.output_dir={tmp_path}",
    ]
    with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=overrides)
    out = tmp_path / "run"
    run_task(cfg, run, "prediction", out_dir=out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenes_evaluated"] == 1 and metrics["scenes_skipped"] == 2
    assert set(metrics["skip_reasons"]) == {damaged, map_only}
    assert "cannot read scenario parquet" in metrics["skip_reasons"][damaged]
    assert f"scenario_{map_only}.parquet: file not found" in metrics["skip_reasons"][map_only]
    rows = pd.read_csv(out / "scenarios.csv")
    assert rows["scenario_id"].tolist() == [good]
    assert metrics["overall"]["num_scenarios"] == 1
