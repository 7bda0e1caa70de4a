"""Table I task: multi-world prediction metrics of a predictor on a test split.

``python evaluate.py task=prediction predictor=<joint|marginal|cv> data=<synthetic|av2>`` scores
K=6 joint worlds of all scored agents with the official av2 functions
(:mod:`mind.metrics.prediction`), overall and per scenario kind, and writes ``metrics.json``
(overall + per kind) and ``scenarios.csv`` (one row per scenario) into the run dir.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from mind.data.batch import SceneInputs
from mind.metrics.prediction import ScenarioPredictionMetrics, aggregate, scenario_metrics
from mind.model.outputs import JointPrediction
from mind.report.records import atomic_write_text
from mind.types import ScenarioKind

log = logging.getLogger(__name__)
_KINDS = list(ScenarioKind)


def local_to_scene(points: torch.Tensor, agent_pose: torch.Tensor) -> torch.Tensor:
    """Map per-agent local-frame points ``[B, A, F, 2]`` into the scene frame."""
    c, s = torch.cos(agent_pose[..., 2]), torch.sin(agent_pose[..., 2])
    x, y = points[..., 0], points[..., 1]
    return torch.stack(
        [c[..., None] * x - s[..., None] * y, s[..., None] * x + c[..., None] * y], -1
    ) + agent_pose[:, :, None, :2]


def score_batch(batch: SceneInputs, pred: JointPrediction, first_index: int) -> list[ScenarioPredictionMetrics]:
    """Per-scene metrics for the scored agents with a fully observed future."""
    scene_pred = pred.to_scene_frame(batch.agent_pose)
    gt = local_to_scene(batch.fut_pos, batch.agent_pose)
    probs = pred.probs.detach().cpu().numpy()
    means = scene_pred.means.detach().cpu().numpy()  # [B, K, A, F, 2]
    gt_np = gt.detach().cpu().numpy()
    eval_mask = (batch.scored_mask & batch.agent_mask & batch.fut_valid.all(-1)).cpu().numpy()
    out = []
    for b in range(batch.batch_size):  # per-scene scoring through av2's per-world functions
        idx = np.flatnonzero(eval_mask[b])
        if len(idx) == 0:
            continue
        forecasts = np.transpose(means[b][:, idx], (1, 0, 2, 3))  # [M, K, F, 2]
        kind = _KINDS[int(batch.kind[b])].value
        out.append(scenario_metrics(f"scene-{first_index + b:06d}", kind, forecasts, gt_np[b, idx], probs[b]))
    return out


def evaluate_predictor(predictor: torch.nn.Module, loader, use_route: bool = True) -> list[ScenarioPredictionMetrics]:
    records: list[ScenarioPredictionMetrics] = []
    seen = 0
    predictor.eval()
    with torch.no_grad():
        for batch in tqdm(loader, desc="prediction", unit="batch"):
            pred = predictor(batch, use_route=use_route)
            records.extend(score_batch(batch, pred, seen))
            seen += batch.batch_size
    return records


def summarise(records: list[ScenarioPredictionMetrics]) -> dict[str, Any]:
    by_kind: dict[str, list[ScenarioPredictionMetrics]] = defaultdict(list)
    for r in records:
        by_kind[r.kind].append(r)
    return {
        "overall": aggregate(records).as_dict(),
        "per_kind": {k: aggregate(v).as_dict() for k, v in sorted(by_kind.items())},
    }


def run(cfg: DictConfig, out_dir: Path) -> dict[str, Any]:
    torch.manual_seed(int(cfg.seed))
    datamodule = instantiate(cfg.data)
    datamodule.setup("test")
    predictor = instantiate(cfg.predictor)
    records = evaluate_predictor(predictor, datamodule.test_dataloader(), use_route=bool(cfg.task.use_route))
    if not records:
        raise ValueError("no scene with scored agents in the test split")
    atomic_write_text(out_dir / "scenarios.csv", pd.DataFrame([r.__dict__ for r in records]).to_csv(index=False))
    metrics = summarise(records)
    metrics["predictor"] = str(cfg.predictor.get("name", cfg.predictor.get("_target_")))
    log.info("overall: %s", metrics["overall"])
    return metrics
