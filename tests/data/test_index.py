"""ScenarioIndex: AV2 split layout and flat folders, lookup across splits, skipping bad scenarios."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import pytest

from mind.data.index import FLAT_SPLIT, ScenarioIndex
from mind.data.scenario import Scenario
from tests.data.conftest import copy_scenario

SAMPLE_IDS = sorted(
    [
        "08a8b0c9-f93f-4ade-bcaa-e5348aeca381",
        "24520ce8-038f-4e5e-a455-8c06877504ab",
        "624a047f-598b-4d2f-ba4b-27e6699896dc",
        "f4eaa49a-74a1-4829-81b2-052a650878c3",
    ]
)


@pytest.fixture
def split_root(tmp_path, av2_samples_dir) -> Path:
    """``<root>/train`` with two samples, ``<root>/val`` with the other two (one of them corrupted)."""
    root = tmp_path / "av2"
    for split, ids in (("train", SAMPLE_IDS[:2]), ("val", SAMPLE_IDS[2:])):
        (root / split).mkdir(parents=True)
        for sid in ids:
            copy_scenario(av2_samples_dir / sid, root / split / sid)
    bad = root / "val" / SAMPLE_IDS[3] / f"scenario_{SAMPLE_IDS[3]}.parquet"
    bad.write_bytes(bad.read_bytes()[:500])
    return root


def test_flat_folder(av2_samples_dir):
    index = ScenarioIndex(av2_samples_dir)
    assert index.scenario_ids == SAMPLE_IDS
    assert index.splits == [FLAT_SPLIT]
    assert index.folders == [av2_samples_dir / sid for sid in SAMPLE_IDS]
    scen = index.load(1)
    assert isinstance(scen, Scenario) and scen.scenario_id == SAMPLE_IDS[1]
    assert index.load_id(SAMPLE_IDS[2]).scenario_id == SAMPLE_IDS[2]


def test_split_layout_and_find(split_root):
    index = ScenarioIndex(split_root)
    assert len(index) == 4
    assert index.splits == ["train", "val"]
    assert [e.split for e in index] == ["train", "train", "val", "val"]
    entry = index.find(SAMPLE_IDS[2])
    assert entry.split == "val" and entry.folder == split_root / "val" / SAMPLE_IDS[2]
    assert index.find(SAMPLE_IDS[0]).split == "train"
    with pytest.raises(FileNotFoundError, match="'missing-id' not found in splits \\['train', 'val'\\]"):
        index.find("missing-id")
    only_val = ScenarioIndex(split_root, splits=["val"])
    assert only_val.scenario_ids == SAMPLE_IDS[2:]


def test_load_all_skips_bad_with_warning(split_root, caplog):
    index = ScenarioIndex(split_root)
    with caplog.at_level(logging.WARNING, logger="mind.data.index"):
        report = index.load_all()
    assert report.skipped == 1
    assert [s.scenario_id for s in report.scenarios] == SAMPLE_IDS[:3]
    bad_folder = split_root / "val" / SAMPLE_IDS[3]
    assert report.failures[0][0] == bad_folder
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert any(
        f"scenario_{SAMPLE_IDS[3]}.parquet" in r.getMessage()
        and "cannot read scenario parquet" in r.getMessage()
        for r in warnings
    )
    assert any("skipped 1" in r.getMessage() for r in warnings)


def test_load_all_counts_missing_files(tmp_path, av2_samples_dir, caplog):
    root = tmp_path / "flat"
    root.mkdir()
    copy_scenario(av2_samples_dir / SAMPLE_IDS[0], root / SAMPLE_IDS[0])
    broken = copy_scenario(av2_samples_dir / SAMPLE_IDS[1], root / SAMPLE_IDS[1])
    (broken / f"log_map_archive_{SAMPLE_IDS[1]}.json").unlink()
    index = ScenarioIndex(root)
    assert index.scenario_ids == SAMPLE_IDS[:2]
    with caplog.at_level(logging.WARNING, logger="mind.data.index"):
        report = index.load_all()
    assert report.skipped == 1 and len(report.scenarios) == 1
    assert f"log_map_archive_{SAMPLE_IDS[1]}.json" in report.failures[0][1]
    assert any("file not found" in r.getMessage() for r in caplog.records)


def test_missing_root(tmp_path):
    with pytest.raises(FileNotFoundError, match="data root not found"):
        ScenarioIndex(tmp_path / "absent")


def test_map_without_parquet_is_a_scenario_not_a_split(tmp_path, av2_samples_dir, caplog):
    """A folder holding a map and no parquet is indexed as a (bad) scenario, alone or among good ones."""
    root = tmp_path / "flat"
    root.mkdir()
    copy_scenario(av2_samples_dir / SAMPLE_IDS[0], root / SAMPLE_IDS[0])
    broken = copy_scenario(av2_samples_dir / SAMPLE_IDS[1], root / SAMPLE_IDS[1])
    (broken / f"scenario_{SAMPLE_IDS[1]}.parquet").unlink()
    index = ScenarioIndex(root)
    assert index.scenario_ids == SAMPLE_IDS[:2] and index.splits == [FLAT_SPLIT]
    with caplog.at_level(logging.WARNING, logger="mind.data.index"):
        report = index.load_all()
    assert report.skipped == 1 and [s.scenario_id for s in report.scenarios] == SAMPLE_IDS[:1]
    assert report.failures[0][0] == broken
    assert f"scenario_{SAMPLE_IDS[1]}.parquet: file not found" in report.failures[0][1]
    shutil.rmtree(root / SAMPLE_IDS[0])
    alone = ScenarioIndex(root, splits=[FLAT_SPLIT])
    assert alone.scenario_ids == [SAMPLE_IDS[1]]
    with pytest.raises(FileNotFoundError, match=f"scenario_{SAMPLE_IDS[1]}.parquet: file not found"):
        alone.load(0)
