"""Feature cache keyed by the identity of the AV2 source files: no stale scene, no stale skip."""

from __future__ import annotations

import logging
import shutil
from dataclasses import fields
from pathlib import Path

import pytest
import torch

import mind.data.datamodule as dm
from mind.data.av2 import load_scenario
from mind.data.batch import SceneInputs
from mind.data.datamodule import SceneDataModule
from mind.data.features import FeatureConfig, build_scene_inputs
from mind.data.sources import AV2Source
from tests.data.conftest import copy_scenario

SMALL = FeatureConfig(max_agents=8, max_lanes=24, lane_points=6, route_points=6)
GOOD_ID = "08a8b0c9-f93f-4ade-bcaa-e5348aeca381"
OTHER_ID = "f4eaa49a-74a1-4829-81b2-052a650878c3"


def _parquet(root: Path, sid: str) -> Path:
    return root / sid / f"scenario_{sid}.parquet"


def _damage(root: Path, sid: str) -> None:
    path = _parquet(root, sid)
    path.write_bytes(path.read_bytes()[:500])


def _repair(root: Path, sid: str, samples: Path) -> None:
    shutil.copyfile(_parquet(samples, sid), _parquet(root, sid))


@pytest.fixture
def flat_root(tmp_path, av2_samples_dir) -> Path:
    root = tmp_path / "av2"
    root.mkdir()
    for sid in (GOOD_ID, OTHER_ID):
        copy_scenario(av2_samples_dir / sid, root / sid)
    return root


@pytest.fixture
def built(monkeypatch) -> list[str]:
    """Scene keys the data module builds (loads and featurises), in order."""
    calls: list[str] = []
    run_job = dm.run_scene_job

    def counting(job):
        calls.append(job.scene_key)
        return run_job(job)

    monkeypatch.setattr(dm, "run_scene_job", counting)
    return calls


def _module(root: Path, cache: Path) -> SceneDataModule:
    mod = SceneDataModule(source="av2", features=SMALL, av2=AV2Source(root=str(root), test_split=""), cache_dir=cache)
    mod.setup("test")
    return mod


def _state(mod: SceneDataModule) -> tuple[list[str], list[str]]:
    return mod.datasets["test"].scene_keys, [s.scene_key for s in mod.skipped_scenes["test"]]


def test_identity_follows_the_files(flat_root):
    from mind.data.av2 import scenario_source_identity

    before = scenario_source_identity(flat_root / GOOD_ID)
    assert before == scenario_source_identity(flat_root / GOOD_ID)
    assert before != scenario_source_identity(flat_root / OTHER_ID)
    _damage(flat_root, GOOD_ID)
    damaged = scenario_source_identity(flat_root / GOOD_ID)
    assert damaged != before
    _parquet(flat_root, GOOD_ID).unlink()
    assert scenario_source_identity(flat_root / GOOD_ID) not in (before, damaged)
    (flat_root.parent / "empty").mkdir()
    assert scenario_source_identity(flat_root / "absent") == scenario_source_identity(flat_root.parent / "empty")


def test_repaired_scene_is_built_not_served_as_a_stale_skip(flat_root, av2_samples_dir, tmp_path, built, caplog):
    cache = tmp_path / "cache"
    _damage(flat_root, OTHER_ID)
    first = _module(flat_root, cache)
    assert _state(first) == ([GOOD_ID], [OTHER_ID])
    assert f"scenario_{OTHER_ID}.parquet" in first.skipped_scenes["test"][0].reason
    assert built == [GOOD_ID, OTHER_ID]

    # same files: everything, the skip included, comes from the manifest
    built.clear()
    again = _module(flat_root, cache)
    assert _state(again) == ([GOOD_ID], [OTHER_ID]) and built == []
    assert again.last_prepare["test"].skipped == 1

    # repaired: the recorded skip is retried and the scene is evaluated
    _repair(flat_root, OTHER_ID, av2_samples_dir)
    built.clear()
    with caplog.at_level(logging.WARNING, logger="mind.data.datamodule"):
        repaired = _module(flat_root, cache)
    assert _state(repaired) == ([GOOD_ID, OTHER_ID], []) and built == [OTHER_ID]
    assert any("skipped scenes changed" in r.getMessage() and OTHER_ID in r.getMessage() for r in caplog.records)
    batch = repaired.datasets["test"][1]
    direct = build_scene_inputs([load_scenario(flat_root / OTHER_ID)], SMALL)
    for f in fields(SceneInputs):
        torch.testing.assert_close(getattr(batch, f.name), getattr(direct, f.name), atol=1e-5, rtol=1e-6, msg=f.name)


def test_damaged_scene_is_skipped_not_served_from_the_cache(flat_root, tmp_path, built, caplog):
    cache = tmp_path / "cache"
    assert _state(_module(flat_root, cache)) == ([GOOD_ID, OTHER_ID], [])
    _damage(flat_root, GOOD_ID)
    built.clear()
    with caplog.at_level(logging.WARNING, logger="mind.data.datamodule"):
        damaged = _module(flat_root, cache)
    assert _state(damaged) == ([OTHER_ID], [GOOD_ID]) and built == [GOOD_ID]
    assert any("cached scenes changed on disk" in r.getMessage() and GOOD_ID in r.getMessage() for r in caplog.records)
    assert "cannot read scenario parquet" in damaged.skipped_scenes["test"][0].reason
    # the skip is recorded: the next run serves it without reading the file again
    built.clear()
    assert _state(_module(flat_root, cache)) == ([OTHER_ID], [GOOD_ID]) and built == []


def test_scene_cached_without_manifest_is_checked_against_its_files(flat_root, tmp_path, built):
    """Scene files left by an interrupted run (no manifest) carry the identity they were built from."""
    cache = tmp_path / "cache"
    mod = _module(flat_root, cache)
    for manifest in mod.cache.dir.glob("manifest-*.json"):
        manifest.unlink()
    _damage(flat_root, GOOD_ID)
    built.clear()
    assert _state(_module(flat_root, cache)) == ([OTHER_ID], [GOOD_ID]) and built == [GOOD_ID]


def test_map_without_parquet_is_a_named_bad_scenario(flat_root, tmp_path):
    cache = tmp_path / "cache"
    _parquet(flat_root, OTHER_ID).unlink()
    mixed = _module(flat_root, cache)
    assert _state(mixed) == ([GOOD_ID], [OTHER_ID])
    reason = mixed.skipped_scenes["test"][0].reason
    assert str(flat_root / OTHER_ID) in reason and f"scenario_{OTHER_ID}.parquet: file not found" in reason

    # alone in its folder: one error naming it, not an empty "split folder"
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copytree(flat_root / OTHER_ID, alone / OTHER_ID)
    with pytest.raises(ValueError, match=rf"1 skipped, first: .*scenario_{OTHER_ID}\.parquet: file not found"):
        _module(alone, cache)
