"""Shared fixtures. Real AV2 samples are read from ../shared/av2_samples (never copied)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

REPO_ROOT = Path(__file__).resolve().parents[1]
AV2_SAMPLES = Path(os.environ.get("MIND_AV2_SAMPLES", REPO_ROOT.parent / "shared" / "av2_samples"))

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def av2_samples_dir() -> Path:
    """Folder of the four real AV2 scenarios. Under CI a missing folder is a failure."""
    if not AV2_SAMPLES.is_dir() or not any(AV2_SAMPLES.iterdir()):
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"AV2 samples folder {AV2_SAMPLES} is missing under CI")
        pytest.skip(f"AV2 samples folder {AV2_SAMPLES} not found (set MIND_AV2_SAMPLES)")
    return AV2_SAMPLES


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)
