"""Modality coverage of Table II: which agents count, and the share of a reference's modalities found.

Coverage (DESIGN §5) is the share of the reference tree's (BF-SRCH's) distinct interaction
modalities, over its leaves, that a method's leaves also contain (:func:`coverage_of` on
:func:`mind.tree.metrics.distinct_modalities`, as :func:`mind.tree.metrics.modality_coverage`).

Which agents enter the modality tuple (:class:`ModalityAgentRule`). The paper's modality is the
tuple of homotopy classes of *all* moving agents. We count only the agents that interact with
the ego: moving agents (some mode of the root prediction moves them at least
``min_displacement_m``) that some mode of the root prediction brings within ``radius_m`` of the
ego at the same step, at most ``max_agents`` of them, nearest first. Why: with up to 64 agents
per scene, far-away agents' classes change between near-identical scenarios by tiny angle
changes that cross a quantisation boundary, so an exact match of the full tuple would measure
that noise (coverage of SS and AIME would collapse towards 0 for every method regardless of the
interactions explored). The rule depends only on the root observation and the network's root
prediction (:func:`root_prediction`, identical for every method), so every method is scored on
the same columns. The other columns are set to class 0
(:func:`mind.tree.metrics.distinct_modalities`). Trees themselves (AIME's merging) still use
every agent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mind.tree.builder import Predictor
from mind.tree.observation import RootObservation
from mind.utils.torch_utils import module_device
from mind.utils.validate import check_number, check_numeric_fields


@dataclass(frozen=True)
class ModalityAgentRule:
    """The agents whose homotopy classes form the interaction modality of coverage.

    An agent counts when it is a real agent other than the ego, it moves (some mode of the root
    prediction displaces it by at least ``min_displacement_m`` from its current position), and
    some mode brings it within ``radius_m`` of the ego's mean at the same step (the current step
    included). Of those, the ``max_agents`` nearest (smallest such distance; ties by column)
    count. See the module docstring for why this differs from the paper.

    Attributes:
        radius_m: same-step distance to the ego (m), > 0.
        max_agents: most agents counted (``None``: no cap), >= 1.
        min_displacement_m: displacement that makes an agent "moving" (m), >= 0.
    """

    radius_m: float = 15.0
    max_agents: int | None = 6
    min_displacement_m: float = 2.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "task.modality_agents")  # types before the range checks below
        check_number("task.modality_agents.radius_m", self.radius_m, finite=True, gt=0)
        check_number("task.modality_agents.max_agents", self.max_agents, integer=True, optional=True, ge=1)
        check_number("task.modality_agents.min_displacement_m", self.min_displacement_m, finite=True, ge=0)

    def select(self, means: np.ndarray, current_xy: np.ndarray, agent_mask: np.ndarray, ego_index: int = 0) -> np.ndarray:
        """The counted columns.

        Args:
            means: float ``[K, A, T, 2]`` root-prediction means (m), one common frame.
            current_xy: float ``[A, 2]`` current positions, same frame.
            agent_mask: bool ``[A]`` real agents.
            ego_index: the ego's column.
        Returns:
            bool ``[A]``.
        """
        means = np.asarray(means, dtype=np.float64)
        cur = np.asarray(current_xy, dtype=np.float64)
        k, a = means.shape[:2]
        if cur.shape != (a, 2) or np.shape(agent_mask) != (a,):
            raise ValueError(f"ModalityAgentRule.select: current_xy {cur.shape} / agent_mask {np.shape(agent_mask)} "
                             f"do not match {a} agents")
        path = np.concatenate([np.broadcast_to(cur[None, :, None], (k, a, 1, 2)), means], axis=2)  # [K, A, 1+T, 2]
        gap = np.linalg.norm(path - path[:, ego_index : ego_index + 1], axis=-1)  # [K, A, 1+T]
        nearest = gap.min(axis=(0, 2))  # [A]
        moved = np.linalg.norm(means - cur[None, :, None], axis=-1).max(axis=(0, 2))  # [A]
        ok = np.asarray(agent_mask, dtype=bool) & (nearest <= self.radius_m) & (moved >= self.min_displacement_m)
        ok[ego_index] = False
        if self.max_agents is not None and ok.sum() > self.max_agents:
            order = np.lexsort((np.arange(a), np.where(ok, nearest, np.inf)))
            keep = np.zeros(a, dtype=bool)
            keep[order[: self.max_agents]] = True
            ok &= keep
        return ok


def coverage_of(own: np.ndarray, reference: np.ndarray) -> float:
    """Share of the ``reference`` modality rows that also occur among ``own``'s, in [0, 1].

    Args:
        own: int ``[U, A]`` modality rows of the method (duplicates allowed).
        reference: int ``[V >= 1, A]`` distinct modality rows of the reference.
    Vectorised: both sets are matched with one ``np.unique`` over their rows.
    """
    own = np.asarray(own, dtype=np.int64)
    ref = np.asarray(reference, dtype=np.int64)
    if ref.ndim != 2 or len(ref) == 0:
        raise ValueError(f"coverage_of: the reference needs >= 1 modality row [V, A], got shape {ref.shape}")
    if own.ndim != 2 or own.shape[1] != ref.shape[1]:
        raise ValueError(f"coverage_of: own modalities {own.shape} do not match the reference's {ref.shape}")
    _, inv = np.unique(np.concatenate([ref, own]), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    return float(np.isin(inv[: len(ref)], inv[len(ref) :]).mean())


def root_prediction(predictor: Predictor, root: RootObservation, use_route: bool) -> np.ndarray:
    """Means ``[K, A, T, 2]`` (float64, m) of the root prediction in the root scene frame (the tree frame)."""
    with torch.inference_mode():
        out = predictor(root.inputs.to(module_device(predictor)), use_route=use_route)
        scene = out.to_scene_frame(root.inputs.agent_pose.to(out.means.device))
    return scene.means[0].detach().cpu().double().numpy()
