"""Multi-world forecasting metrics (Table I protocol) through the official ``av2`` functions.

For each scenario the K predicted *worlds* (joint futures of all scored actors) are scored with
``av2.datasets.motion_forecasting.eval.metrics``:

- ``minADE`` / ``minFDE``: the lowest world ADE / FDE over K (world = mean over actors);
- ``actorMR``: in the world with the lowest FDE, the actors whose final error exceeds 2 m;
- ``actorCR``: in that same world, the actors that come within 1 m of another predicted actor;
- ``brierMinFDE``: the lowest probability-weighted world FDE;
- ``plausible``: the share of predicted mean steps (all K worlds, all scored actors) that a real
  road user could drive (:func:`plausible_steps`): longitudinal acceleration within
  :data:`MAX_LON_ACCEL_MPS2`, path curvature within the type's :data:`~mind.types.MAX_CURVATURE_PER_M`, and
  no path that turns further than :data:`MAX_TURN_RAD` from its first heading (a loop).

Scenario-level values are kept (:class:`ScenarioPredictionMetrics`); the dataset aggregate
(:func:`aggregate`) averages ADE/FDE/Brier over scenarios and MR/CR over all actors, as the AV2
multi-world leaderboard does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Final

import numpy as np
from av2.datasets.motion_forecasting.eval import metrics as av2_metrics

from mind.types import DT_S, MAX_LON_ACCEL_MPS2, STATIONARY_MPS, ObjectType, curvature_limits

MISS_THRESHOLD_M = 2.0
COLLISION_THRESHOLD_M = 1.0
#: A mean path whose heading turns further than this from its first moving heading loops (rad).
MAX_TURN_RAD: Final[float] = 1.5 * math.pi
#: Displacements shorter than this (m per step) carry no heading (curvature and turning skip them).
MOVING_STEP_M: Final[float] = 0.1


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
    num_steps: int = 0  # predicted mean steps checked for plausibility (M x K x F; 0: not checked)
    num_plausible: int = 0


def plausible_steps(means: np.ndarray, v0: np.ndarray, types: np.ndarray, dt_s: float = DT_S) -> np.ndarray:
    """Which predicted mean steps a real road user could drive.

    Args:
        means: float ``[M, K, F, 2]`` mean positions in each actor's local frame (the actor at the
            origin at the current step; any rigid frame per actor works: the checks are
            frame-invariant given ``v0`` in the same frame).
        v0: float ``[M, 2]`` the actors' current velocities in that frame (m/s).
        types: int ``[M]`` :class:`~mind.types.ObjectType` codes.
        dt_s: step length (s).
    Returns:
        bool ``[M, K, F]``: step ``t`` is plausible when the longitudinal acceleration into it
        is within :data:`MAX_LON_ACCEL_MPS2` (not checked below :data:`STATIONARY_MPS`), the curvature between its displacement and the next one is within the type's
        :data:`~mind.types.MAX_CURVATURE_PER_M` (where both displacements are at least
        :data:`MOVING_STEP_M`), and the path never turns further than :data:`MAX_TURN_RAD`
        from its first moving heading.
    """
    means = np.asarray(means, dtype=np.float64)
    m, k, f, _ = means.shape
    p = np.concatenate([np.zeros((m, k, 1, 2)), means], axis=2)
    step = np.diff(p, axis=2)  # [M, K, F, 2] displacements
    v = step / dt_s
    v_prev = np.concatenate([np.broadcast_to(np.asarray(v0, np.float64)[:, None, None], (m, k, 1, 2)), v[:, :, :-1]],
                            axis=2)
    # a step's velocity is its displacement over dt (centred half a step back); v0 is the current
    # velocity: the first difference spans half a step, the others a whole one
    gap = np.full(f, dt_s)
    gap[0] = 0.5 * dt_s
    acc = (v - v_prev) / gap[:, None]
    mid = 0.5 * (v + v_prev)
    speed = np.linalg.norm(mid, axis=-1)
    lon = (acc * mid).sum(-1) / np.maximum(speed, 1e-9)
    # an actor (nearly) standing has no direction of travel: its steps are displacement noise
    ok = (speed <= STATIONARY_MPS) | (np.abs(lon) <= MAX_LON_ACCEL_MPS2)
    length = np.linalg.norm(step, axis=-1)  # [M, K, F]
    heading = np.arctan2(step[..., 1], step[..., 0])
    moving = length >= MOVING_STEP_M
    both = moving[..., 1:] & moving[..., :-1]
    turn = np.where(both, np.angle(np.exp(1j * (heading[..., 1:] - heading[..., :-1]))), 0.0)  # [M, K, F-1]
    curvature = np.abs(turn) / np.maximum(0.5 * (length[..., 1:] + length[..., :-1]), 1e-9)
    table = np.append(curvature_limits(), np.inf)  # the last slot: codes outside ObjectType (no limit)
    codes = np.asarray(types, dtype=np.int64).reshape(-1)
    limit = table[np.where((codes >= 0) & (codes < len(ObjectType)), codes, len(ObjectType))][:, None, None]
    ok[..., :-1] &= curvature <= limit
    loops = np.abs(np.cumsum(turn, axis=-1)).max(axis=-1, initial=0.0) > MAX_TURN_RAD  # [M, K]
    return ok & ~loops[..., None]


def scenario_metrics(
    scenario_id: str,
    kind: str,
    forecasts: np.ndarray,
    gt: np.ndarray,
    probs: np.ndarray,
    plausible: np.ndarray | None = None,
) -> ScenarioPredictionMetrics:
    """Score one scenario.

    Args:
        forecasts: float ``[M, K, N, 2]`` world-frame (or any common frame) trajectories of the
            M scored actors in K worlds.
        gt: float ``[M, N, 2]`` ground truth in the same frame.
        probs: float ``[K]`` world probabilities (normalised here).
        plausible: optional bool ``[M, K, N]`` from :func:`plausible_steps`.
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
        num_steps=0 if plausible is None else int(np.size(plausible)),
        num_plausible=0 if plausible is None else int(np.count_nonzero(plausible)),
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
    plausible_share: float = float("nan")  # of the checked predicted mean steps (nan: none checked)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def aggregate(records: Sequence[ScenarioPredictionMetrics]) -> PredictionSummary:
    """Average scenario metrics (ADE/FDE/Brier per scenario, MR/CR per actor, plausibility per step)."""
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
        plausible_share=(float(sum(r.num_plausible for r in records) / steps)
                         if (steps := sum(r.num_steps for r in records)) else float("nan")),
    )
