"""Shipping a trained network (:mod:`mind.model.export`): the training state is dropped, the network kept."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from mind.model.export import SHIPPED_KEYS, export_checkpoint, main
from mind.model.lit_module import CheckpointError, load_predictor

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def run_ckpt(tmp_path: Path) -> Path:
    """A resumable training checkpoint: the shipped network plus optimiser moments, loops and loader state
    as Lightning writes them."""
    ckpt = torch.load(REPO / "checkpoints" / "mind_cpu.ckpt", map_location="cpu", weights_only=True)
    moments = {i: {"exp_avg": torch.zeros_like(v), "exp_avg_sq": torch.ones_like(v)}
               for i, v in enumerate(ckpt["state_dict"].values())}
    ckpt.update(optimizer_states=[{"state": moments, "param_groups": [{"lr": 1e-3}]}],
                lr_schedulers=[{"last_epoch": 7}], loops={"fit_loop": {"epoch_progress": {"current": 2}}},
                callbacks={"ModelCheckpoint": {"best_model_score": torch.tensor(2.5)}})
    path = tmp_path / "run" / "last.ckpt"
    path.parent.mkdir()
    torch.save(ckpt, path)
    return path


def test_export_drops_the_training_state_and_keeps_the_network(run_ckpt: Path, tmp_path: Path, capsys) -> None:
    full = torch.load(run_ckpt, map_location="cpu", weights_only=True)
    assert "optimizer_states" in full and "loops" in full
    dst = tmp_path / "shipped" / "net.ckpt"
    main([str(run_ckpt), str(dst)])
    assert f"step {full['global_step']}" in capsys.readouterr().out
    shipped = torch.load(dst, map_location="cpu", weights_only=True)
    assert set(shipped) == set(SHIPPED_KEYS) and shipped["global_step"] == full["global_step"]
    assert all(k.startswith("net.") for k in shipped["state_dict"])
    assert dst.stat().st_size < 0.5 * run_ckpt.stat().st_size
    want, got = load_predictor(run_ckpt).state_dict(), load_predictor(dst).state_dict()
    assert want.keys() == got.keys() and all(torch.equal(want[k], got[k]) for k in want)
    assert not list(dst.parent.glob(".*.tmp"))


def test_export_refuses_bad_sources_and_its_own_source(run_ckpt: Path, tmp_path: Path) -> None:
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="junk.ckpt"):
        export_checkpoint(junk, tmp_path / "out.ckpt")
    with pytest.raises(FileNotFoundError, match="missing.ckpt"):
        export_checkpoint(tmp_path / "missing.ckpt", tmp_path / "out.ckpt")
    with pytest.raises(ValueError, match="is the source checkpoint itself"):
        export_checkpoint(run_ckpt, run_ckpt)
    assert not (tmp_path / "out.ckpt").exists()
