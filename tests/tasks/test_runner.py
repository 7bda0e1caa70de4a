"""run_task: SIGTERM / SIGINT mark the record interrupted and exit 128 + signal (no training here)."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from mind.tasks.runner import RunInterrupted, run_task


def _record(out: Path) -> dict:
    return json.loads((out / "record.json").read_text())


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_stops_a_plain_task_at_once(tmp_path: Path, signum: int) -> None:
    reached = []

    def task(cfg, out):
        os.kill(os.getpid(), signum)
        reached.append("after the signal")
        return {"x": 1.0}

    handlers = [signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)]
    with pytest.raises(RunInterrupted) as info:
        run_task(OmegaConf.create({"seed": 0}), task, "toy", out_dir=tmp_path)
    assert info.value.code == 128 + signum and not reached
    record = _record(tmp_path)
    assert record["status"] == "interrupted" and record["error"] == f"interrupted by {signal.Signals(signum).name}"
    assert record["end_time"] is not None and not (tmp_path / "metrics.json").exists()
    assert [signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)] == handlers  # given back


def test_a_loop_with_its_own_sigterm_handler_stops_itself_on_sigint(tmp_path: Path) -> None:
    """Lightning's way: its SIGTERM handler sets a flag (chaining to ours); the loop stops at a safe point."""
    calls: list[int] = []

    def task(cfg, out):
        ours = signal.getsignal(signal.SIGTERM)

        def loop_handler(signum, frame):
            calls.append(signum)
            ours(signum, frame)

        signal.signal(signal.SIGTERM, loop_handler)
        try:
            for step in range(100):
                if calls:
                    raise SystemExit  # the loop's own stop, as Lightning's SIGTERMException
                if step == 3:
                    os.kill(os.getpid(), signal.SIGINT)
        finally:
            signal.signal(signal.SIGTERM, ours)
        return {"steps": 100}

    with pytest.raises(RunInterrupted) as info:
        run_task(OmegaConf.create({"seed": 0}), task, "toy", out_dir=tmp_path)
    assert calls == [signal.SIGINT] and info.value.code == 130
    assert _record(tmp_path)["status"] == "interrupted"


def test_a_task_that_fails_is_still_recorded_failed(tmp_path: Path) -> None:
    def task(cfg, out):
        raise ValueError("bad value in the toy task")

    with pytest.raises(ValueError, match="bad value"):
        run_task(OmegaConf.create({"seed": 0}), task, "toy", out_dir=tmp_path)
    record = _record(tmp_path)
    assert record["status"] == "failed" and "bad value" in record["error"]
