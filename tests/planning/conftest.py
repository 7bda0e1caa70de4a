"""Shared fixtures of the planning tests."""

from __future__ import annotations

import pytest
import torch

from mind.model.network import NetworkConfig, ScenePredictor


@pytest.fixture(scope="module")
def tiny_net() -> ScenePredictor:
    torch.manual_seed(0)
    cfg = NetworkConfig(d_model=16, d_edge=8, num_heads=2, num_fusion_layers=1, d_ffn=32, num_neighbors=16,
                        num_modes=3, agent_channels=(8, 16), lane_hidden=16, num_decoder_blocks=1)
    return ScenePredictor(cfg).eval()
