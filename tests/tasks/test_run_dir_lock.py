"""run_task holds a lock on its output dir: a second live run there is refused, a dead one's record does not block."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from mind.tasks import runner
from mind.tasks.runner import RUN_LOCK, RunDirInUseError, run_task

REPO_ROOT = Path(__file__).resolve().parents[2]

_HOLDER = """
import sys, time
from pathlib import Path
from omegaconf import OmegaConf
from mind.tasks.runner import run_task

def run_until_killed(cfg, out_dir):
    while True:
        time.sleep(0.05)

run_task(OmegaConf.create({"seed": 1}), run_until_killed, "holder", out_dir=Path(sys.argv[1]))
"""


def _record(out_dir: Path) -> dict:
    return json.loads((out_dir / "record.json").read_text())


def test_a_second_run_into_the_dir_of_a_live_run_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "run"
    refused: list[str] = []

    def first(cfg, out_dir):
        with pytest.raises(RunDirInUseError) as err:
            run_task(OmegaConf.create({"seed": 2}), lambda c, o: {"who": "second"}, "second", out_dir=out_dir)
        refused.append(str(err.value))
        return {"who": "first"}

    assert run_task(OmegaConf.create({"seed": 1}), first, "first", out_dir=out) == {"who": "first"}
    (message,) = refused
    assert str(out) in message and f"pid {os.getpid()}" in message and "hydra.run.dir" in message
    assert _record(out)["status"] == "complete" and _record(out)["task"] == "first"
    assert json.loads((out / "metrics.json").read_text()) == {"who": "first"}
    # the lock is released with the run: the next run starts
    assert run_task(OmegaConf.create({"seed": 3}), lambda c, o: {"who": "next"}, "next", out_dir=out) == {"who": "next"}


def test_in_a_multirun_the_refused_job_returns_none_and_the_sweep_goes_on(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(runner, "is_multirun", lambda: True)
    inner: list[object] = []

    def first(cfg, out_dir):
        inner.append(run_task(OmegaConf.create({"seed": 2}), lambda c, o: {"who": "second"}, "second", out_dir=out_dir))
        return {"who": "first"}

    assert run_task(OmegaConf.create({"seed": 1}), first, "first", out_dir=tmp_path) == {"who": "first"}
    assert inner == [None] and _record(tmp_path)["task"] == "first"


def test_another_process_holds_the_dir_until_it_dies(tmp_path: Path) -> None:
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], env=env)
    try:
        deadline = time.monotonic() + 60.0
        while not (out / "record.json").is_file() and holder.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _record(out)["status"] == "running"
        with pytest.raises(RunDirInUseError, match=rf"pid {holder.pid}\b"):
            run_task(OmegaConf.create({"seed": 2}), lambda c, o: {"who": "second"}, "second", out_dir=out)
        assert _record(out)["task"] == "holder"  # the refused run wrote nothing
        holder.send_signal(signal.SIGKILL)  # dies holding the lock: its record stays "running"
        assert holder.wait(timeout=60) == -signal.SIGKILL
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait(timeout=60)
    assert _record(out)["status"] == "running" and (out / RUN_LOCK).is_file()
    assert run_task(OmegaConf.create({"seed": 2}), lambda c, o: {"who": "next"}, "next", out_dir=out) == {"who": "next"}
    assert _record(out)["status"] == "complete"
