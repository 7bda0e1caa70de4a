"""Table II task: coverage arithmetic, agent rule, the task on tiny sequences, reference cache, mini sweep."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf

from mind.report.records import REPO_ROOT
from mind.tasks.aime_effectiveness import run
from mind.tasks.reference_cache import ReferenceCache, ReferenceEntry, predictor_fingerprint
from mind.tree.coverage import coverage_of
from mind.tree.metrics import distinct_modalities, modality_coverage

sys.path.insert(0, str(REPO_ROOT / "tests" / "model"))
from model_configs import tiny_net  # noqa: E402

K_TINY = 3  # modes of the tiny network


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory) -> Path:
    """A Lightning-layout checkpoint of a tiny randomly initialised ScenePredictor."""
    torch.manual_seed(0)
    cfg = tiny_net()
    net = instantiate(cfg)
    path = tmp_path_factory.mktemp("ckpt") / "tiny.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "hyper_parameters": {"net": cfg}}, path)
    return path


def compose_task(*overrides: str):
    with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
        return compose(config_name="evaluate", overrides=["task=aime_effectiveness", *overrides])


# ------------------------------------------------------------------------------------------------
# reference cache
# ------------------------------------------------------------------------------------------------


def test_reference_entry_round_trip_and_unreadable_file(tmp_path: Path) -> None:
    cache = ReferenceCache(tmp_path / "refs")
    entry = ReferenceEntry(
        scenario_id="s-1", modalities=np.array([[0, 2], [0, -1]]), agents=np.array([False, True]),
        agent_track_index=np.array([3, 7]), num_leaves=36, num_nodes=43, wall_time_s=1.5, network_calls=2,
        nodes_predicted=7,
    )
    path = cache.save("key", entry)
    back = cache.load("key")
    assert back is not None and back.scenario_id == "s-1" and back.num_leaves == 36 and back.wall_time_s == 1.5
    np.testing.assert_array_equal(back.modalities, entry.modalities)
    np.testing.assert_array_equal(back.agents, entry.agents)
    assert not list(path.parent.glob(".*.tmp"))  # atomic write leaves no temporary file
    path.write_bytes(b"truncated")
    assert cache.load("key") is None
    assert cache.load("missing") is None


def test_predictor_fingerprint_follows_the_weights() -> None:
    torch.manual_seed(0)
    a = instantiate(tiny_net())
    torch.manual_seed(0)
    b = instantiate(tiny_net())
    assert predictor_fingerprint(a) == predictor_fingerprint(b)
    with torch.no_grad():
        next(b.parameters()).add_(1e-3)
    assert predictor_fingerprint(a) != predictor_fingerprint(b)


# ------------------------------------------------------------------------------------------------
# the task on two tiny sequences
# ------------------------------------------------------------------------------------------------


def _task_overrides(ckpt: Path, cache: Path, planner: str, *extra: str) -> list[str]:
    return [
        f"planner={planner}",
        "data.kind=intersection",
        f"ckpt_path={ckpt}",
        "task.num_sequences=2",
        "planner.tree.horizon_steps=30",
        "task.reference.max_depth=2",
        f"task.reference_cache_dir={cache}",
        "task.warmup_calls=0",
        *extra,
    ]


def test_task_coverage_leaves_and_reference_cache(tiny_ckpt: Path, tmp_path: Path) -> None:
    cache = tmp_path / "refs"
    ss = run(compose_task(*_task_overrides(tiny_ckpt, cache, "ss")), _mkdir(tmp_path / "ss"))
    assert ss["tree/references_built"] == 2 and ss["tree/num_sequences"] == 2
    assert ss["scenes_evaluated"] == 2 and ss["scenes_skipped"] == 0 and ss["skip_reasons"] == {}
    assert ss["tree/num_leaves"] == K_TINY and ss["tree/network_calls"] == 1.0
    assert 0.0 <= ss["tree/coverage"] <= 1.0
    files = sorted(cache.glob("*.npz"))
    assert len(files) == 2
    stamps = [(p.stat().st_mtime_ns, p.read_bytes()) for p in files]

    # the AIME job reuses both references: nothing is rebuilt or rewritten
    # (it also draws Fig. 9 of its first sequence: task.render_figure with figure.kind intersection)
    fig = tmp_path / "fig" / "fig9.png"
    aime = run(compose_task(*_task_overrides(tiny_ckpt, cache, "aime", "planner.tree.max_depth=2",
                                             "task.render_figure=true", f"task.figure.out={fig}")),
               _mkdir(tmp_path / "aime"))
    assert aime["tree/references_built"] == 0
    assert 0.0 <= aime["tree/coverage"] <= 1.0 and aime["tree/num_leaves"] >= 1
    assert [(p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(cache.glob("*.npz"))] == stamps
    assert aime["figure"] == str(fig) and 10_000 < fig.stat().st_size < 5_000_000

    # the BF-SRCH job: its tree config is the reference's, so it reports the cached build (100 %)
    bf = run(compose_task(*_task_overrides(tiny_ckpt, cache, "bf_srch", "planner.tree.max_depth=2")),
             _mkdir(tmp_path / "bf"))
    assert bf["tree/coverage"] == 1.0 and bf["tree/reused_reference"] == 2 and bf["tree/references_built"] == 0
    assert bf["tree/num_leaves"] == K_TINY**2 and bf["tree/network_calls"] == 2.0
    # ... and building it again in the job gives the same modalities (coverage exactly 1)
    rebuilt = run(compose_task(*_task_overrides(tiny_ckpt, cache, "bf_srch", "planner.tree.max_depth=2",
                                                "task.reuse_reference_build=false")), _mkdir(tmp_path / "bf2"))
    assert rebuilt["tree/coverage"] == 1.0 and rebuilt["tree/reused_reference"] == 0
    assert rebuilt["tree/num_leaves"] == K_TINY**2

    rows = pd.read_csv(tmp_path / "ss" / "sequences.csv")
    assert list(rows["scenario_id"]) == ["synthetic-intersection-2000000", "synthetic-intersection-2000001"]
    assert (rows["num_leaves"] == K_TINY).all() and rows["reference_built"].all()
    assert ss["tree/coverage"] == pytest.approx(rows["coverage"].mean())
    assert (rows["reference_modalities"] >= 1).all()


def test_coverage_matches_the_tree_metric(tiny_ckpt: Path) -> None:
    """coverage_of on distinct modalities == mind.tree.metrics.modality_coverage on the trees."""
    from mind.data.synthetic import generate_scenario
    from mind.model.lit_module import load_predictor
    from mind.tree import (
        build_bf_tree,
        build_ss_tree,
        root_observation_from_scenario,
        tree_preset,
    )

    cfg = compose_task(*_task_overrides(tiny_ckpt, Path("unused"), "ss"))
    root = root_observation_from_scenario(generate_scenario("street", 2_000_000), instantiate(cfg.data.features))
    net = load_predictor(tiny_ckpt)
    ss = build_ss_tree(net, root, tree_preset("ss", horizon_steps=30)).tree
    bf = build_bf_tree(net, root, tree_preset("bf_srch", horizon_steps=30, max_depth=2)).tree
    agents = root.inputs.agent_mask[0].numpy().copy()
    agents[0] = False
    delta = np.pi / 6
    ours = coverage_of(distinct_modalities(ss, delta, agents), distinct_modalities(bf, delta, agents))
    assert ours == pytest.approx(modality_coverage(ss, bf, delta, agents))


def test_bad_settings_fail_naming_the_key(tiny_ckpt: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="task.reference.horizon_steps"):
        run(compose_task(*_task_overrides(tiny_ckpt, tmp_path, "ss", "task.reference.horizon_steps=20")), tmp_path)
    with pytest.raises(ValueError, match="task.num_sequences"):
        run(compose_task(*_task_overrides(tiny_ckpt, tmp_path, "ss", "task.num_sequences=0")), tmp_path)
    with pytest.raises(ValueError, match="task.split"):
        run(compose_task(*_task_overrides(tiny_ckpt, tmp_path, "ss", "task.split=holdout")), tmp_path)


def test_split_selects_the_seeds_of_that_split() -> None:
    from mind.tasks.sequences import split_sequences

    cfg = compose_task("data=synthetic", "data.kind=intersection")
    plan = instantiate(cfg.data.synthetic)
    for split in ("val", "test"):
        got = [s.scenario_id for s in split_sequences(cfg.data, "intersection", 2, split)]
        want = [f"synthetic-intersection-{seed}" for _, seed in plan.plan(split, "intersection")[:2]]
        assert got == want
    assert set(want).isdisjoint(s.scenario_id for s in split_sequences(cfg.data, "intersection", 2, "val"))
    with pytest.raises(ValueError, match="synthetic val split has only"):
        next(split_sequences(cfg.data, "intersection", 10**6, "val"))


def test_av2_sequences_count_the_unreadable_ones(tmp_path: Path, av2_samples_dir: Path) -> None:
    import shutil

    from mind.tasks.sequences import split_sequences

    bad, map_only, good = sorted(p.name for p in av2_samples_dir.iterdir() if p.is_dir())[:3]
    root = tmp_path / "av2"
    for sid in (bad, map_only, good):
        shutil.copytree(av2_samples_dir / sid, root / sid)
        for f in (root / sid).iterdir():
            f.chmod(0o644)
    parquet = root / bad / f"scenario_{bad}.parquet"
    parquet.write_bytes(parquet.read_bytes()[:500])
    (root / map_only / f"scenario_{map_only}.parquet").unlink()
    cfg = compose_task("data=av2_samples", f"data.av2.root={root}", f"paths.root_dir={REPO_ROOT}")
    skipped: list[tuple[str, str]] = []
    got = [s.scenario_id for s in split_sequences(cfg.data, None, 1, "test", skipped)]
    assert got == [good]
    assert [sid for sid, _ in skipped] == [bad, map_only]
    assert "cannot read scenario parquet" in skipped[0][1]
    assert f"scenario_{map_only}.parquet: file not found" in skipped[1][1]


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


# ------------------------------------------------------------------------------------------------
# the Table II command on a mini sweep
# ------------------------------------------------------------------------------------------------


def test_mini_table2_sweep_writes_the_table(tiny_ckpt: Path, tmp_path: Path) -> None:
    results = tmp_path / "results"
    cmd = [
        sys.executable, str(REPO_ROOT / "evaluate.py"), "-m", "experiment=table2", "planner=ss,aime",
        "data.kind=intersection", "task.num_sequences=1", "planner.tree.max_depth=2", "task.reference.max_depth=2",
        "task.warmup_calls=0", f"ckpt_path={tiny_ckpt}", f"task.reference_cache_dir={tmp_path / 'refs'}",
        f"hydra.sweep.dir={tmp_path / 'sweep'}", f"hydra.callbacks.aggregate.results_dir={results}",
        f"results_dir={results}", "hydra.callbacks.aggregate.strict=true", "planner.tree.horizon_steps=30",
        "task.render_figure=false",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "1"}
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    table = pd.read_csv(results / "table2.csv").set_index(["kind", "method"])
    ss, aime = table.loc[("intersection", "ss")], table.loc[("intersection", "aime")]
    assert ss["status"] == "complete" and aime["status"] == "complete"
    assert ss["scen_num"] == K_TINY and ss["cost"] == pytest.approx(1.0) and ss["calls"] == 1.0
    assert 0.0 <= ss["coverage"] <= 100.0 and 0.0 <= aime["coverage"] <= 100.0
    assert aime["cost"] > 0 and aime["scen_num"] >= 1
    assert ss["coverage_paper"] == 17.8 and aime["scen_num_paper"] == 197.1
    assert table.loc[("highway", "bf_srch"), "status"] == "not_run"  # paper rows listed even when not run
    md = (results / "table2.md").read_text()
    assert md.startswith("# Table II: AIME effectiveness")
    assert "experiment=table2 planner=ss,aime" in md and "- git revision: `" in md


def test_table2_experiment_composes_with_a_fixed_sweep_dir() -> None:
    with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=["experiment=table2", "planner=bf_srch", "data.kind=street"],
                      return_hydra_config=True)
    assert cfg.task.name == "aime_effectiveness" and cfg.hydra.sweep.dir == "multirun/table2"  # re-runs resume
    assert cfg.planner.tree.horizon_steps == 60 and cfg.task.reference.horizon_steps == 60
    assert cfg.task.reference.delta_rad == cfg.planner.tree.delta_rad
    # the BF job builds the reference's trees (the study's beta is set on every planner, unused by BF-SRCH)
    assert instantiate(cfg.planner.tree).canonical() == instantiate(cfg.task.reference).canonical()
    assert cfg.hydra.callbacks.aggregate.spec == "table2"
    with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
        aime = compose(config_name="evaluate", overrides=["experiment=table2", "planner=aime", "data.kind=street"])
    # the study's own beta (conf/experiment/table2.yaml) reaches its AIME planner and Fig. 9's AIME panel
    study_beta = OmegaConf.load(REPO_ROOT / "conf" / "experiment" / "table2.yaml").planner.tree.beta
    assert aime.planner.tree.beta == study_beta == aime.task.figure.trees.aime.beta
    assert aime.planner.tree.max_branch_nodes is None
    # Table II's trees and the closed-loop planner=aime (the paper's setting) keep the builders' own
    # pruning floors, velocities and branch cap; the ablation planners state their own
    keys = {"prob_floor", "velocity_window_steps", "velocity_fit_order", "max_branch_nodes"}
    for name in ("aime", "ss"):
        with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
            study = compose(config_name="evaluate", overrides=["experiment=table2", f"planner={name}"])
            builder = compose(config_name="evaluate", overrides=[f"+planner/tree@tree={name}"]).tree
        for key in keys:
            assert study.planner.tree[key] == builder[key], key
    with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
        closed_loop = compose(config_name="evaluate", overrides=["task=closed_loop", "planner=aime"])
        builder = compose(config_name="evaluate", overrides=["+planner/tree@tree=aime"]).tree
    for key in keys:
        assert closed_loop.planner.tree[key] == builder[key], key
    for ablation in ("aime_cap", "aime_velocity_fit", "aime_prob_floor"):
        stated = OmegaConf.load(REPO_ROOT / "conf" / "planner" / f"{ablation}.yaml").tree
        with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
            tree = compose(config_name="evaluate", overrides=["task=closed_loop", f"planner={ablation}"]).planner.tree
        assert all(tree[k] == v != builder[k] for k, v in stated.items()), ablation


def test_summarise_counts_found_modalities_pooled_and_precision() -> None:
    """Coverage's numerator, pooled coverage and precision from per-sequence rows."""
    from mind.tasks.aime_effectiveness import SequenceResult, summarise

    def row(cov, own, ref):
        return SequenceResult("s", "intersection", "aime", cov, 10, 20, 3, 0.1, own, ref, 2, False, 1.0, False)

    # 1 of 2 reference modalities found with 4 own; 10 of 200 found with 20 own
    out = summarise([row(0.5, 4, 2), row(0.05, 20, 200)])
    assert out["tree/coverage"] == pytest.approx((0.5 + 0.05) / 2)
    assert out["tree/modalities_found"] == pytest.approx((1 + 10) / 2)
    assert out["tree/pooled_coverage"] == pytest.approx(11 / 202)
    assert out["tree/modality_precision"] == pytest.approx((1 / 4 + 10 / 20) / 2)
