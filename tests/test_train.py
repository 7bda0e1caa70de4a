"""train.py: exact resume after SIGTERM / SIGINT (mid-epoch and at an epoch end), interrupts that show."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from lightning.pytorch.callbacks import Callback

from mind.report.learning_curve import read_curve
from mind.tasks.runner import RunInterrupted, run_task

REPO = Path(__file__).resolve().parents[1]
MODEL_TESTS = REPO / "tests" / "model"  # model_configs.py, scene_factory.py, conf/data/random_scenes.yaml

TINY_NET = {"d_model": 16, "d_edge": 8, "num_heads": 2, "num_fusion_layers": 1, "d_ffn": 32, "num_modes": 3,
            "agent_channels": "[8,16]", "lane_hidden": 16, "num_decoder_blocks": 1, "dropout": 0.1}
# 8 real synthetic scenes, batch 2: 4 steps per epoch; last.ckpt only at epoch ends and interrupts
TINY = [
    *(f"model.net.config.{k}={v}" for k, v in TINY_NET.items()),
    "data.synthetic.num_train=8", "data.synthetic.num_val=2", "data.synthetic.num_test=1",
    "data.features.max_agents=8", "data.features.max_lanes=24", "data.features.lane_points=6",
    "data.features.route_points=6", "data.batch_size=2", "data.num_workers=0", "data.pin_memory=false",
    "trainer.max_steps=10", "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false",
    "trainer.num_sanity_val_steps=0", "trainer.limit_val_batches=1", "trainer.log_every_n_steps=1",
    "callbacks.last_checkpoint.every_n_train_steps=1000", "torch_threads=1", "seed=3",
]


class SignalAtStep(Callback):
    """Sends ``signum`` to this process once training has finished global step ``step``."""

    def __init__(self, step: int, signum: int) -> None:
        self.step, self.signum = step, signum

    def on_train_batch_end(self, trainer: L.Trainer, *args: Any) -> None:
        if trainer.global_step == self.step:
            os.kill(os.getpid(), self.signum)


class CrashAtStep(Callback):
    """Stands in for SIGKILL: the run dies after global step ``step``, nothing is written at that point."""

    def __init__(self, step: int) -> None:
        self.step = step

    def on_train_batch_end(self, trainer: L.Trainer, *args: Any) -> None:
        if trainer.global_step == self.step:
            raise OSError(f"killed after step {self.step}")


def _train_fn():
    spec = importlib.util.spec_from_file_location("mind_train_entry", REPO / "train.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.train


def _run(out: Path, cache: Path, extra: list[str]) -> dict[str, Any] | None:
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", overrides=[*TINY, f"paths.root_dir={REPO}", f"paths.output_dir={out}",
                                                     f"data.cache_dir={cache}", *extra])
    train = _train_fn()
    return run_task(cfg, lambda c, _out: train(c), task_name="train", out_dir=out)


def _final(out: Path) -> dict[str, Any]:
    return torch.load(out / "checkpoints" / "last.ckpt", weights_only=True)


def _assert_same_training_state(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert a["global_step"] == b["global_step"] == 10 and a["epoch"] == b["epoch"]
    assert a["state_dict"].keys() == b["state_dict"].keys()
    for name, value in a["state_dict"].items():
        assert torch.equal(value, b["state_dict"][name]), name
    for opt_a, opt_b in zip(a["optimizer_states"], b["optimizer_states"], strict=True):
        for key, slots in opt_a["state"].items():
            for slot, value in slots.items():
                assert torch.equal(value, opt_b["state"][key][slot]), (key, slot)
    assert a["lr_schedulers"] == b["lr_schedulers"]
    assert torch.equal(a["rng_states"]["torch"], b["rng_states"]["torch"])


@pytest.fixture(scope="module")
def straight(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """The uninterrupted 10-step run (and the feature cache the other runs share)."""
    root = tmp_path_factory.mktemp("straight")
    _run(root / "run", root / "cache", [])
    return _final(root / "run"), root / "cache"


@pytest.mark.parametrize(
    ("stop", "signum", "loader_state"),
    [pytest.param(6, signal.SIGTERM, {"epoch": 1, "consumed": 2}, id="sigterm-mid-epoch"),
     pytest.param(4, signal.SIGINT, {"epoch": 0, "consumed": 4}, id="sigint-epoch-end")],
)
def test_interrupt_and_resume_equals_the_uninterrupted_run(
    straight, tmp_path: Path, stop: int, signum: int, loader_state: dict[str, int]
) -> None:
    reference, cache = straight
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}  # pytest's (SIG_IGN in a background job)
    with pytest.raises(RunInterrupted) as info:
        _run(tmp_path, cache, [f"+callbacks.stop._target_={__name__}.SignalAtStep", f"+callbacks.stop.step={stop}",
                               f"+callbacks.stop.signum={int(signum)}"])
    assert info.value.code == 128 + signum
    record = json.loads((tmp_path / "record.json").read_text())
    assert record["status"] == "interrupted" and signal.Signals(signum).name in record["error"]
    saved = _final(tmp_path)  # written at the interrupt: no step-based save before step 1000
    assert saved["global_step"] == stop
    assert saved["loops"]["fit_loop"]["state_dict"]["combined_loader"] == [loader_state]
    assert {s: signal.getsignal(s) for s in handlers} == handlers  # the handlers given back

    _run(tmp_path, cache, [f"ckpt_path={tmp_path / 'checkpoints' / 'last.ckpt'}"])
    assert json.loads((tmp_path / "record.json").read_text())["status"] == "complete"
    _assert_same_training_state(reference, _final(tmp_path))
    # the training clock goes on from the interrupt; the two starts' logs join into one curve
    clock = lambda ck: next(v["elapsed_s"] for k, v in ck["callbacks"].items() if k.startswith("TrainingClock"))  # noqa: E731
    assert 0.0 < clock(saved) < clock(_final(tmp_path))
    curve = read_curve("run", tmp_path, batch_size=2)
    assert len(curve.val_samples) == 2 and curve.val_wall_s is not None  # ends of epochs 0, 1 (steps 3, 7)
    assert np.all(np.diff(curve.val_wall_s) > 0) and curve.val_wall_s[-1] <= clock(_final(tmp_path))


def test_resume_from_the_rolling_checkpoint_of_a_killed_run_is_exact(straight, tmp_path: Path) -> None:
    reference, cache = straight
    every = ["callbacks.last_checkpoint.every_n_train_steps=3"]  # last.ckpt at steps 3, 4 (epoch end), 6, 8, 9
    with pytest.raises(OSError, match="killed after step 7"):
        _run(tmp_path, cache, [*every, f"+callbacks.kill._target_={__name__}.CrashAtStep", "+callbacks.kill.step=7"])
    saved = _final(tmp_path)
    assert saved["global_step"] == 6 and saved["loops"]["fit_loop"]["state_dict"]["combined_loader"] == [
        {"epoch": 1, "consumed": 2}]
    _run(tmp_path, cache, [*every, f"ckpt_path={tmp_path / 'checkpoints' / 'last.ckpt'}"])
    _assert_same_training_state(reference, _final(tmp_path))


def test_shuffle_order_depends_on_the_seed(straight, tmp_path: Path) -> None:
    reference, cache = straight
    _run(tmp_path, cache, ["data.shuffle_seed=4"])
    other = _final(tmp_path)["state_dict"]
    assert any(not torch.equal(v, other[k]) for k, v in reference["state_dict"].items())


def _launch(out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": f"{MODEL_TESTS}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, str(REPO / "train.py"), f"hydra.searchpath=[file://{MODEL_TESTS / 'conf'}]",
           "data=random_scenes", f"hydra.run.dir={out}",
           *(o for o in TINY if not o.startswith(("data.", "trainer.max_steps="))),
           "trainer.max_steps=100000", "trainer.max_epochs=-1"]
    return subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.timeout(180)
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_to_train_py_writes_last_ckpt_and_an_interrupted_record(tmp_path: Path, signum: int) -> None:
    proc = _launch(tmp_path)
    last = tmp_path / "checkpoints" / "last.ckpt"
    try:
        deadline = time.monotonic() + 150
        while not last.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # the first last.ckpt is written at the end of epoch 0: training is under way
        assert proc.poll() is None, proc.communicate()[0][-3000:]
        proc.send_signal(signum)
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signum, out[-3000:]
    stopped = re.search(r"training interrupted at global step (\d+)", out)
    assert stopped, out[-3000:]
    state = torch.load(last, weights_only=True)
    assert state["global_step"] == int(stopped.group(1)) > 0
    record = json.loads((tmp_path / "record.json").read_text())
    assert record["status"] == "interrupted" and record["error"] == f"interrupted by {signal.Signals(signum).name}"
