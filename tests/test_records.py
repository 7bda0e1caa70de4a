import json
import os

import pytest

from mind.report.records import RunRecord, atomic_write_text, git_info


def test_atomic_write_leaves_no_partial_file(tmp_path, monkeypatch):
    target = tmp_path / "table.csv"
    atomic_write_text(target, "old\n")

    def boom(*_a, **_k):
        raise KeyboardInterrupt("killed")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(target, "new content that must not appear half-written\n")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]  # temp file cleaned up


def test_run_record_round_trip(tmp_path):
    rec = RunRecord(task="prediction", config={"a": 1}, seed=3)
    rec.finish(tmp_path, metrics={"minFDE": 1.5})
    data = json.loads((tmp_path / "record.json").read_text())
    assert data["status"] == "complete" and data["metrics"] == {"minFDE": 1.5}
    assert data["git_revision"] == git_info().revision
    assert data["end_time"] >= data["start_time"]
    assert data["peak_rss_mb"] > 10  # this process's peak memory (a Python with torch loaded)
    assert "torch" in data["versions"]
