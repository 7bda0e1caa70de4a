"""Multi-world forecasting metrics (Table I protocol) through the official ``av2`` functions.

For each scenario the K predicted *worlds* (joint futures of all scored actors) are scored with
``av2.datasets.motion_forecasting.eval.metrics``:

- ``minADE`` / ``minFDE``: the lowest world ADE / FDE over K (world = mean over actors);
- ``actorMR``: in the world with the lowest FDE, the actors whose final error exceeds 2 m;
- ``actorCR``: in that same world, the actors that come within 1 m of another predicted actor;
- ``brierMinFDE``: the lowest probability-weighted world FDE.

Scenario-level values are kept (:class:`ScenarioPredictionMetrics`); the dataset aggregate
(:func:`aggregate`) averages ADE/FDE/Brier over scenarios and MR/CR over all actors, as the AV2
multi-world leaderboard does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from av2.datasets.motion_forecasting.eval import metrics as av2_metrics

MISS_THRESHOLD_M = 2.0
COLLISION_THRESHOLD_M = 1.0


@dataclass(frozen=True)
class ScenarioPredictionMetrics:
    """Per-scenario multi-world metrics (distances in metres)."""

    scenario_id: str
    kind: str
    num_actors: int
    min_ade: float
    min_fde: float
    brier_min_fde: float
    num_missed: int
    num_collided: int
    best_world: int


def scenario_metrics(
    scenario_id: str,
    kind: str,
    forecasts: np.ndarray,
    gt: np.ndarray,
    probs: np.ndarray,
) -> ScenarioPredictionMetrics:
    """Score one scenario.

    Args:
        forecasts: float ``[M, K, N, 2]`` world-frame (or any common frame) trajectories of the
            M scored actors in K worlds.
        gt: float ``[M, N, 2]`` ground truth in the same frame.
        probs: float ``[K]`` world probabilities (normalised here).
    """
    forecasts = np.asarray(forecasts, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    probs = np.asarray(probs, dtype=np.float64)
    if forecasts.ndim != 4 or forecasts.shape[-1] != 2:
        raise ValueError(f"{scenario_id}: forecasts must be [M, K, N, 2], got {forecasts.shape}")
    m, k, n, _ = forecasts.shape
    if gt.shape != (m, n, 2):
        raise ValueError(f"{scenario_id}: gt must be {(m, n, 2)}, got {gt.shape}")
    if probs.shape != (k,):
        raise ValueError(f"{scenario_id}: probs must be ({k},), got {probs.shape}")
    if m == 0:
        raise ValueError(f"{scenario_id}: no scored actors to evaluate")
    if not (np.all(np.isfinite(forecasts)) and np.all(np.isfinite(probs))):
        raise ValueError(f"{scenario_id}: forecasts or probabilities contain NaN/inf")
    world_ade = av2_metrics.compute_world_ade(forecasts, gt)
    world_fde = av2_metrics.compute_world_fde(forecasts, gt)
    world_brier = av2_metrics.compute_world_brier_fde(forecasts, gt, probs, normalize=True)
    misses = av2_metrics.compute_world_misses(forecasts, gt, MISS_THRESHOLD_M)  # [M, K]
    collisions = av2_metrics.compute_world_collisions(forecasts, COLLISION_THRESHOLD_M)  # [M, K]
    best = int(np.argmin(world_fde))
    return ScenarioPredictionMetrics(
        scenario_id=scenario_id,
        kind=kind,
        num_actors=m,
        min_ade=float(world_ade.min()),
        min_fde=float(world_fde[best]),
        brier_min_fde=float(world_brier.min()),
        num_missed=int(misses[:, best].sum()),
        num_collided=int(collisions[:, best].sum()),
        best_world=best,
    )


@dataclass(frozen=True)
class PredictionSummary:
    """Dataset-level Table I metrics."""

    num_scenarios: int
    num_actors: int
    avg_min_ade6: float
    avg_min_fde6: float
    actor_mr6: float
    actor_cr6: float
    avg_brier_min_fde6: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def aggregate(records: Sequence[ScenarioPredictionMetrics]) -> PredictionSummary:
    """Average scenario metrics (ADE/FDE/Brier per scenario, MR/CR per actor)."""
    if not records:
        raise ValueError("no scenario metrics to aggregate")
    actors = np.array([r.num_actors for r in records], dtype=np.float64)
    return PredictionSummary(
        num_scenarios=len(records),
        num_actors=int(actors.sum()),
        avg_min_ade6=float(np.mean([r.min_ade for r in records])),
        avg_min_fde6=float(np.mean([r.min_fde for r in records])),
        actor_mr6=float(sum(r.num_missed for r in records) / actors.sum()),
        actor_cr6=float(sum(r.num_collided for r in records) / actors.sum()),
        avg_brier_min_fde6=float(np.mean([r.brier_min_fde for r in records])),
    )
