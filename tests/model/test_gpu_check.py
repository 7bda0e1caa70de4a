"""The prepared accelerator check (benchmarks/gpu_check.py) on the CPU: it trains, times and plans."""

from __future__ import annotations

import pytest
import torch

from benchmarks import gpu_check


def test_training_steps_lower_the_loss_and_report_throughput() -> None:
    out = gpu_check.bench_training(torch.device("cpu"), steps=3, batch=1, warmup=1)
    assert out["params"] > 1_000_000 and out["scenes_per_s"] > 0 and out["steps"] == 3
    assert out["loss_last"] < out["loss_first"]  # four fixed batches, AdamW: the loss falls


def test_forward_and_one_cycle_are_timed() -> None:
    fwd = gpu_check.bench_forward(torch.device("cpu"), "cpu", repeats=1)
    assert set(fwd) == {"b1_fp32", "b1_bf16", "b32_fp32", "b32_bf16"}
    assert all(v["median_ms"] > 0 for v in fwd.values())
    assert fwd["b32_fp32"]["per_scene_ms"] == pytest.approx(fwd["b32_fp32"]["median_ms"] / 32)
    cycle = gpu_check.bench_cycle(torch.device("cpu"), cycles=1)
    assert cycle["cycles"] == 1 and cycle["median_ms"] > 0


def test_no_cuda_is_refused_with_a_clear_message(tmp_path) -> None:
    if torch.cuda.is_available():
        pytest.skip("a CUDA device is present")
    with pytest.raises(SystemExit, match="no CUDA device"):
        gpu_check.main(["--out", str(tmp_path)])
