"""Table I task: multi-world prediction metrics of a predictor on a test split.

``python evaluate.py task=prediction predictor=<joint|marginal|cv> data=<synthetic|av2>`` scores
K=6 joint worlds of all scored agents with the official av2 functions
(:mod:`mind.metrics.prediction`), overall and per scenario kind, and writes ``metrics.json``
(overall + per kind, plus ``scenes_evaluated``, ``scenes_skipped`` and ``skip_reasons``: the
scenes of the split that could not be loaded or featurised, by scene key) and ``scenarios.csv``
(one row per scored scenario, ``scenario_id`` = the AV2 scenario id or ``synthetic-<kind>-<seed>``)
into the run dir.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from mind.data.batch import SceneInputs
from mind.metrics.prediction import ScenarioPredictionMetrics, aggregate, plausible_steps, scenario_metrics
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


def score_batch(batch: SceneInputs, pred: JointPrediction, scene_ids: Sequence[str]) -> list[ScenarioPredictionMetrics]:
    """Per-scene metrics for the scored agents with a fully observed future.

    Args:
        scene_ids: id of each scene of the batch (``[B]``), written as ``scenario_id``.
    """
    if len(scene_ids) != batch.batch_size:
        raise ValueError(f"score_batch: {len(scene_ids)} scene ids for a batch of {batch.batch_size} scenes")
    scene_pred = pred.to_scene_frame(batch.agent_pose)
    gt = local_to_scene(batch.fut_pos, batch.agent_pose)
    probs = pred.probs.detach().cpu().numpy()
    means = scene_pred.means.detach().cpu().numpy()  # [B, K, A, F, 2]
    gt_np = gt.detach().cpu().numpy()
    eval_mask = (batch.scored_mask & batch.agent_mask & batch.fut_valid.all(-1)).cpu().numpy()
    local = pred.means.detach().cpu().numpy()  # [B, K, A, F, 2] each agent's local frame
    last = batch.agent_hist[:, :, -1].detach().cpu().numpy()  # [B, A, C]
    v0 = last[..., 4:6] * (last[..., 6:7] > 0.5)  # current local-frame velocity (m/s)
    types = batch.agent_type.cpu().numpy()
    out = []
    for b in range(batch.batch_size):  # per-scene scoring through av2's per-world functions
        idx = np.flatnonzero(eval_mask[b])
        if len(idx) == 0:
            continue
        forecasts = np.transpose(means[b][:, idx], (1, 0, 2, 3))  # [M, K, F, 2]
        kind = _KINDS[int(batch.kind[b])].value
        plausible = plausible_steps(np.transpose(local[b][:, idx], (1, 0, 2, 3)), v0[b, idx], types[b, idx])
        out.append(scenario_metrics(str(scene_ids[b]), kind, forecasts, gt_np[b, idx], probs[b], plausible))
    return out


def ego_min_fde(batch: SceneInputs, pred: JointPrediction) -> np.ndarray:
    """Ego (agent 0) minFDE over the K modes for scenes whose ego future is fully known, ``[B']`` m."""
    known = (batch.agent_mask[:, 0] & batch.fut_valid[:, 0].all(-1)).cpu().numpy()
    final = pred.means[:, :, 0, -1]  # [B, K, 2] local frame, like fut_pos
    err = torch.linalg.norm(final - batch.fut_pos[:, None, 0, -1], dim=-1).min(dim=1).values
    return err.detach().cpu().numpy()[known]


@dataclass(frozen=True)
class PredictionRun:
    """Scored scenes plus the ego route-command ablation (ego minFDE6 with and without the route)."""

    records: list[ScenarioPredictionMetrics]
    ego_fde_route: np.ndarray
    ego_fde_no_route: np.ndarray


def evaluate_predictor(
    predictor: torch.nn.Module, loader, use_route: bool = True, scene_ids: Sequence[str] | None = None
) -> PredictionRun:
    """Score every batch of ``loader`` (in order, unshuffled).

    Args:
        scene_ids: id of each scene in loader order; ``None`` takes ``loader.dataset.scene_keys``
            (a :class:`~mind.data.datamodule.CachedSceneDataset`), else ``scene-<index>``.
    """
    if scene_ids is None:
        scene_ids = getattr(getattr(loader, "dataset", None), "scene_keys", None)
    records: list[ScenarioPredictionMetrics] = []
    ego_route: list[np.ndarray] = []
    ego_plain: list[np.ndarray] = []
    seen = 0
    predictor.eval()
    with torch.no_grad():
        for batch in tqdm(loader, desc="prediction", unit="batch"):
            pred = predictor(batch, use_route=use_route)
            ids = (
                [f"scene-{seen + b:06d}" for b in range(batch.batch_size)]
                if scene_ids is None
                else list(scene_ids[seen : seen + batch.batch_size])
            )
            records.extend(score_batch(batch, pred, ids))
            has_route = batch.route_mask.cpu().numpy()
            ego_route.append(ego_min_fde(batch, predictor(batch, use_route=True))[has_route[_ego_known(batch)]])
            ego_plain.append(ego_min_fde(batch, predictor(batch, use_route=False))[has_route[_ego_known(batch)]])
            seen += batch.batch_size
    return PredictionRun(records, np.concatenate(ego_route), np.concatenate(ego_plain))


def _ego_known(batch: SceneInputs) -> np.ndarray:
    return (batch.agent_mask[:, 0] & batch.fut_valid[:, 0].all(-1)).cpu().numpy()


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
    result = evaluate_predictor(predictor, datamodule.test_dataloader(), use_route=bool(cfg.task.use_route))
    records = result.records
    if not records:
        raise ValueError("no scene with scored agents in the test split")
    atomic_write_text(out_dir / "scenarios.csv", pd.DataFrame([r.__dict__ for r in records]).to_csv(index=False))
    metrics = summarise(records)
    skipped = datamodule.skipped_scenes.get("test", ())
    metrics["scenes_evaluated"] = len(records)
    metrics["scenes_skipped"] = len(skipped)
    metrics["skip_reasons"] = {s.scene_key: s.reason for s in skipped}
    if skipped:
        log.warning("%d scenes of the test split were skipped (reasons in metrics.json)", len(skipped))
    metrics["ego"] = {
        "num_scenes": int(len(result.ego_fde_route)),
        "min_fde6_route": float(np.mean(result.ego_fde_route)) if len(result.ego_fde_route) else float("nan"),
        "min_fde6_no_route": float(np.mean(result.ego_fde_no_route)) if len(result.ego_fde_no_route) else float("nan"),
    }
    metrics["predictor"] = HydraConfig.get().runtime.choices.get("predictor", "custom") if HydraConfig.initialized() else "custom"
    if cfg.task.get("render_figure", False):
        _render_fig8(cfg, predictor, out_dir)
    log.info("overall: %s", metrics["overall"])
    return metrics


def _render_fig8(cfg: DictConfig, predictor: torch.nn.Module, out_dir: Path) -> None:
    """Fig. 8: conditioned predictions of one synthetic intersection for left / straight / right."""
    from mind.viz.conditioned import find_fork_scenario, render_fig8

    fig = cfg.task.figure
    scenario = find_fork_scenario(str(fig.kind), int(fig.seed))
    out = Path(str(fig.out))
    render_fig8(predictor, scenario, out)
    log.info("Fig. 8 written to %s", out)
