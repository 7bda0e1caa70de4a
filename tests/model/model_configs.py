"""Tiny network/module configs shared by the model tests."""

from __future__ import annotations

from typing import Any


def tiny_net(**overrides: Any) -> dict[str, Any]:
    config = {
        "_target_": "mind.model.network.NetworkConfig",
        "d_model": 16,
        "d_edge": 8,
        "num_heads": 2,
        "num_fusion_layers": 2,
        "d_ffn": 32,
        "num_neighbors": 0,
        "num_modes": 3,
        "num_future_steps": 60,
        "agent_channels": [8, 16],
        "lane_hidden": 16,
        "num_decoder_blocks": 1,
    }
    config.update(overrides)
    return {"_target_": "mind.model.network.ScenePredictor", "config": config}


def tiny_module_kwargs(lr: float = 1e-3, warmup_steps: int = 2, **net_overrides: Any) -> dict[str, Any]:
    return {
        "net": tiny_net(**net_overrides),
        "loss": {"_target_": "mind.model.losses.LossConfig"},
        "optimizer": {"_target_": "torch.optim.AdamW", "_partial_": True, "lr": lr},
        "scheduler": {"_target_": "mind.model.lit_module.ScheduleConfig", "warmup_steps": warmup_steps},
    }
