"""``python -m mind.data.prepare``: the training config's cache built ahead, resumed after a loss."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _prepare(tmp: Path, run: str) -> dict:
    cmd = [sys.executable, "-m", "mind.data.prepare", f"data.cache_dir={tmp / 'cache'}", f"hydra.run.dir={tmp / run}",
           "data.synthetic.num_train=5", "data.synthetic.num_val=2", "data.synthetic.num_test=2", "data.prepare_workers=0"]
    subprocess.run(cmd, cwd=REPO, check=True, capture_output=True, text=True, timeout=300)
    return json.loads((tmp / run / "prepare.json").read_text())


def test_prepare_builds_every_split_and_resumes_what_is_missing(tmp_path: Path) -> None:
    first = _prepare(tmp_path, "a")
    assert {k: (v["scenes"], v["built"], v["skipped"]) for k, v in first["splits"].items()} == {
        "train": (5, 5, 0), "val": (2, 2, 0), "test": (2, 2, 0)}
    cache = Path(first["cache_dir"])
    files = sorted((cache / "scenes").glob("*.pt"))
    assert len(files) == 9 and first["cache_bytes"] >= sum(f.stat().st_size for f in files) > 0
    # a lost scene file and a lost manifest (a killed run): only that scene is built again
    files[0].unlink()
    for manifest in cache.glob("manifest*"):
        manifest.unlink()
    second = _prepare(tmp_path, "b")
    assert sum(v["built"] for v in second["splits"].values()) == 1
    assert sum(v["reused"] for v in second["splits"].values()) == 8
